// Evaluation of an ensemble (paper section 4): resampling onto a regular grid, the inside-mesh test,
// piecewise-linear reference interpolation and the eq. 10 statistics.
#pragma once
#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "pipeline.hpp"
#include "settings.hpp"
#include "triangulation.hpp"

namespace egk {

struct Grid {
  Vec3 origin = Vec3::Zero();
  Vec3 spacing = Vec3::Ones();
  std::array<std::size_t, 3> dims{{0, 0, 0}};
  std::size_t size() const { return dims[0] * dims[1] * dims[2]; }
  std::size_t index(std::size_t i, std::size_t j, std::size_t k) const {
    return i + dims[0] * (j + dims[1] * k);
  }
  Vec3 point(std::size_t i, std::size_t j, std::size_t k) const {
    return origin + spacing.cwiseProduct(Vec3(double(i), double(j), double(k)));
  }
};

// n points per axis spanning the bounding box of the points (inclusive), n >= 2.
Grid grid_over_bounds(const std::vector<Vec3>& points, std::size_t n);

// g = amplitude * 0.25^q is truncated where g/amplitude < cutoff, i.e. beyond q_max = log_4(1/cutoff).
double truncation_level(double cutoff);

// The resampled ensemble. Its fields follow the reconstruction contract (egk.h, "The reconstruction
// contract"; impl/reconstruct.hpp, R1): with w_k(v) = amp_k 0.25^q_k(v), truncated (0) where
// 0.25^q_k(v) < cutoff,
//   weight[v]    = sum_k w_k(v)                                       (eq. 10's C)
//   value_sum[v] = sum_k w_k(v) (c_k + grad_k . (v - x_k))             (the first-order sum)
// c_k = Kernel::coefficient, grad_k = Kernel::gradient. For plain terms (c_k = f_k, grad_k = 0)
// value_sum is the paper's sum_k amp_k f_k g_k(v). The normalised density (density_at) is
// value_sum / weight clamped to [lo, hi]: what reconstruct_at of stored_reconstruction gives at v.
struct Volume {
  Grid grid;
  std::vector<double> weight;     // sum_k w_k(v)
  std::vector<double> value_sum;  // sum_k w_k(v) (c_k + grad_k . (v - x_k))
  std::vector<char> inside;       // v lies in a tetrahedron of the mesh
  std::vector<double> linear;     // barycentric interpolation of the values (NaN outside)
  // The contract's clamp of the density: [min - m (max - min), max + m (max - min)] over the values of
  // the kernels that are neither duplicates nor ghost points, m = kClampMargin (reconstruct.hpp);
  // unbounded when there is no such kernel.
  double lo = -HUGE_VAL, hi = HUGE_VAL;
};

// Adds every kernel whose `skip` entry is false to weight and value_sum (see Volume) and sets the clamp
// band from the kernels. Each kernel visits only the grid points of its truncated ellipsoid's bounding
// box; the grid is split into z-slabs, one per worker, and every voxel sums its kernels in index order,
// so the result does not depend on the thread count.
void splat_kernels(const std::vector<Kernel>& kernels, const std::vector<char>& skip, double cutoff,
                   unsigned threads, Volume& volume);

// Marks the grid points inside the tetrahedra (barycentric test, each tetrahedron rasterised over its
// bounding box) and interpolates `values` linearly there (the first tetrahedron in index order wins on
// shared faces).
void mark_inside(const std::vector<Vec3>& points, const std::vector<double>& values,
                 const std::vector<Tet>& tets, unsigned threads, Volume& volume);

// The normalised density at voxel i: value_sum / weight clamped to [volume.lo, volume.hi] (the
// contract's f), 0 where the weight is at most kDensityWeightFloor (no kernel reaches; egk.h's
// EGK_FIELD_DENSITY). Every kernel weighs at least amp cutoff where it reaches, so the floor only
// matters for amplitudes below 1e-6.
constexpr double kDensityWeightFloor = 1e-9;
inline double density_at(const Volume& volume, std::size_t i) {
  return volume.weight[i] > kDensityWeightFloor
             ? std::clamp(volume.value_sum[i] / volume.weight[i], volume.lo, volume.hi)
             : 0.0;
}

struct VolumeStats {
  std::size_t inside_points = 0;
  double S = 0.0;            // eq. 10 over inside points
  double max_weight = 0.0;   // over inside points
  double min_weight = 0.0;   // over inside points
  double mean_weight = 0.0;  // over inside points
  double leakage = 0.0;      // sum of C outside / sum of C everywhere
};
VolumeStats volume_stats(const Volume& volume);

// egk_evaluate: checks the settings, resamples the kernels whose `skip` entry is false onto the grid of the
// settings (explicit, or `grid` points per axis over the kernel centres' box) and, unless density_only,
// marks the inside of the fit's mesh and interpolates the kernels' values linearly there.
Volume evaluate_ensemble(const FitResult& result, const std::vector<char>& skip,
                         const EvalSettings& settings);

}  // namespace egk
