// Orthogonal distance from a point to an axis-aligned ellipsoid (paper eq. 7-9).
#pragma once
#include <array>
#include <cstddef>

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

// The semi-axes prepared once for many queries (the guide points of one LM trial): sorted, and 1/axes^2.
struct PreparedAxes {
  explicit PreparedAxes(const Vec3& axes);
  std::array<int, 3> order{0, 1, 2};  // axis indices by decreasing semi-axis
  double sorted[3];                   // the semi-axes in that order
  Vec3 inverse_squared;               // 1 / axes^2, in the axes' own order
};
ClosestPoint closest_point_on_ellipsoid(const PreparedAxes& axes, const Vec3& query,
                                        double* t_hint = nullptr);

// The same for `count` queries (t_hints: null or one per query), bit-identical to calling the above for
// each: the common case (no zero component) is solved side by side, 16 queries at a time, so that their
// latencies overlap; the rest, and a query not converged after 4 steps, take the one-query path.
// lanes: 0 = the widest the CPU has (4 with AVX2, else 2); 2 or 4 to choose (tests; 4 needs AVX2).
void closest_points_on_ellipsoid(const PreparedAxes& axes, const Vec3* queries, std::size_t count,
                                 double* t_hints, ClosestPoint* out, int lanes = 0);
// True if this build and CPU solve four queries per vector (x86-64 with AVX2).
bool closest_points_have_four_lanes();

}  // namespace egk
