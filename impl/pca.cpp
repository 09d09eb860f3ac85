#include "pca.hpp"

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

}  // namespace egk
