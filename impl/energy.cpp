#include "energy.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "ellipsoid_distance.hpp"

namespace egk {
namespace {

// What evaluate() fills in beyond the energy (all null: the energy alone).
struct Derivatives {
  Mat6* jtj = nullptr;
  Vec6* jtr = nullptr;
  JacobianRows* rows = nullptr;
  const JacobianRows* earlier_rows = nullptr;
  Vec6* earlier_jtr = nullptr;
};

// jtj's lower half += w row row^T, in the order of Eigen's rankUpdate (column c: (w row_c) row_r), which
// it replaces: as an out-of-line call per guide point that took 12 % of a scattered fit.
inline void add_lower_rank_one(Mat6& jtj, const Vec6& row, double w) {
  for (int c = 0; c < 6; ++c) {
    const double scaled = w * row[c];
    for (int r = c; r < 6; ++r) jtj(r, c) += scaled * row[r];
  }
}

template <bool kWithDerivatives>
EnergyValue evaluate(const Objective& objective, const Vec3& log_axes, const Mat3& rotation,
                     const Derivatives& out) {
  const GuideSet& guides = *objective.guides;
  const Vec3 axes = log_axes.array().exp();
  const PreparedAxes prepared(axes);
  const Vec3& inverse_axes2 = prepared.inverse_squared;
  EnergyValue value;
  if constexpr (kWithDerivatives) {
    out.jtj->setZero();
    out.jtr->setZero();
    if (out.rows) out.rows->resize(guides.offsets.size());
    if (out.earlier_jtr) out.earlier_jtr->setZero();
  }
  // The guide points in blocks: their closest points solved together (closest_points_on_ellipsoid),
  // then the residuals and rows accumulated in order.
  constexpr std::size_t kBlock = 64;
  Vec3 local[kBlock];
  ClosestPoint closest[kBlock];
  double* hints = objective.root_hints ? objective.root_hints->data() : nullptr;
  for (std::size_t start = 0; start < guides.offsets.size(); start += kBlock) {
    const std::size_t count = std::min(kBlock, guides.offsets.size() - start);
    for (std::size_t j = 0; j < count; ++j) local[j] = rotation.transpose() * guides.offsets[start + j];
    closest_points_on_ellipsoid(prepared, local, count, hints ? hints + start : nullptr, closest);
    for (std::size_t j = 0; j < count; ++j) {
      const std::size_t i = start + j;
      const double w = guides.weights[i];
      const double distance = closest[j].distance;
      value.paper += w * distance * distance;
      if constexpr (kWithDerivatives) {
        const Vec3& y = closest[j].point;
        const Vec3 gradient = inverse_axes2.cwiseProduct(y);  // D y*, half the gradient of F
        const double norm = gradient.norm();
        Vec6 row = Vec6::Zero();
        if (norm > 0.0) {
          const double inverse_norm = 1.0 / norm;
          row.head<3>() = -(y.cwiseProduct(gradient)) * inverse_norm;  // y_j^2 / e_j^2 = y_j * (D y)_j
          row.tail<3>() = gradient.cross(y) * inverse_norm;
          add_lower_rank_one(*out.jtj, row, w);
          *out.jtr += w * distance * row;
        }
        if (out.rows) (*out.rows)[i] = row;
        if (out.earlier_jtr) *out.earlier_jtr += w * distance * (*out.earlier_rows)[i];
      }
    }
  }
  const Vec3 deviation = log_axes - objective.reference_log_axes;
  value.total = value.paper + objective.penalty_weight * deviation.squaredNorm();
  if constexpr (kWithDerivatives) {
    *out.jtj = out.jtj->template selfadjointView<Eigen::Lower>();  // the upper half from the lower
    for (int j = 0; j < 3; ++j) {
      (*out.jtj)(j, j) += objective.penalty_weight;
      (*out.jtr)[j] += objective.penalty_weight * deviation[j];
      if (out.earlier_jtr) (*out.earlier_jtr)[j] += objective.penalty_weight * deviation[j];
    }
  }
  return value;
}

}  // namespace

EnergyValue energy(const Objective& objective, const Vec3& log_axes, const Mat3& rotation) {
  return evaluate<false>(objective, log_axes, rotation, Derivatives{});
}

EnergyValue energy_normal_equations(const Objective& objective, const Vec3& log_axes, const Mat3& rotation,
                                    Mat6& jtj, Vec6& jtr) {
  return evaluate<true>(objective, log_axes, rotation, Derivatives{&jtj, &jtr});
}

EnergyValue energy_normal_equations(const Objective& objective, const Vec3& log_axes, const Mat3& rotation,
                                    Mat6& jtj, Vec6& jtr, JacobianRows& rows,
                                    const JacobianRows* earlier_rows, Vec6* earlier_jtr) {
  const bool with_earlier =
      earlier_rows && earlier_jtr && earlier_rows->size() == objective.guides->offsets.size();
  Derivatives out{&jtj, &jtr, &rows};
  if (with_earlier) out.earlier_rows = earlier_rows, out.earlier_jtr = earlier_jtr;
  return evaluate<true>(objective, log_axes, rotation, out);
}

EnergyValue defect_energy(const DefectObjective& objective, const Vec3& log_axes, const Mat3& rotation) {
  const Vec3 s = log_axes.cwiseMax(objective.log_lower).cwiseMin(objective.log_upper);
  const Vec3 axes = s.array().exp();
  const Mat3 quadric = rotation * axes.cwiseInverse().cwiseAbs2().asDiagonal() * rotation.transpose();
  const double amplitude = objective.mass / axes.prod();
  const double ln4 = std::log(4.0);
  // M at every point with this kernel's term added, in the normalised metric: T M T.
  std::vector<Mat3> moment(objective.points.size());
  for (std::size_t p = 0; p < objective.points.size(); ++p) {
    const DefectPoint& point = objective.points[p];
    const Vec3& d = point.offset;
    const double q = d.dot(quadric * d);
    const double w = q > objective.q_max ? 0.0 : amplitude * std::exp(-ln4 * q);
    const double total = point.weight + w;
    moment[p] = total > 0.0 ? Mat3(objective.normaliser * ((point.moment + w * d * d.transpose()) / total) *
                                   objective.normaliser)
                            : Mat3::Zero();
  }
  double defect = 0.0, weight = 0.0;
  for (const DefectSample& sample : objective.samples) {
    Mat3 difference = moment[sample.point];
    for (int v = 0; v < 4; ++v)
      if (sample.lambda[v] != 0.0) difference -= sample.lambda[v] * moment[sample.vertex[v]];
    defect += sample.weight * difference.squaredNorm();
    weight += sample.weight;
  }
  EnergyValue value;
  value.paper = weight > 0.0 ? defect / weight : 0.0;
  // The penalty: the affine-invariant distance of the covariance from the reference's, |log(T Sigma T)|^2 /
  // 4, which is |s - s_ref|^2 when only the axes change, and also counts a turn of an anisotropic kernel.
  const Mat3 relative = objective.normaliser * rotation * axes.cwiseAbs2().asDiagonal() *
                        rotation.transpose() * objective.normaliser;
  const Eigen::SelfAdjointEigenSolver<Mat3> eigen(relative, Eigen::EigenvaluesOnly);
  const Vec3 log_eigen = eigen.eigenvalues().cwiseMax(1e-300).array().log();
  value.total = value.paper + objective.penalty_weight * 0.25 * log_eigen.squaredNorm();
  return value;
}

}  // namespace egk
