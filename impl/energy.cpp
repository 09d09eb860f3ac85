#include "energy.hpp"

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

}  // namespace egk
