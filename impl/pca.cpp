#include "pca.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>

namespace egk {

bool pca_guess(const GuideSet& guides, Ellipsoid& guess) {
  if (guides.offsets.empty() || !(guides.weight_sum > 0.0)) return false;
  Mat3 moment = Mat3::Zero();
  for (std::size_t i = 0; i < guides.offsets.size(); ++i)
    moment.noalias() += guides.weights[i] * guides.offsets[i] * guides.offsets[i].transpose();
  moment /= guides.weight_sum;
  Eigen::SelfAdjointEigenSolver<Mat3> solver(moment);
  if (solver.info() != Eigen::Success) return false;
  const Vec3 lambda = solver.eigenvalues();  // ascending
  if (!(lambda[0] > 1e-9 * lambda[2])) return false;
  Mat3 rotation;
  for (int j = 0; j < 3; ++j) {
    rotation.col(j) = solver.eigenvectors().col(2 - j);
    guess.axes[j] = std::sqrt(3.0 * lambda[2 - j]);
  }
  if (rotation.determinant() < 0.0) rotation.col(2) = -rotation.col(2);
  guess.rotation = rotation;
  return true;
}

bool algebraic_guess(const GuideSet& guides, Ellipsoid& guess) {
  if (guides.offsets.size() < 6 || !(guides.max_radius > 0.0)) return false;
  // In units of the largest guide distance, so that the 4th powers in the normal equations stay in range.
  const double unit = 1.0 / guides.max_radius;
  using Vec6 = Eigen::Matrix<double, 6, 1>;
  Eigen::Matrix<double, 6, 6> normal = Eigen::Matrix<double, 6, 6>::Zero();
  Vec6 right = Vec6::Zero();
  for (std::size_t i = 0; i < guides.offsets.size(); ++i) {
    const Vec3 u = guides.offsets[i] * unit;
    Vec6 quadric;  // u^T M u = quadric . (M00, M11, M22, M01, M02, M12)
    quadric << u.x() * u.x(), u.y() * u.y(), u.z() * u.z(), 2.0 * u.x() * u.y(), 2.0 * u.x() * u.z(),
        2.0 * u.y() * u.z();
    normal.selfadjointView<Eigen::Lower>().rankUpdate(quadric, guides.weights[i]);
    right += guides.weights[i] * quadric;
  }
  const Eigen::LDLT<Eigen::Matrix<double, 6, 6>> factor = normal.selfadjointView<Eigen::Lower>().ldlt();
  if (factor.info() != Eigen::Success || !(factor.rcond() > 1e-12)) return false;
  const Vec6 m = factor.solve(right);
  if (!m.allFinite()) return false;
  Mat3 quadric_matrix;
  quadric_matrix << m[0], m[3], m[4], m[3], m[1], m[5], m[4], m[5], m[2];
  Eigen::SelfAdjointEigenSolver<Mat3> solver(quadric_matrix);
  if (solver.info() != Eigen::Success) return false;
  const Vec3 lambda = solver.eigenvalues();  // ascending: the longest axis first
  if (!(lambda[0] > 1e-12 * lambda[2])) return false;
  Mat3 rotation = solver.eigenvectors();
  if (rotation.determinant() < 0.0) rotation.col(2) = -rotation.col(2);
  guess.rotation = rotation;
  guess.axes = lambda.cwiseSqrt().cwiseInverse() * guides.max_radius;
  return true;
}

}  // namespace egk
