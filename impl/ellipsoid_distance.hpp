// Orthogonal distance from a point to an axis-aligned ellipsoid (paper eq. 7-9).
#pragma once
#include "types.hpp"

namespace egk {

struct ClosestPoint {
  Vec3 point;       // closest point on the ellipsoid (same frame as the query)
  double distance;  // signed: > 0 outside, < 0 inside, |distance| = |query - point|
};

// Ellipsoid sum_j (x_j / axes_j)^2 = 1 centred at the origin, axes > 0. Robust for points at the
// center, on or near the axes and for equal semi-axes: the largest root of eq. 8 is found by Newton's
// method safeguarded inside a bisection bracket, and the degenerate branches are treated explicitly.
ClosestPoint closest_point_on_ellipsoid(const Vec3& axes, const Vec3& query);

}  // namespace egk
