#include "ellipsoid_distance.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

namespace egk {
namespace {

constexpr int kMaxDim = 3;
constexpr double kStepTolerance = 1e-9;

// Largest root u = t + e_last^2 of F(u) = sum_i (k_i / (u + d_i))^2 - 1, k_i = e_i y_i, d_i = e_i^2 -
// e_last^2 (eq. 8 with t shifted so that the pole sits at u = 0). Every y_i > 0 and e is sorted
// descending. The root lies in [k_last, |k|]. Newton's method runs on psi(u) = (F(u) + 1)^(-1/2) - 1,
// which is exactly linear for a sphere and nearly linear otherwise (F itself has a pole at u = 0 that
// makes plain Newton crawl), and is safeguarded by bisection inside the shrinking bracket.
double largest_root(int n, const double* e, const double* y, double u_guess) {
  const double e_last2 = e[n - 1] * e[n - 1];
  std::array<double, kMaxDim> shift{}, k{};
  double norm2 = 0.0;
  for (int i = 0; i < n; ++i) {
    shift[i] = e[i] * e[i] - e_last2;
    k[i] = e[i] * y[i];
    norm2 += k[i] * k[i];
  }
  double lo = k[n - 1], hi = std::sqrt(norm2);
  if (!(hi > lo)) return lo;
  double u = u_guess > lo && u_guess < hi ? u_guess : lo;
  for (int iteration = 0; iteration < 100; ++iteration) {
    double sum = 0.0, slope = 0.0;  // S = sum (k/(u+d))^2, and sum k^2/(u+d)^3 = -S'/2
    for (int i = 0; i < n; ++i) {
      const double inverse = 1.0 / (u + shift[i]);  // one division per axis (they pipeline)
      const double r2 = (k[i] * inverse) * (k[i] * inverse);
      sum += r2;
      slope += r2 * inverse;
    }
    if (sum == 1.0) return u;
    (sum > 1.0 ? lo : hi) = u;
    const double psi = 1.0 / std::sqrt(sum);
    const double dpsi = slope * psi * psi * psi;  // psi' = S^(-3/2) sum k^2/(u+d)^3 > 0
    double next = u - (psi - 1.0) / dpsi;
    // Newton on the nearly linear psi converges quadratically: a step below kStepTolerance * u leaves
    // an error of order its square, far below rounding, so one more confirming step is not needed.
    if (std::abs(next - u) <= kStepTolerance * u) return next;
    if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);  // Newton left the bracket: bisect
    if (hi - lo <= 1e-15 * hi) return next;
    u = next;
  }
  return u;
}

// Closest point for sorted axes e (descending) and a query with y >= 0; writes x >= 0, returns |x-y|.
double closest_sorted(int n, const double* e, const double* y, double* x, double* t_hint) {
  if (y[n - 1] > 0.0) {
    // Components with y_i = 0 (i < last) have x_i = 0: the root is > -e_last^2 > -e_i^2.
    std::array<double, kMaxDim> sub_e{}, sub_y{};
    std::array<int, kMaxDim> which{};
    int m = 0;
    for (int i = 0; i < n; ++i) {
      x[i] = 0.0;
      if (y[i] > 0.0) {
        sub_e[m] = e[i];
        sub_y[m] = y[i];
        which[m++] = i;
      }
    }
    const double e_last2 = sub_e[m - 1] * sub_e[m - 1];
    const double guess = t_hint && std::isfinite(*t_hint) ? *t_hint + e_last2 : -1.0;
    const double u = largest_root(m, sub_e.data(), sub_y.data(), guess);
    if (t_hint) *t_hint = u - e_last2;
    for (int k = 0; k < m; ++k) {
      const double shift = sub_e[k] * sub_e[k] - e_last2;
      x[which[k]] = sub_e[k] * sub_e[k] * sub_y[k] / (u + shift);
    }
  } else if (n == 1) {
    if (t_hint) *t_hint = std::numeric_limits<double>::quiet_NaN();
    x[0] = e[0];  // query at the center of a segment
  } else {
    // y_last = 0: the closest point may leave the plane x_last = 0 (t = -e_last^2), which happens
    // when the query is deep enough inside; otherwise solve the problem in that plane.
    const double e_last2 = e[n - 1] * e[n - 1];
    double discriminant = 1.0;
    bool off_plane = true;
    for (int i = 0; i < n - 1 && off_plane; ++i) {
      const double denominator = e[i] * e[i] - e_last2;
      const double numerator = e[i] * y[i];
      if (!(numerator < denominator)) {
        off_plane = false;
        break;
      }
      const double ratio = numerator / denominator;
      x[i] = e[i] * ratio;
      discriminant -= ratio * ratio;
    }
    if (off_plane && discriminant > 0.0) {
      if (t_hint) *t_hint = std::numeric_limits<double>::quiet_NaN();
      x[n - 1] = e[n - 1] * std::sqrt(discriminant);
    } else {
      x[n - 1] = 0.0;
      closest_sorted(n - 1, e, y, x, t_hint);
    }
  }
  double d2 = 0.0;
  for (int i = 0; i < n; ++i) d2 += (x[i] - y[i]) * (x[i] - y[i]);
  return std::sqrt(d2);
}

}  // namespace

ClosestPoint closest_point_on_ellipsoid(const Vec3& axes, const Vec3& query, double* t_hint) {
  std::array<int, 3> order{0, 1, 2};
  std::sort(order.begin(), order.end(), [&](int i, int j) { return axes[i] > axes[j]; });
  double e[3], y[3], x[3];
  for (int k = 0; k < 3; ++k) {
    e[k] = axes[order[k]];
    y[k] = std::abs(query[order[k]]);
  }
  const double distance = closest_sorted(3, e, y, x, t_hint);
  ClosestPoint result;
  double level = 0.0;
  for (int k = 0; k < 3; ++k) {
    const int axis = order[k];
    result.point[axis] = std::copysign(x[k], query[axis]);
    level += (query[axis] / axes[axis]) * (query[axis] / axes[axis]);
  }
  result.distance = level > 1.0 ? distance : -distance;
  return result;
}

}  // namespace egk
