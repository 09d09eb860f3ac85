#include "energy.hpp"

#include <cmath>

#include "ellipsoid_distance.hpp"

namespace egk {
namespace {

template <bool kWithDerivatives>
EnergyValue evaluate(const Objective& objective, const Vec3& log_axes, const Mat3& rotation, Mat6* jtj,
                     Vec6* jtr) {
  const GuideSet& guides = *objective.guides;
  const Vec3 axes = log_axes.array().exp();
  const Vec3 inverse_axes2 = axes.cwiseInverse().cwiseAbs2();
  EnergyValue value;
  if constexpr (kWithDerivatives) {
    jtj->setZero();
    jtr->setZero();
  }
  for (std::size_t i = 0; i < guides.offsets.size(); ++i) {
    const double w = guides.weights[i];
    const Vec3 local = rotation.transpose() * guides.offsets[i];
    const ClosestPoint closest =
        closest_point_on_ellipsoid(axes, local, objective.root_hints ? &(*objective.root_hints)[i] : nullptr);
    value.paper += w * closest.distance * closest.distance;
    if constexpr (kWithDerivatives) {
      const Vec3& y = closest.point;
      const Vec3 gradient = inverse_axes2.cwiseProduct(y);  // D y*, half the gradient of F
      const double norm = gradient.norm();
      if (!(norm > 0.0)) continue;
      Vec6 row;
      row.head<3>() = -(y.cwiseProduct(gradient)) / norm;  // y_j^2 / e_j^2 = y_j * (D y)_j
      row.tail<3>() = gradient.cross(y) / norm;
      jtj->noalias() += w * row * row.transpose();
      *jtr += w * closest.distance * row;
    }
  }
  const Vec3 deviation = log_axes - objective.reference_log_axes;
  value.total = value.paper + objective.penalty_weight * deviation.squaredNorm();
  if constexpr (kWithDerivatives) {
    for (int j = 0; j < 3; ++j) {
      (*jtj)(j, j) += objective.penalty_weight;
      (*jtr)[j] += objective.penalty_weight * deviation[j];
    }
  }
  return value;
}

}  // namespace

EnergyValue energy(const Objective& objective, const Vec3& log_axes, const Mat3& rotation) {
  return evaluate<false>(objective, log_axes, rotation, nullptr, nullptr);
}

EnergyValue energy_normal_equations(const Objective& objective, const Vec3& log_axes, const Mat3& rotation,
                                    Mat6& jtj, Vec6& jtr) {
  return evaluate<true>(objective, log_axes, rotation, &jtj, &jtr);
}

}  // namespace egk
