#include "ellipsoid_distance.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#define EGK_X86_LANES 1
#endif

namespace egk {
namespace {

constexpr int kMaxDim = 3;
constexpr double kStepTolerance = 1e-6;

// Largest root u = t + e_last^2 of F(u) = sum_i (k_i / (u + d_i))^2 - 1, k_i = e_i y_i, d_i = e_i^2 -
// e_last^2 (eq. 8 with t shifted so that the pole sits at u = 0). Every y_i > 0 and e is sorted
// descending. The root lies in [k_last, |k|]. Halley's method runs on psi(u) = (F(u) + 1)^(-1/2) - 1,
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
    // S = sum r_i^2 with r_i = k_i/(u+d_i); slope = sum r_i^2/(u+d_i) = -S'/2; bend = sum r_i^2/(u+d_i)^2 =
    // S''/6.
    double sum = 0.0, slope = 0.0, bend = 0.0;
    for (int i = 0; i < n; ++i) {
      const double inverse = 1.0 / (u + shift[i]);  // one division per axis (they pipeline)
      const double r2 = (k[i] * inverse) * (k[i] * inverse);
      sum += r2;
      slope += r2 * inverse;
      bend += r2 * inverse * inverse;
    }
    if (sum == 1.0) return u;
    (sum > 1.0 ? lo : hi) = u;
    // Halley's step on f = psi = S^(-1/2) - 1 with p = S^(-1/2): f' = p^3 slope,
    // f'' = 3 p^3 (p^2 slope^2 - bend), step = -2 f f' / (2 f'^2 - f f'').
    const double p = 1.0 / std::sqrt(sum), f = p - 1.0;
    const double p2_slope2 = p * p * slope * slope;
    double next = u - 2.0 * f * slope / (2.0 * p * p2_slope2 - 3.0 * f * (p2_slope2 - bend));
    // Halley's method converges cubically: a step below kStepTolerance * u leaves an error of order its
    // cube, far below rounding, so no confirming step is needed.
    if (std::abs(next - u) <= kStepTolerance * u) return next;
    if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);  // the step left the bracket: bisect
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

PreparedAxes::PreparedAxes(const Vec3& axes) {
  std::sort(order.begin(), order.end(), [&](int i, int j) { return axes[i] > axes[j]; });
  for (int k = 0; k < 3; ++k) sorted[k] = axes[order[k]];
  inverse_squared = axes.cwiseInverse().cwiseAbs2();
}

namespace {

// The closest point in the query's frame from the sorted-frame one x >= 0 and the unsigned distance.
ClosestPoint in_query_frame(const PreparedAxes& axes, const Vec3& query, const double* x, double distance) {
  ClosestPoint result;
  for (int k = 0; k < 3; ++k) result.point[axes.order[k]] = std::copysign(x[k], query[axes.order[k]]);
  const double level = query.cwiseAbs2().dot(axes.inverse_squared);
  result.distance = level > 1.0 ? distance : -distance;
  return result;
}

}  // namespace

ClosestPoint closest_point_on_ellipsoid(const PreparedAxes& axes, const Vec3& query, double* t_hint) {
  double e[3], y[3], x[3];
  for (int k = 0; k < 3; ++k) {
    e[k] = axes.sorted[k];
    y[k] = std::abs(query[axes.order[k]]);
  }
  return in_query_frame(axes, query, x, closest_sorted(3, e, y, x, t_hint));
}

namespace {

constexpr int kBatch = 16;          // queries solved side by side
constexpr int kLockstepSweeps = 4;  // Halley steps taken in lockstep before a query goes the scalar way

// W lanes of doubles (GCC/clang vector extensions) and their comparison masks (all bits set = true): W = 2
// is one SSE2 register (the x86-64 baseline), W = 4 one AVX2 register, used where the CPU has AVX2. On the
// baseline four lanes were no faster than scalar code (GCC splits and spills them).
template <int W>
struct Vectors {
  typedef double Lanes __attribute__((vector_size(8 * W)));
  typedef long Mask __attribute__((vector_size(8 * W)));
};

// Square roots of all lanes, one instruction on x86-64 (correctly rounded as std::sqrt: bit-identical;
// GCC does not vectorise the per-lane loop, and its lane shuffles took a tenth of the solver's time).
// (In place, by reference: a 32-byte vector passed by value between functions compiled for different
// instruction sets would change the calling convention, which clang refuses.)
#ifdef EGK_X86_LANES
inline void sqrt_lanes(Vectors<2>::Lanes& x) {
  x = reinterpret_cast<Vectors<2>::Lanes>(_mm_sqrt_pd(reinterpret_cast<__m128d>(x)));
}
__attribute__((target("avx2"))) inline void sqrt_lanes(Vectors<4>::Lanes& x) {
  x = reinterpret_cast<Vectors<4>::Lanes>(_mm256_sqrt_pd(reinterpret_cast<__m256d>(x)));
}
#else
template <class Lanes>
inline void sqrt_lanes(Lanes& x) {
  for (int l = 0; l < int(sizeof(Lanes) / sizeof(double)); ++l) x[l] = std::sqrt(x[l]);
}
#endif

template <class Lanes, class Mask>
[[gnu::always_inline]] inline Lanes select(const Mask& condition, const Lanes& if_true,
                                           const Lanes& if_false) {
  return Lanes((Mask(if_true) & condition) | (Mask(if_false) & ~condition));
}

// One lockstep Halley step of largest_root for W queries, with largest_root's arithmetic in its order (so
// each lane's root is bit-identical to the scalar's); finished lanes keep their root.
template <int W, class Lanes = typename Vectors<W>::Lanes, class Mask = typename Vectors<W>::Mask>
[[gnu::always_inline]] inline void halley_sweep(Lanes& u, Lanes& lo, Lanes& hi, Mask& done, const Lanes& k0,
                                                const Lanes& k1, const Lanes& k2, double shift0,
                                                double shift1) {
  const Lanes one = Lanes{} + 1.0;
  const Lanes inverse0 = one / (u + shift0), inverse1 = one / (u + shift1), inverse2 = one / u;
  const Lanes r0 = (k0 * inverse0) * (k0 * inverse0), r1 = (k1 * inverse1) * (k1 * inverse1),
              r2 = (k2 * inverse2) * (k2 * inverse2);
  const Lanes sum = r0 + r1 + r2;
  const Lanes slope = r0 * inverse0 + r1 * inverse1 + r2 * inverse2;
  const Lanes bend = r0 * inverse0 * inverse0 + r1 * inverse1 * inverse1 + r2 * inverse2 * inverse2;
  const Mask above = sum > one;
  const Lanes new_lo = select(above, u, lo), new_hi = select(above, hi, u);
  Lanes root = sum;
  sqrt_lanes(root);
  const Lanes p = one / root, f = p - one;
  const Lanes p2_slope2 = p * p * slope * slope;
  const Lanes next = u - 2.0 * f * slope / (2.0 * p * p2_slope2 - 3.0 * f * (p2_slope2 - bend));
  const Lanes step = next - u;
  const Mask exact = sum == one, converged = select(step < 0.0, -step, step) <= kStepTolerance * u;
  const Mask inside = (next > new_lo) & (next < new_hi);
  const Lanes bracketed = select(inside, next, 0.5 * (new_lo + new_hi));
  const Mask collapsed = new_hi - new_lo <= 1e-15 * new_hi;
  const Lanes result = select(exact, u, select(converged, next, bracketed));
  u = select(done, u, result);
  lo = select(done, lo, new_lo);
  hi = select(done, hi, new_hi);
  done = done | exact | converged | collapsed;
}

template <int W>
[[gnu::always_inline]] inline void solve_in_lockstep(const PreparedAxes& axes, const Vec3* queries,
                                                     std::size_t count, double* t_hints, ClosestPoint* out) {
  using Lanes = typename Vectors<W>::Lanes;
  using Mask = typename Vectors<W>::Mask;
  constexpr int kVectors = kBatch / W;
  const double* e = axes.sorted;
  const double e_last2 = e[2] * e[2];
  const double shift0 = e[0] * e[0] - e_last2, shift1 = e[1] * e[1] - e_last2;
  const double e2[3] = {e[0] * e[0], e[1] * e[1], e_last2};
  for (std::size_t start = 0; start < count; start += kBatch) {
    const int m = int(std::min<std::size_t>(kBatch, count - start));
    double y[kBatch][3];
    bool generic[kBatch];
    // Lanes past m solve a harmless dummy (a unit sphere, done from the start).
    Lanes k0[kVectors], k1[kVectors], k2[kVectors], u[kVectors], lo[kVectors], hi[kVectors];
    Lanes y0[kVectors], y1[kVectors], y2[kVectors];
    Mask done[kVectors];
    for (int v = 0; v < kVectors; ++v) {
      k0[v] = k1[v] = k2[v] = u[v] = lo[v] = hi[v] = y0[v] = y1[v] = y2[v] = Lanes{} + 1.0;
      done[v] = Mask{} - 1;
    }
    for (int j = 0; j < m; ++j) {
      const Vec3& q = queries[start + j];
      for (int a = 0; a < 3; ++a) y[j][a] = std::abs(q[axes.order[a]]);
      const double kj0 = e[0] * y[j][0], kj1 = e[1] * y[j][1], kj2 = e[2] * y[j][2];
      const double lower = kj2, upper = std::sqrt(kj0 * kj0 + kj1 * kj1 + kj2 * kj2);
      generic[j] = y[j][0] > 0.0 && y[j][1] > 0.0 && y[j][2] > 0.0 && upper > lower;
      const double* hint = t_hints ? &t_hints[start + j] : nullptr;
      const double guess = hint && std::isfinite(*hint) ? *hint + e_last2 : -1.0;
      const int v = j / W, l = j % W;
      k0[v][l] = kj0, k1[v][l] = kj1, k2[v][l] = kj2, lo[v][l] = lower, hi[v][l] = upper;
      y0[v][l] = y[j][0], y1[v][l] = y[j][1], y2[v][l] = y[j][2];
      u[v][l] = guess > lower && guess < upper ? guess : lower;
      done[v][l] = generic[j] ? 0 : -1;
    }
    const int vectors = (m + W - 1) / W;
    for (int sweep = 0; sweep < kLockstepSweeps; ++sweep) {
      Mask pending = Mask{};
      for (int v = 0; v < vectors; ++v) {
        halley_sweep<W>(u[v], lo[v], hi[v], done[v], k0[v], k1[v], k2[v], shift0, shift1);
        pending |= ~done[v];
      }
      long any = 0;
      for (int l = 0; l < W; ++l) any |= pending[l];
      if (!any) break;
    }
    // The closest points x_k = e_k^2 y_k / (u + d_k) and distances of the solved lanes, with
    // closest_sorted's arithmetic in its order (so bit-identical to it).
    Lanes x0[kVectors], x1[kVectors], x2[kVectors], distance[kVectors];
    for (int v = 0; v < vectors; ++v) {
      x0[v] = e2[0] * y0[v] / (u[v] + shift0);
      x1[v] = e2[1] * y1[v] / (u[v] + shift1);
      x2[v] = e2[2] * y2[v] / (u[v] + 0.0);
      const Lanes d2 = (x0[v] - y0[v]) * (x0[v] - y0[v]) + (x1[v] - y1[v]) * (x1[v] - y1[v]) +
                       (x2[v] - y2[v]) * (x2[v] - y2[v]);
      distance[v] = d2;
      sqrt_lanes(distance[v]);
    }
    for (int j = 0; j < m; ++j) {
      double* hint = t_hints ? &t_hints[start + j] : nullptr;
      const Vec3& q = queries[start + j];
      const int v = j / W, l = j % W;
      if (!(generic[j] && done[v][l])) {
        out[start + j] = closest_point_on_ellipsoid(axes, q, hint);
        continue;
      }
      if (hint) *hint = u[v][l] - e_last2;
      const double x[3] = {x0[v][l], x1[v][l], x2[v][l]};
      out[start + j] = in_query_frame(axes, q, x, distance[v][l]);
    }
  }
}

void solve_two_lanes(const PreparedAxes& axes, const Vec3* queries, std::size_t count, double* t_hints,
                     ClosestPoint* out) {
  solve_in_lockstep<2>(axes, queries, count, t_hints, out);
}

#ifdef EGK_X86_LANES
#define EGK_HAVE_AVX2_PATH 1
__attribute__((target("avx2"))) void solve_four_lanes(const PreparedAxes& axes, const Vec3* queries,
                                                      std::size_t count, double* t_hints, ClosestPoint* out) {
  solve_in_lockstep<4>(axes, queries, count, t_hints, out);
}
#endif

}  // namespace

bool closest_points_have_four_lanes() {
#ifdef EGK_HAVE_AVX2_PATH
  static const bool avx2 = __builtin_cpu_supports("avx2");
  return avx2;
#else
  return false;
#endif
}

void closest_points_on_ellipsoid(const PreparedAxes& axes, const Vec3* queries, std::size_t count,
                                 double* t_hints, ClosestPoint* out, int lanes) {
#ifdef EGK_HAVE_AVX2_PATH
  if (lanes == 4 || (lanes == 0 && closest_points_have_four_lanes()))
    return solve_four_lanes(axes, queries, count, t_hints, out);
#endif
  (void)lanes;
  solve_two_lanes(axes, queries, count, t_hints, out);
}

ClosestPoint closest_point_on_ellipsoid(const Vec3& axes, const Vec3& query, double* t_hint) {
  return closest_point_on_ellipsoid(PreparedAxes(axes), query, t_hint);
}

}  // namespace egk
