#include "evaluate.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <thread>

#include "parallel.hpp"
#include "reconstruct.hpp"

namespace egk {
namespace {

// Runs body(k_begin, k_end) for `threads` contiguous z-slabs of the grid.
template <class Body>
void for_each_slab(const Grid& grid, unsigned threads, Body&& body) {
  const std::size_t nz = grid.dims[2];
  threads = std::max(1u, std::min<unsigned>(threads, unsigned(std::max<std::size_t>(nz, 1))));
  for_each_worker(threads, [&](unsigned t) { body(nz * t / threads, nz * (t + 1) / threads); });
}

// Grid index range [lo, hi) along one axis covering the world interval [a, b].
void index_range(const Grid& grid, int axis, double a, double b, std::size_t& lo, std::size_t& hi) {
  const double first = std::ceil((a - grid.origin[axis]) / grid.spacing[axis]);
  const double last = std::floor((b - grid.origin[axis]) / grid.spacing[axis]);
  const double n = double(grid.dims[axis]);
  lo = std::size_t(std::clamp(first, 0.0, n));
  hi = std::size_t(std::clamp(last + 1.0, 0.0, n));
  if (hi < lo) hi = lo;
}

}  // namespace

Grid grid_over_bounds(const std::vector<Vec3>& points, std::size_t n) {
  Grid grid;
  if (points.empty() || n < 2) return grid;
  Vec3 lo = points[0], hi = points[0];
  for (const Vec3& p : points) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  grid.origin = lo;
  grid.dims = {n, n, n};
  for (int a = 0; a < 3; ++a) grid.spacing[a] = hi[a] > lo[a] ? (hi[a] - lo[a]) / double(n - 1) : 1.0;
  return grid;
}

double truncation_level(double cutoff) {
  return std::log(1.0 / cutoff) / std::log(4.0);
}

void splat_kernels(const std::vector<Kernel>& kernels, const std::vector<char>& skip, double cutoff,
                   unsigned threads, Volume& volume) {
  const Grid& grid = volume.grid;
  volume.weight.assign(grid.size(), 0.0);
  volume.value_sum.assign(grid.size(), 0.0);
  clamp_band(kernels, volume.lo, volume.hi);
  const double q_max = truncation_level(cutoff);
  // Per kernel: quadric and the half extents of the truncated ellipsoid x^T Q x <= q_max, which are
  // sqrt(q_max * (Q^-1)_ii) with Q^-1 = R diag(a^2) R^T.
  std::vector<Mat3> quadrics(kernels.size());
  std::vector<Vec3> extents(kernels.size());
  for (std::size_t k = 0; k < kernels.size(); ++k) {
    const Kernel& kernel = kernels[k];
    quadrics[k] = quadric_of(kernel);
    const Mat3 covariance =
        kernel.rotation * kernel.axes.cwiseAbs2().asDiagonal() * kernel.rotation.transpose();
    extents[k] = (q_max * covariance.diagonal()).cwiseSqrt();
  }
  for_each_slab(grid, threads, [&](std::size_t z_begin, std::size_t z_end) {
    for (std::size_t k = 0; k < kernels.size(); ++k) {
      if (!skip.empty() && skip[k]) continue;
      const Kernel& kernel = kernels[k];
      std::size_t lo[3], hi[3];
      for (int a = 0; a < 3; ++a)
        index_range(grid, a, kernel.center[a] - extents[k][a], kernel.center[a] + extents[k][a], lo[a],
                    hi[a]);
      lo[2] = std::max(lo[2], z_begin);
      hi[2] = std::min(hi[2], z_end);
      const Mat3& Q = quadrics[k];
      // q(x) along a row is quadratic in x: q = q0 + 2 t (Q d)_x s + t^2 Q_xx s^2 (t in grid steps).
      const double quadratic = Q(0, 0) * grid.spacing[0] * grid.spacing[0];
      // g = amp 0.25^q(t) = amp 2^(-2 q(t)): g(t+1) = g(t) ratio(t), ratio(t+1) = ratio(t) step_factor.
      const double step_factor = std::exp2(-4.0 * quadratic);
      const double term_step = kernel.gradient[0] * grid.spacing[0];
      for (std::size_t z = lo[2]; z < hi[2]; ++z)
        for (std::size_t y = lo[1]; y < hi[1]; ++y) {
          const Vec3 row_start = grid.point(lo[0], y, z) - kernel.center;
          // The kernel's linear term along the row: c + grad . d = term0 + t term_step.
          const double term0 = kernel.coefficient + kernel.gradient.dot(row_start);
          const double q0 = row_start.dot(Q * row_start);
          const double linear = 2.0 * Q.row(0).dot(row_start) * grid.spacing[0];
          // The row's part inside q <= q_max, from the quadratic's roots (t in grid steps from lo[0]).
          const double discriminant = linear * linear - 4.0 * quadratic * (q0 - q_max);
          if (!(discriminant >= 0.0) || !(quadratic > 0.0)) continue;
          const double root = std::sqrt(discriminant);
          const double t_first = std::ceil((-linear - root) / (2.0 * quadratic));
          const double t_last = std::floor((-linear + root) / (2.0 * quadratic));
          const std::size_t first = lo[0] + std::size_t(std::max(0.0, t_first));
          const std::size_t end = std::min(hi[0], lo[0] + std::size_t(std::max(-1.0, t_last) + 1.0));
          if (first >= end) continue;
          std::size_t v = grid.index(first, y, z);
          const double t0 = double(first - lo[0]);
          if (quadratic > 20.0) {  // steps wider than the kernel: the recurrence's ratio could overflow
            for (std::size_t x = first; x < end; ++x, ++v) {
              const double t = double(x - lo[0]);
              const double g = kernel.amplitude * std::exp2(-2.0 * (q0 + t * (linear + t * quadratic)));
              volume.weight[v] += g;
              volume.value_sum[v] += g * (term0 + t * term_step);
            }
            continue;
          }
          // Two multiplications per grid point instead of an exp (the recurrence above).
          double g = kernel.amplitude * std::exp2(-2.0 * (q0 + t0 * (linear + t0 * quadratic)));
          double ratio = std::exp2(-2.0 * (linear + (2.0 * t0 + 1.0) * quadratic));
          double t = t0;
          for (std::size_t x = first; x < end; ++x, ++v, t += 1.0) {
            volume.weight[v] += g;
            volume.value_sum[v] += g * (term0 + t * term_step);
            g *= ratio;
            ratio *= step_factor;
          }
        }
    }
  });
}

void mark_inside(const std::vector<Vec3>& points, const std::vector<double>& values,
                 const std::vector<Tet>& tets, unsigned threads, Volume& volume) {
  const Grid& grid = volume.grid;
  volume.inside.assign(grid.size(), 0);
  volume.linear.assign(grid.size(), std::numeric_limits<double>::quiet_NaN());
  for_each_slab(grid, threads, [&](std::size_t z_begin, std::size_t z_end) {
    for (const Tet& t : tets) {
      const Vec3& p0 = points[t[0]];
      Mat3 edges;
      edges << points[t[1]] - p0, points[t[2]] - p0, points[t[3]] - p0;
      const double det = edges.determinant();
      const double scale = edges.col(0).norm() * edges.col(1).norm() * edges.col(2).norm();
      if (!(std::abs(det) > 1e-12 * scale)) continue;  // flat: contains no volume
      const Mat3 inverse = edges.inverse();
      Vec3 lo_world = p0, hi_world = p0;
      for (int j = 1; j < 4; ++j) {
        lo_world = lo_world.cwiseMin(points[t[j]]);
        hi_world = hi_world.cwiseMax(points[t[j]]);
      }
      // The box is widened by as much as the barycentric tolerance admits, so that grid points on a
      // boundary face (up to rounding) are tested.
      const double tolerance = 1e-12;
      const Vec3 slack = Vec3::Constant(1e-9 * (hi_world - lo_world).maxCoeff());
      lo_world -= slack;
      hi_world += slack;
      std::size_t lo[3], hi[3];
      for (int a = 0; a < 3; ++a) index_range(grid, a, lo_world[a], hi_world[a], lo[a], hi[a]);
      lo[2] = std::max(lo[2], z_begin);
      hi[2] = std::min(hi[2], z_end);
      for (std::size_t z = lo[2]; z < hi[2]; ++z)
        for (std::size_t y = lo[1]; y < hi[1]; ++y)
          for (std::size_t x = lo[0]; x < hi[0]; ++x) {
            const std::size_t v = grid.index(x, y, z);
            if (volume.inside[v]) continue;
            const Vec3 b = inverse * (grid.point(x, y, z) - p0);
            const double b0 = 1.0 - b.sum();
            if (b.minCoeff() < -tolerance || b0 < -tolerance) continue;
            volume.inside[v] = 1;
            if (!values.empty())
              volume.linear[v] =
                  b0 * values[t[0]] + b[0] * values[t[1]] + b[1] * values[t[2]] + b[2] * values[t[3]];
          }
    }
  });
}

VolumeStats volume_stats(const Volume& volume) {
  VolumeStats stats;
  double sum_inside = 0.0, sum_all = 0.0, squares = 0.0;
  stats.min_weight = std::numeric_limits<double>::infinity();
  for (std::size_t v = 0; v < volume.weight.size(); ++v) {
    const double c = volume.weight[v];
    sum_all += c;
    if (!volume.inside[v]) continue;
    ++stats.inside_points;
    sum_inside += c;
    squares += (c - 1.0) * (c - 1.0);
    stats.max_weight = std::max(stats.max_weight, c);
    stats.min_weight = std::min(stats.min_weight, c);
  }
  if (stats.inside_points > 0) {
    stats.S = std::sqrt(squares / double(stats.inside_points));
    stats.mean_weight = sum_inside / double(stats.inside_points);
  } else {
    stats.min_weight = 0.0;
  }
  stats.leakage = sum_all > 0.0 ? (sum_all - sum_inside) / sum_all : 0.0;
  return stats;
}

Volume evaluate_ensemble(const FitResult& result, const std::vector<char>& skip,
                         const EvalSettings& settings) {
  check(settings);
  std::vector<Vec3> centers(result.kernels.size());
  std::vector<double> values(result.kernels.size());
  for (std::size_t i = 0; i < centers.size(); ++i) {
    centers[i] = result.kernels[i].center;
    values[i] = result.kernels[i].value;
  }
  Volume volume;
  if (settings.dims[0] != 0) {
    for (int a = 0; a < 3; ++a) volume.grid.dims[a] = settings.dims[a];
    volume.grid.origin = settings.origin;
    volume.grid.spacing = settings.spacing;
  } else {
    volume.grid = grid_over_bounds(centers, settings.grid);
  }
  const unsigned threads = worker_threads(settings.threads);
  splat_kernels(result.kernels, skip, settings.cutoff, threads, volume);
  if (!settings.density_only) mark_inside(centers, values, result.tets, threads, volume);
  return volume;
}

}  // namespace egk
