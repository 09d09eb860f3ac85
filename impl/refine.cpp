#include "refine.hpp"

#include <algorithm>
#include <cmath>
#include <thread>

#include "evaluate.hpp"
#include "ghosts.hpp"
#include "reconstruct.hpp"

namespace egk {
namespace {

struct Samples {
  std::vector<Vec3> position;
  std::vector<double> weight;
  std::vector<double> target;  // 1 inside the mesh, 0 just outside
};

// Centroids of the non-flat tetrahedra (target 1) and, with outside_weight > 0, of the tetrahedra
// mirrored across the boundary faces (target 0), weighted by volume.
Samples mesh_samples(const std::vector<Kernel>& kernels, const std::vector<Tet>& tets,
                     double outside_weight) {
  std::vector<Vec3> points(kernels.size());
  for (std::size_t i = 0; i < kernels.size(); ++i) points[i] = kernels[i].center;
  std::vector<Tet> all = tets;
  if (outside_weight > 0.0) add_mirror_ghosts(points, all);
  Samples samples;
  for (std::size_t n = 0; n < all.size(); ++n) {
    const Tet& t = all[n];
    const Vec3& p0 = points[t[0]];
    const Vec3 a = points[t[1]] - p0, b = points[t[2]] - p0, c = points[t[3]] - p0;
    const double volume = std::abs(a.dot(b.cross(c))) / 6.0;
    if (!(volume > 1e-12 * a.norm() * b.norm() * c.norm())) continue;
    const bool outside = n >= tets.size();
    samples.position.push_back(p0 + (a + b + c) / 4.0);
    samples.weight.push_back(outside ? outside_weight * volume : volume);
    samples.target.push_back(outside ? 0.0 : 1.0);
  }
  return samples;
}

// Uniform bucket grid over the samples for range queries.
struct Buckets {
  Vec3 origin;
  double size = 1.0;
  std::array<std::size_t, 3> dims{{1, 1, 1}};
  std::vector<std::size_t> start;  // CSR over buckets
  std::vector<std::size_t> items;

  std::size_t cell(int axis, double x) const {
    const double c = std::floor((x - origin[axis]) / size);
    return std::size_t(std::clamp(c, 0.0, double(dims[axis] - 1)));
  }
  std::size_t index(std::size_t i, std::size_t j, std::size_t k) const {
    return i + dims[0] * (j + dims[1] * k);
  }

  explicit Buckets(const std::vector<Vec3>& points) {
    Vec3 lo = points[0], hi = points[0];
    for (const Vec3& p : points) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
    origin = lo;
    const Vec3 extent = (hi - lo).cwiseMax(1e-300);
    size = std::cbrt(extent.prod() / std::max<double>(1.0, double(points.size()) / 4.0));
    if (!(size > 0.0)) size = extent.maxCoeff();
    for (int a = 0; a < 3; ++a) dims[a] = std::min<std::size_t>(1024, std::size_t(extent[a] / size) + 1);
    start.assign(dims[0] * dims[1] * dims[2] + 1, 0);
    std::vector<std::size_t> bucket(points.size());
    for (std::size_t s = 0; s < points.size(); ++s) {
      bucket[s] = index(cell(0, points[s][0]), cell(1, points[s][1]), cell(2, points[s][2]));
      ++start[bucket[s] + 1];
    }
    for (std::size_t b = 0; b + 1 < start.size(); ++b) start[b + 1] += start[b];
    items.resize(points.size());
    std::vector<std::size_t> fill(start.begin(), start.end() - 1);
    for (std::size_t s = 0; s < points.size(); ++s) items[fill[bucket[s]]++] = s;
  }
};

struct Entry {
  std::uint32_t sample;
  float g;
};

}  // namespace

RefineStats refine_amplitudes(std::vector<Kernel>& kernels, const std::vector<char>& skip,
                              const std::vector<Tet>& tets, double cutoff, int max_iterations,
                              unsigned threads, double outside_weight) {
  RefineStats stats;
  const Samples samples = mesh_samples(kernels, tets, outside_weight);
  stats.samples = samples.position.size();
  if (samples.position.empty()) return stats;
  const Buckets buckets(samples.position);
  const double q_max = truncation_level(cutoff), ln4 = std::log(4.0);

  // G, one row per kernel: the samples inside its truncated support and g there.
  std::vector<std::vector<Entry>> rows(kernels.size());
  threads = std::max(1u, threads);
  std::vector<std::thread> pool;
  for (unsigned t = 0; t < threads; ++t)
    pool.emplace_back([&, t] {
      for (std::size_t k = t; k < kernels.size(); k += threads) {
        if (!skip.empty() && skip[k]) continue;
        const Kernel& kernel = kernels[k];
        const Mat3 Q = quadric_of(kernel);
        const Mat3 covariance =
            kernel.rotation * kernel.axes.cwiseAbs2().asDiagonal() * kernel.rotation.transpose();
        const Vec3 extent = (q_max * covariance.diagonal()).cwiseSqrt();
        std::size_t lo[3], hi[3];
        for (int a = 0; a < 3; ++a) {
          lo[a] = buckets.cell(a, kernel.center[a] - extent[a]);
          hi[a] = buckets.cell(a, kernel.center[a] + extent[a]);
        }
        for (std::size_t z = lo[2]; z <= hi[2]; ++z)
          for (std::size_t y = lo[1]; y <= hi[1]; ++y)
            for (std::size_t x = lo[0]; x <= hi[0]; ++x) {
              const std::size_t b = buckets.index(x, y, z);
              for (std::size_t n = buckets.start[b]; n < buckets.start[b + 1]; ++n) {
                const std::size_t s = buckets.items[n];
                const Vec3 d = samples.position[s] - kernel.center;
                const double q = d.dot(Q * d);
                if (q <= q_max) rows[k].push_back({std::uint32_t(s), float(std::exp(-ln4 * q))});
              }
            }
      }
    });
  for (auto& thread : pool) thread.join();

  std::vector<double> amplitude(kernels.size(), 1.0), weight_sum(samples.position.size());
  double total_weight = 0.0;
  for (double w : samples.weight) total_weight += w;
  auto sample_sums = [&] {
    std::fill(weight_sum.begin(), weight_sum.end(), 0.0);
    for (std::size_t k = 0; k < kernels.size(); ++k)
      for (const Entry& e : rows[k]) weight_sum[e.sample] += amplitude[k] * double(e.g);
    double squares = 0.0;
    for (std::size_t s = 0; s < weight_sum.size(); ++s)
      squares +=
          samples.weight[s] * (weight_sum[s] - samples.target[s]) * (weight_sum[s] - samples.target[s]);
    return std::sqrt(squares / total_weight);
  };
  stats.rms_before = sample_sums();
  for (stats.iterations = 0; stats.iterations < max_iterations; ++stats.iterations) {
    double largest_change = 0.0;
    for (std::size_t k = 0; k < kernels.size(); ++k) {
      if (rows[k].empty()) continue;
      double numerator = 0.0, denominator = 0.0;
      for (const Entry& e : rows[k]) {
        const double wg = samples.weight[e.sample] * double(e.g);
        numerator += wg * samples.target[e.sample];
        denominator += wg * weight_sum[e.sample];
      }
      if (!(denominator > 0.0)) continue;
      const double factor = numerator / denominator;
      amplitude[k] *= factor;
      largest_change = std::max(largest_change, std::abs(factor - 1.0));
    }
    stats.rms_after = sample_sums();
    if (largest_change < 1e-6) break;
  }
  stats.min_amplitude = 1e300;
  stats.max_amplitude = 0.0;
  for (std::size_t k = 0; k < kernels.size(); ++k) {
    if (!skip.empty() && skip[k]) continue;
    kernels[k].amplitude = amplitude[k];
    stats.min_amplitude = std::min(stats.min_amplitude, amplitude[k]);
    stats.max_amplitude = std::max(stats.max_amplitude, amplitude[k]);
  }
  return stats;
}

RefineStats refine_ensemble(FitResult& result, const std::vector<char>& skip,
                            const RefineSettings& settings) {
  check(settings);
  for (Kernel& k : result.kernels) k.amplitude = 1.0;
  const RefineStats stats =
      refine_amplitudes(result.kernels, skip, result.tets, settings.cutoff, settings.max_iterations,
                        worker_threads(settings.threads), settings.outside_weight);
  for (std::size_t i = 0; i < result.kernels.size(); ++i)
    result.kernels[i].amplitude = result.kernels[result.representative[i]].amplitude;
  result.refined = true;
  // The coefficients depend on the amplitudes: the kernels' terms are computed again.
  if (result.terms != Terms::Plain) store_terms(result, result.terms, worker_threads(settings.threads));
  return stats;
}

}  // namespace egk
