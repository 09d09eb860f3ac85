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
//
// t_hint (may be null): in, a guess of the Lagrange parameter t (x_j = e_j^2 y_j / (t + e_j^2)), e.g. the
// previous LM trial's for the same guide point, NaN for none; out, this call's t (NaN on the degenerate
// branches). A guess inside the root's bracket starts Newton there (the bracket keeps it safe), so nearby
// calls converge in about 2 iterations instead of 5; the result is the same root either way.
ClosestPoint closest_point_on_ellipsoid(const Vec3& axes, const Vec3& query, double* t_hint = nullptr);

}  // namespace egk
