// The vdb exporter, egk_vdb_openvdb.so (loaded by the plugin egk_plugin_vdb.so, vdb_plugin.cpp): the
// resampled ensemble as an OpenVDB file for Blender and Houdini. Float grids
// "density", "weight" and "value" of the reconstruction contract (egk.h): with w_k = amplitude 0.25^q_k
// truncated where 0.25^q_k < cutoff, "weight" = sum_k w_k, "value" = sum_k w_k (coefficient_k +
// gradient_k . (x - center_k)) and "density" = value / weight clamped to [lo - 0.05 (hi - lo),
// hi + 0.05 (hi - lo)], lo and hi the extreme values of the kernels that are neither duplicates nor ghost
// points (file metadata egk_value_min, egk_value_max, so that merged parts clamp alike); class fog volume,
// background 0, a linear transform with the voxel size h (default: the longest side of the kernel centres'
// bounding box / 256, grown where the splat would exceed its budget, below) and no offset: voxel (i, j, k) is
// centred at world (i h, j h, k h). So every file written with the same h shares one index space, and files
// of parts of an ensemble (MPI ranks) merge by adding voxels (merge_vdb, which checks each file before
// OpenVDB reads it). Voxels are active where the weight exceeds options->threshold and, with inside_only
// (the default), inside the mesh.
//
// Splatting is sparse: each kernel's truncated support (g >= cutoff, the core resampler's rule) is binned
// by the 8^3 leaves it overlaps; worker threads fill whole leaves (no write contention), each leaf summing
// its kernels in ensemble order, so the result does not depend on the thread count and equals the core
// resampler (egk_evaluate) at the same voxel centres to rounding (float storage). File metadata: egk version,
// voxel size and how it was chosen (egk_voxel_size_rule), the estimated voxel visits (egk_voxel_visits), and
// the eq. 10 statistics of egk_evaluate on a 64^3 grid over the kernel centres. No "creator" tag is written
// (Blender rotates files that claim to come from Houdini).
#include <openvdb/io/Stream.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/Composite.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <bitset>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <istream>
#include <set>
#include <streambuf>
#include <string>
#include <thread>
#include <vector>

#include "write_atomic.hpp"
#include "write_common.hpp"
#include "egk/egk_plugin.h"

namespace {

using FloatLeaf = openvdb::FloatTree::LeafNodeType;
constexpr int kLeafLog2 = 3;  // OpenVDB's default 8^3 leaves
constexpr int kLeafDim = 1 << kLeafLog2;
constexpr int kMaxKernelVoxels = 4096;  // per axis: a kernel wider than this needs a larger voxel

// One kernel's splat data: centre, quadric, amplitude, first-order term (coefficient, gradient) and its
// index box (inclusive).
struct Splat {
  double center[3], quadric[9], amplitude, coefficient, gradient[3];
  int lo[3], hi[3];
};

// The contract's clamp of the density (egk.h, "The reconstruction contract"): [lo - m (hi - lo), hi +
// m (hi - lo)] over the values of the kernels that take part; unbounded if there is none.
constexpr double kClampMargin = 0.05;
struct ClampBand {
  double lo = -HUGE_VAL, hi = HUGE_VAL;
};

ClampBand clamp_band(double value_min, double value_max) {
  ClampBand band;
  if (!(value_min <= value_max)) return band;
  const double slack = kClampMargin * (value_max - value_min);
  band.lo = value_min - slack, band.hi = value_max + slack;
  return band;
}

// value / weight clamped to the band, 0 where the weight is at most 1e-9 (as egk_evaluate's density).
double density_of(double value, double weight, const ClampBand& band) {
  return weight > 1e-9 ? std::clamp(value / weight, band.lo, band.hi) : 0.0;
}

// Floor division by the leaf size that is right for negative indices too.
int leaf_of(int index) {
  return index >= 0 ? index / kLeafDim : -((-index + kLeafDim - 1) / kLeafDim);
}

struct LeafKey {
  int x, y, z;
  bool operator<(const LeafKey& o) const { return x != o.x ? x < o.x : y != o.y ? y < o.y : z < o.z; }
  bool operator==(const LeafKey& o) const { return x == o.x && y == o.y && z == o.z; }
};

// The longest side of the kernel centres' bounding box / 256.
double default_voxel(const std::vector<egk_kernel>& kernels) {
  double lo[3] = {HUGE_VAL, HUGE_VAL, HUGE_VAL}, hi[3] = {-HUGE_VAL, -HUGE_VAL, -HUGE_VAL};
  for (const egk_kernel& k : kernels)
    for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], k.center[a]), hi[a] = std::max(hi[a], k.center[a]);
  return std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]}) / 256.0;
}

// Half extents of a kernel's truncated support x^T Q x <= q_max along the axes: sqrt(q_max (Q^-1)_aa),
// Q^-1 = R diag(a^2) R^T.
void support_half_extents(const egk_kernel& k, double q_max, double extent[3]) {
  for (int a = 0; a < 3; ++a) {
    double covariance = 0.0;
    for (int j = 0; j < 3; ++j)
      covariance += k.rotation[3 * a + j] * k.rotation[3 * a + j] * k.axes[j] * k.axes[j];
    extent[a] = std::sqrt(q_max * covariance);
  }
}

double q_max_of(double cutoff) {
  return std::log(1.0 / cutoff) / std::log(4.0);  // g = 0.25^q >= cutoff
}

egk_status make_splats(const std::vector<egk_kernel>& kernels, double voxel, double cutoff,
                       std::vector<Splat>& splats) {
  const double q_max = q_max_of(cutoff);
  splats.reserve(kernels.size());
  for (const egk_kernel& k : kernels) {
    Splat s;
    for (int r = 0; r < 3; ++r) s.center[r] = k.center[r];
    std::copy(k.quadric, k.quadric + 9, s.quadric);
    s.amplitude = k.amplitude, s.coefficient = k.coefficient;
    for (int a = 0; a < 3; ++a) s.gradient[a] = k.gradient[a];
    double extent[3];
    support_half_extents(k, q_max, extent);
    for (int a = 0; a < 3; ++a) {
      const double lo = std::ceil((k.center[a] - extent[a]) / voxel),
                   hi = std::floor((k.center[a] + extent[a]) / voxel);
      if (!(hi - lo < kMaxKernelVoxels) || !(std::abs(lo) < 1e9 && std::abs(hi) < 1e9))
        return egk_plugin_error(EGK_ERROR_INVALID_ARGUMENT,
                                "vdb: a kernel spans more than %d voxels along an axis: raise voxel_size",
                                kMaxKernelVoxels);
      s.lo[a] = int(lo), s.hi[a] = int(hi);
    }
    splats.push_back(s);
  }
  return EGK_OK;
}

// ---- the splat's budget --------------------------------------------------------------------------
// Splatting visits every voxel of every kernel's index box and keeps three float leaves (~6.6 KB) per
// 8^3 leaf it fills, so a voxel size fine for the kernels' centres can imply hours and gigabytes when
// kernels are wide (a few points, some collinear). The budget for N kernels: 2^26 + 2^14 N voxel visits
// (about a second per thread, plus a 25^3 box per kernel: the Blunt Fin's default needs 5,200), 2^24 +
// 2^6 N (leaf, kernel) pairs for the binning (20 B each) and 2^16 filled leaves (~430 MB). The default
// voxel size is the longest side of the centres' box / 256 when that fits, else the smallest
// (box / 256) 2^(k/16) that does; a given voxel size beyond the budget is refused, naming one that fits.
struct Budget {
  double voxel_visits, pairs, leaves;
};

Budget budget_for(std::size_t kernels) {
  const double n = double(kernels);
  return {double(1 << 26) + double(1 << 14) * n, double(1 << 24) + double(1 << 6) * n, double(1 << 16)};
}

// What splatting at one voxel size costs, from the kernels' index boxes (without binning them).
struct SplatWork {
  double voxel_visits = 0.0;  // sum over kernels of their index box's voxels
  double pairs = 0.0;         // sum over kernels of the leaves their box overlaps
  double leaves = 0.0;        // leaves that may be filled: min(pairs, leaves of the boxes' union)
  double widest = 0.0;        // the widest box along an axis, in voxels
};

// The kernels' support half extents (independent of the voxel size).
std::vector<std::array<double, 3>> support_extents(const std::vector<egk_kernel>& kernels, double cutoff) {
  std::vector<std::array<double, 3>> extents(kernels.size());
  for (std::size_t n = 0; n < kernels.size(); ++n)
    support_half_extents(kernels[n], q_max_of(cutoff), extents[n].data());
  return extents;
}

SplatWork splat_work(const std::vector<egk_kernel>& kernels,
                     const std::vector<std::array<double, 3>>& extents, double voxel) {
  SplatWork work;
  double union_lo[3] = {HUGE_VAL, HUGE_VAL, HUGE_VAL}, union_hi[3] = {-HUGE_VAL, -HUGE_VAL, -HUGE_VAL};
  for (std::size_t n = 0; n < kernels.size(); ++n) {
    double voxels = 1.0, leaves = 1.0;
    for (int a = 0; a < 3; ++a) {
      const double lo = std::ceil((kernels[n].center[a] - extents[n][a]) / voxel),
                   hi = std::floor((kernels[n].center[a] + extents[n][a]) / voxel);
      const double span = std::max(0.0, hi - lo + 1.0);
      voxels *= span;
      leaves *= std::max(0.0, std::floor(hi / kLeafDim) - std::floor(lo / kLeafDim) + 1.0);
      work.widest = std::max(work.widest, span);
      union_lo[a] = std::min(union_lo[a], lo), union_hi[a] = std::max(union_hi[a], hi);
    }
    work.voxel_visits += voxels;
    work.pairs += leaves;
  }
  double union_leaves = 1.0;
  for (int a = 0; a < 3; ++a)
    union_leaves *= std::floor(union_hi[a] / kLeafDim) - std::floor(union_lo[a] / kLeafDim) + 1.0;
  work.leaves = std::min(work.pairs, union_leaves);
  return work;
}

bool within(const SplatWork& work, const Budget& budget) {
  return work.voxel_visits <= budget.voxel_visits && work.pairs <= budget.pairs &&
         work.leaves <= budget.leaves && work.widest < kMaxKernelVoxels;
}

// The smallest voxel size start 2^(k/16), k >= 0, within the budget (0 if none up to 2^64 start).
double fitting_voxel(const std::vector<egk_kernel>& kernels,
                     const std::vector<std::array<double, 3>>& extents, double start) {
  const Budget budget = budget_for(kernels.size());
  const SplatWork work = splat_work(kernels, extents, start);
  if (within(work, budget)) return start;
  // Visits fall about as h^-3: begin a step below that estimate.
  const double ratio = std::max(1.0, work.voxel_visits / budget.voxel_visits);
  for (int k = std::max(1, int(16.0 * std::log2(ratio) / 3.0) - 1); k <= 16 * 64; ++k) {
    const double voxel = start * std::exp2(k / 16.0);
    if (within(splat_work(kernels, extents, voxel), budget)) return voxel;
  }
  return 0.0;
}

// What of the budget the work exceeds, for messages.
std::string over_budget(const SplatWork& work, const Budget& budget) {
  char text[160];
  if (work.voxel_visits > budget.voxel_visits)
    std::snprintf(text, sizeof text, "about %.3g voxel visits (the budget is %.3g)", work.voxel_visits,
                  budget.voxel_visits);
  else if (work.pairs > budget.pairs)
    std::snprintf(text, sizeof text, "about %.3g (leaf, kernel) pairs (the budget is %.3g)", work.pairs,
                  budget.pairs);
  else if (work.leaves > budget.leaves)
    std::snprintf(text, sizeof text, "up to %.3g leaves of 8^3 voxels (the budget is %.3g)", work.leaves,
                  budget.leaves);
  else
    std::snprintf(text, sizeof text, "a kernel %.0f voxels wide (at most %d)", work.widest, kMaxKernelVoxels);
  return text;
}

// x rounded up to 3 significant digits (a suggested voxel size that, printed, still fits).
double round_up_3(double x) {
  const double unit = std::pow(10.0, std::floor(std::log10(x)) - 2.0);
  return std::ceil(x / unit * (1.0 - 1e-12)) * unit;
}

// The voxel size of a write: the given one if within the budget (else an error naming one that fits), or
// the default (see the budget above). rule says which, for the file's metadata.
egk_status choose_voxel(const std::vector<egk_kernel>& kernels, const egk_export_options& options,
                        double& voxel, std::string& rule, SplatWork& work) {
  const std::vector<std::array<double, 3>> extents = support_extents(kernels, options.cutoff);
  const Budget budget = budget_for(kernels.size());
  if (options.voxel_size > 0.0) {
    voxel = options.voxel_size;
    work = splat_work(kernels, extents, voxel);
    rule = "given";
    if (within(work, budget)) return EGK_OK;
    const double fits = fitting_voxel(kernels, extents, voxel);
    if (!(fits > 0.0))
      return egk_plugin_error(EGK_ERROR_INVALID_ARGUMENT, "vdb: voxel_size %.6g implies %s", voxel,
                              over_budget(work, budget).c_str());
    return egk_plugin_error(EGK_ERROR_INVALID_ARGUMENT,
                            "vdb: voxel_size %.6g implies %s: use voxel_size %.3g or more (0: the default)",
                            voxel, over_budget(work, budget).c_str(), round_up_3(fits));
  }
  const double natural = default_voxel(kernels);
  if (!(natural > 0.0))
    return egk_plugin_error(EGK_ERROR_INVALID_ARGUMENT, "vdb: the kernels span no volume: give voxel_size");
  voxel = fitting_voxel(kernels, extents, natural);
  if (!(voxel > 0.0))
    return egk_plugin_error(EGK_ERROR_INVALID_ARGUMENT,
                            "vdb: no voxel size keeps the splat within its budget");
  work = splat_work(kernels, extents, voxel);
  char text[200];
  if (voxel == natural)
    std::snprintf(text, sizeof text, "default: the longest side of the kernel centres' box / 256");
  else
    std::snprintf(text, sizeof text,
                  "default: grown from the longest side of the kernel centres' box / 256 = %.6g to keep the "
                  "splat within its budget",
                  natural);
  rule = text;
  return EGK_OK;
}

// Sums the splats of one leaf into dense weight and value sums (x fastest... OpenVDB leaf offsets are
// z fastest: offset = (x << 6) + (y << 3) + z).
void fill_leaf(const LeafKey& key, const std::uint32_t* members, std::size_t member_count,
               const std::vector<Splat>& splats, double voxel, double q_max, double* weight, double* value) {
  std::fill(weight, weight + FloatLeaf::SIZE, 0.0);
  std::fill(value, value + FloatLeaf::SIZE, 0.0);
  const int origin[3] = {key.x * kLeafDim, key.y * kLeafDim, key.z * kLeafDim};
  const double ln4 = std::log(4.0);
  for (std::size_t m = 0; m < member_count; ++m) {
    const Splat& s = splats[members[m]];
    int lo[3], hi[3];
    for (int a = 0; a < 3; ++a)
      lo[a] = std::max(s.lo[a], origin[a]), hi[a] = std::min(s.hi[a], origin[a] + kLeafDim - 1);
    for (int x = lo[0]; x <= hi[0]; ++x)
      for (int y = lo[1]; y <= hi[1]; ++y)
        for (int z = lo[2]; z <= hi[2]; ++z) {
          const double d[3] = {x * voxel - s.center[0], y * voxel - s.center[1], z * voxel - s.center[2]};
          double q = 0.0;
          for (int r = 0; r < 3; ++r)
            q += d[r] * (s.quadric[3 * r] * d[0] + s.quadric[3 * r + 1] * d[1] + s.quadric[3 * r + 2] * d[2]);
          if (q > q_max) continue;
          const double g = s.amplitude * std::exp(-ln4 * q);
          const double term =
              s.coefficient + (s.gradient[0] * d[0] + s.gradient[1] * d[1] + s.gradient[2] * d[2]);
          const int offset =
              ((x - origin[0]) << (2 * kLeafLog2)) + ((y - origin[1]) << kLeafLog2) + (z - origin[2]);
          weight[offset] += g;
          value[offset] += g * term;
        }
  }
}

// The kernels' splats binned by leaf: keys[l] is leaf l (sorted), and members[starts[l] .. starts[l+1])
// are the splats overlapping it, in ensemble order (so each leaf sums its kernels in a fixed order).
struct Binning {
  std::vector<Splat> splats;
  std::vector<LeafKey> keys;
  std::vector<std::size_t> starts;
  std::vector<std::uint32_t> members;
};

egk_status bin_kernels(const std::vector<egk_kernel>& kernels, double voxel, double cutoff, Binning& bins) {
  egk_status status = make_splats(kernels, voxel, cutoff, bins.splats);
  if (status != EGK_OK) return status;
  std::vector<std::pair<LeafKey, std::uint32_t>> pairs;
  for (std::uint32_t n = 0; n < bins.splats.size(); ++n) {
    const Splat& s = bins.splats[n];
    for (int x = leaf_of(s.lo[0]); x <= leaf_of(s.hi[0]); ++x)
      for (int y = leaf_of(s.lo[1]); y <= leaf_of(s.hi[1]); ++y)
        for (int z = leaf_of(s.lo[2]); z <= leaf_of(s.hi[2]); ++z) pairs.push_back({LeafKey{x, y, z}, n});
  }
  std::sort(pairs.begin(), pairs.end(), [](const auto& a, const auto& b) {
    return a.first == b.first ? a.second < b.second : a.first < b.first;
  });
  bins.members.resize(pairs.size());
  for (std::size_t p = 0; p < pairs.size(); ++p) {
    if (p == 0 || !(pairs[p].first == pairs[p - 1].first)) {
      bins.keys.push_back(pairs[p].first);
      bins.starts.push_back(p);
    }
    bins.members[p] = pairs[p].second;
  }
  bins.starts.push_back(pairs.size());
  return EGK_OK;
}

struct Leaves {
  std::vector<FloatLeaf*> density, weight, value;  // owned until added to a tree
};

// The three grids of the binned kernels, splatted sparsely (see the file comment); inside_mask (may be
// null) has FloatLeaf::SIZE entries per leaf of bins. The calling thread reports progress (fractions from
// `from` to `to`, every kProgressLeaves of its leaves); false if the callback cancelled (leaves then kept
// for the caller to free).
constexpr std::size_t kProgressLeaves = 64;
bool splat_grids(const Binning& bins, const egk_export_options& options, double voxel, const ClampBand& band,
                 const std::vector<char>* inside_mask, Leaves& leaves, double from, double to) {
  const std::size_t leaf_count = bins.keys.size();
  leaves.density.assign(leaf_count, nullptr), leaves.weight.assign(leaf_count, nullptr);
  leaves.value.assign(leaf_count, nullptr);

  const double q_max = std::log(1.0 / options.cutoff) / std::log(4.0);
  unsigned threads = options.threads ? options.threads : std::max(1u, std::thread::hardware_concurrency());
  threads = unsigned(std::min<std::size_t>(threads, std::max<std::size_t>(leaf_count, 1)));
  std::atomic<std::size_t> next{0};
  std::atomic<bool> stop{false};
  auto work = [&](bool reporting) {
    std::vector<double> weight(FloatLeaf::SIZE), value(FloatLeaf::SIZE);
    std::size_t done = 0;
    for (std::size_t l; !stop.load(std::memory_order_relaxed) && (l = next.fetch_add(1)) < leaf_count;) {
      if (reporting && ++done % kProgressLeaves == 0 &&
          !egk_write::report_progress(&options, from + (to - from) * double(l) / double(leaf_count)))
        stop = true;
      const LeafKey key = bins.keys[l];
      fill_leaf(key, &bins.members[bins.starts[l]], bins.starts[l + 1] - bins.starts[l], bins.splats, voxel,
                q_max, weight.data(), value.data());
      const openvdb::Coord origin(key.x * kLeafDim, key.y * kLeafDim, key.z * kLeafDim);
      auto* d = new FloatLeaf(origin, 0.0f, false);
      auto* w = new FloatLeaf(origin, 0.0f, false);
      auto* v = new FloatLeaf(origin, 0.0f, false);
      bool any = false;
      for (openvdb::Index offset = 0; offset < FloatLeaf::SIZE; ++offset) {
        if (!(weight[offset] > options.threshold)) continue;
        if (inside_mask && !(*inside_mask)[l * FloatLeaf::SIZE + offset]) continue;
        d->setValueOn(offset, float(density_of(value[offset], weight[offset], band)));
        w->setValueOn(offset, float(weight[offset]));
        v->setValueOn(offset, float(value[offset]));
        any = true;
      }
      if (!any) {
        delete d, delete w, delete v;
        continue;
      }
      leaves.density[l] = d, leaves.weight[l] = w, leaves.value[l] = v;
    }
  };
  std::vector<std::thread> pool;
  for (unsigned t = 1; t < threads; ++t) pool.emplace_back(work, false);
  work(true);
  for (auto& thread : pool) thread.join();
  return !stop;
}

openvdb::FloatGrid::Ptr make_grid(const char* name, double voxel) {
  openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(0.0f);
  grid->setName(name);
  grid->setGridClass(openvdb::GRID_FOG_VOLUME);
  grid->setTransform(openvdb::math::Transform::createLinearTransform(voxel));
  return grid;
}

egk_status write_grids(const char* path, const openvdb::GridPtrVec& grids, const openvdb::MetaMap& meta) {
  return egk_write::write_atomically_by_name(path, [&](const std::string& temporary) {
    // io::File writes through a stream it never checks (a full disk gave "success"): write the same
    // archive through a stream we own and check it after the close, which flushes.
    std::ofstream stream(temporary, std::ios::binary | std::ios::trunc);
    if (stream) openvdb::io::Stream(stream).write(grids, meta);
    stream.close();
    if (stream.fail())
      return egk_plugin_error(EGK_ERROR_IO, "writing %s failed: %s", path, std::strerror(errno));
    return EGK_OK;
  });
}

// The eq. 10 statistics on a 64^3 grid over the kernel centres (egk_evaluate), for the metadata.
egk_status statistics(egk_ensemble ensemble, const egk_export_options& options, egk_eval_stats& stats) {
  egk_eval_options eval;
  egk_eval_options_default(&eval);
  eval.cutoff = options.cutoff;
  eval.threads = options.threads;
  egk_volume volume = nullptr;
  egk_status status = egk_evaluate(ensemble, &eval, &volume);
  if (status != EGK_OK) return status;
  stats.struct_size = sizeof stats;
  status = egk_volume_get_stats(volume, &stats);
  egk_volume_release(volume);
  return status;
}

// inside_only: the core's inside test (tetrahedra rasterised by egk_evaluate) on the voxels of the binned
// leaves. The leaves are grouped in bricks of kBrickLeaves^3 leaves, and egk_evaluate runs on each brick
// that holds one, clipped to the kernel centres' index box (the mesh lies in the points' convex hull), so
// empty space between parts of the data costs nothing. The bricks' voxels count against the splat's
// voxel-visit budget (a voxel size beyond it is refused, naming inside_only 0 as the other way out).
// Progress (from..to) is reported per brick.
constexpr int kBrickLeaves = 16;  // 128^3 voxels

int floor_div(int a, int b) {
  return a >= 0 ? a / b : -((-a + b - 1) / b);
}

egk_status inside_mask_of(egk_ensemble ensemble, const Binning& bins, const egk_export_options& options,
                          double voxel, std::vector<char>& mask, double from, double to) {
  double lo_world[3] = {HUGE_VAL, HUGE_VAL, HUGE_VAL}, hi_world[3] = {-HUGE_VAL, -HUGE_VAL, -HUGE_VAL};
  for (const Splat& s : bins.splats)
    for (int a = 0; a < 3; ++a)
      lo_world[a] = std::min(lo_world[a], s.center[a]), hi_world[a] = std::max(hi_world[a], s.center[a]);
  int lo[3], hi[3];  // the centres' index box
  for (int a = 0; a < 3; ++a)
    lo[a] = int(std::ceil(lo_world[a] / voxel)),
    hi[a] = std::max(lo[a], int(std::floor(hi_world[a] / voxel)));
  const std::vector<LeafKey>& keys = bins.keys;
  mask.assign(keys.size() * FloatLeaf::SIZE, 0);
  // The leaves by brick.
  std::vector<std::pair<LeafKey, std::size_t>> by_brick(keys.size());
  for (std::size_t l = 0; l < keys.size(); ++l)
    by_brick[l] = {{floor_div(keys[l].x, kBrickLeaves), floor_div(keys[l].y, kBrickLeaves),
                    floor_div(keys[l].z, kBrickLeaves)},
                   l};
  std::sort(by_brick.begin(), by_brick.end(), [](const auto& p, const auto& q) {
    return p.first < q.first || (p.first == q.first && p.second < q.second);
  });
  struct Brick {
    int lo[3], hi[3];        // voxel index range, clipped to the centres' box
    std::size_t begin, end;  // into by_brick
  };
  std::vector<Brick> bricks;
  double voxels = 0.0;
  for (std::size_t n = 0; n < by_brick.size();) {
    std::size_t m = n;
    while (m < by_brick.size() && by_brick[m].first == by_brick[n].first) ++m;
    Brick brick{{}, {}, n, m};
    const int key[3] = {by_brick[n].first.x, by_brick[n].first.y, by_brick[n].first.z};
    bool empty = false;
    for (int a = 0; a < 3; ++a) {
      brick.lo[a] = std::max(lo[a], key[a] * kBrickLeaves * kLeafDim);
      brick.hi[a] = std::min(hi[a], (key[a] + 1) * kBrickLeaves * kLeafDim - 1);
      empty = empty || brick.hi[a] < brick.lo[a];
    }
    if (!empty) {
      bricks.push_back(brick);
      voxels += double(brick.hi[0] - brick.lo[0] + 1) * double(brick.hi[1] - brick.lo[1] + 1) *
                double(brick.hi[2] - brick.lo[2] + 1);
    }
    n = m;
  }
  const double budget = budget_for(bins.splats.size()).voxel_visits;
  if (voxels > budget)
    return egk_plugin_error(
        EGK_ERROR_INVALID_ARGUMENT,
        "vdb: inside_only tests about %.3g voxels for the inside of the mesh (the budget is "
        "%.3g): raise voxel_size, or set inside_only 0 (--no-inside-only)",
        voxels, budget);
  egk_eval_options eval;
  egk_eval_options_default(&eval);
  eval.cutoff = options.cutoff;
  eval.threads = options.threads;
  std::vector<double> inside;
  for (std::size_t b = 0; b < bricks.size(); ++b) {
    if (!egk_write::report_progress(&options, from + (to - from) * double(b) / double(bricks.size())))
      return egk_write::cancelled();
    const Brick& brick = bricks[b];
    for (int a = 0; a < 3; ++a) {
      eval.origin[a] = brick.lo[a] * voxel, eval.spacing[a] = voxel;
      eval.dims[a] = std::size_t(brick.hi[a] - brick.lo[a] + 1);
    }
    egk_volume volume = nullptr;
    egk_status status = egk_evaluate(ensemble, &eval, &volume);
    if (status != EGK_OK) return status;
    const std::size_t total = eval.dims[0] * eval.dims[1] * eval.dims[2];
    inside.resize(total);
    status = egk_volume_copy_field(volume, EGK_FIELD_INSIDE, inside.data(), total);
    egk_volume_release(volume);
    if (status != EGK_OK) return status;
    for (std::size_t n = brick.begin; n < brick.end; ++n) {
      const std::size_t l = by_brick[n].second;
      for (int x = 0; x < kLeafDim; ++x)
        for (int y = 0; y < kLeafDim; ++y)
          for (int z = 0; z < kLeafDim; ++z) {
            const long i = long(keys[l].x * kLeafDim + x) - brick.lo[0],
                       j = long(keys[l].y * kLeafDim + y) - brick.lo[1],
                       k = long(keys[l].z * kLeafDim + z) - brick.lo[2];
            if (i < 0 || j < 0 || k < 0 || i >= long(eval.dims[0]) || j >= long(eval.dims[1]) ||
                k >= long(eval.dims[2]))
              continue;
            mask[l * FloatLeaf::SIZE + (x << 6) + (y << 3) + z] =
                inside[std::size_t(i) + eval.dims[0] * (std::size_t(j) + eval.dims[1] * std::size_t(k))] !=
                0.0;
          }
    }
  }
  return EGK_OK;
}

egk_status write_vdb(egk_ensemble ensemble, const char* path, const egk_export_options* options) {
  std::vector<egk_kernel> kernels;
  double value_min = HUGE_VAL, value_max = -HUGE_VAL;  // of the kernels that take part
  egk_status status = egk_write::data_kernels(ensemble, kernels, &value_min, &value_max);
  if (status != EGK_OK) return status;
  if (kernels.empty()) return egk_plugin_error(EGK_ERROR_INVALID_ARGUMENT, "vdb: no kernels to write");
  double voxel = 0.0;
  std::string voxel_rule;
  SplatWork work;
  if ((status = choose_voxel(kernels, *options, voxel, voxel_rule, work)) != EGK_OK) return status;
  egk_eval_stats stats{};
  if ((status = statistics(ensemble, *options, stats)) != EGK_OK) return status;
  Binning bins;
  if ((status = bin_kernels(kernels, voxel, options->cutoff, bins)) != EGK_OK) return status;
  std::vector<char> inside;
  if (options->inside_only &&
      (status = inside_mask_of(ensemble, bins, *options, voxel, inside, 0.05, 0.3)) != EGK_OK)
    return status;
  if (!egk_write::report_progress(options, 0.3)) return egk_write::cancelled();
  try {
    openvdb::initialize();
    Leaves leaves;
    const bool splatted = splat_grids(bins, *options, voxel, clamp_band(value_min, value_max),
                                      options->inside_only ? &inside : nullptr, leaves, 0.3, 0.85);
    if (!splatted) {
      for (std::size_t l = 0; l < leaves.weight.size(); ++l)
        delete leaves.density[l], delete leaves.weight[l], delete leaves.value[l];
      return egk_write::cancelled();
    }
    openvdb::FloatGrid::Ptr density = make_grid("density", voxel), weight = make_grid("weight", voxel),
                            value = make_grid("value", voxel);
    for (std::size_t l = 0; l < leaves.weight.size(); ++l) {
      if (!leaves.weight[l]) continue;
      density->tree().addLeaf(leaves.density[l]);  // the tree takes ownership
      weight->tree().addLeaf(leaves.weight[l]);
      value->tree().addLeaf(leaves.value[l]);
    }
    openvdb::MetaMap meta;
    meta.insertMeta("egk_version", openvdb::StringMetadata(egk_version_string()));
    meta.insertMeta("egk_voxel_size", openvdb::DoubleMetadata(voxel));
    meta.insertMeta("egk_voxel_size_rule", openvdb::StringMetadata(voxel_rule));
    meta.insertMeta("egk_voxel_visits", openvdb::Int64Metadata(openvdb::Int64(work.voxel_visits)));
    meta.insertMeta("egk_kernels", openvdb::Int64Metadata(openvdb::Int64(kernels.size())));
    meta.insertMeta("egk_threshold", openvdb::DoubleMetadata(options->threshold));
    meta.insertMeta("egk_value_min", openvdb::DoubleMetadata(value_min));
    meta.insertMeta("egk_value_max", openvdb::DoubleMetadata(value_max));
    meta.insertMeta("egk_stats_grid", openvdb::StringMetadata("64^3 over the kernel centres"));
    meta.insertMeta("egk_inside_points", openvdb::Int64Metadata(openvdb::Int64(stats.inside_points)));
    meta.insertMeta("egk_S", openvdb::DoubleMetadata(stats.S));
    meta.insertMeta("egk_max_weight", openvdb::DoubleMetadata(stats.max_weight));
    meta.insertMeta("egk_mean_weight", openvdb::DoubleMetadata(stats.mean_weight));
    meta.insertMeta("egk_leakage", openvdb::DoubleMetadata(stats.leakage));
    if (!egk_write::report_progress(options, 0.85)) return egk_write::cancelled();
    return write_grids(path, {density, weight, value}, meta);
  } catch (const std::exception& error) {
    return egk_plugin_error(EGK_ERROR_IO, "vdb: writing %s failed: %s", path, error.what());
  }
}

// ---- checking a VDB file before OpenVDB reads it ------------------------------------------------
// OpenVDB's reader trusts its input: it allocates string, metadata and chunk sizes as declared, loops
// over declared child counts, reads on past the end of a truncated stream, and copies an uncompressed
// chunk of the declared size into a node's fixed buffer. So merge_vdb reads each file into memory, walks
// it here exactly as io::Stream will (file format 222-224: header, metadata, grid descriptors, per grid
// compression, metadata, transform, topology and leaf buffers), and hands OpenVDB only bytes that pass.
// Accepted is what egk writes: float grids (Tree_float_5_4_3, not half) with a scale map, background 0,
// no active tiles, root children in index order, chunks whose sizes match their nodes, metadata of the
// plain types, and nothing after the last grid. Each node read costs at most ~35x its bytes in memory, so
// a file passing this check needs memory proportional to its size. Left to OpenVDB's libraries: the
// content of blosc and zlib chunks (sizes and blosc header checked here; zlib bounds its output).

// A bounds-checked reader over a file's bytes; the first failure is kept with its offset.
class VdbBytes {
 public:
  explicit VdbBytes(const std::vector<char>& bytes) : data_(bytes.data()), size_(bytes.size()) {}
  std::size_t remaining() const { return size_ - at_; }
  std::size_t offset() const { return at_; }
  const char* take(std::size_t n) {  // n bytes, or nullptr (and a failure) if fewer remain
    if (n > remaining()) return fail("the file ends inside a field"), nullptr;
    const char* p = data_ + at_;
    at_ += n;
    return p;
  }
  template <class T>
  bool read(T& value) {
    const char* p = take(sizeof value);
    if (p) std::memcpy(&value, p, sizeof value);
    return p != nullptr;
  }
  bool string(std::string& out, std::size_t most) {  // a uint32 length, then the bytes
    std::uint32_t length = 0;
    if (!read(length)) return false;
    if (length > most) return fail("a string of " + std::to_string(length) + " bytes");
    const char* p = take(length);
    if (p) out.assign(p, length);
    return p != nullptr;
  }
  bool fail(const std::string& why) {
    if (error_.empty()) error_ = why + " (at byte " + std::to_string(at_) + ")";
    return false;
  }
  const std::string& error() const { return error_; }

 private:
  const char* data_;
  std::size_t size_, at_ = 0;
  std::string error_;
};

// Text from the file for a message: printable ASCII, other bytes as \xNN, cut to 32 characters.
std::string file_text(const std::string& text) {
  std::string out = "'";
  for (std::size_t n = 0; n < text.size() && n < 32; ++n) {
    const unsigned char c = static_cast<unsigned char>(text[n]);
    char hex[8];
    std::snprintf(hex, sizeof hex, "\\x%02X", c);
    out += c >= 0x20 && c < 0x7f && c != '\\' && c != '\'' ? std::string(1, char(c)) : std::string(hex);
  }
  return out + (text.size() > 32 ? "...'" : "'");
}

constexpr std::uint32_t kBloscPadBytes = 128;

// A blosc chunk's 16-byte header against the chunk's size and the bytes it must give.
bool check_blosc_header(VdbBytes& in, const char* chunk, std::size_t chunk_bytes, std::size_t plain_bytes) {
  if (chunk_bytes < 16) return in.fail("a blosc chunk of " + std::to_string(chunk_bytes) + " bytes");
  std::uint32_t nbytes, blocksize, cbytes;
  std::memcpy(&nbytes, chunk + 4, 4), std::memcpy(&blocksize, chunk + 8, 4),
      std::memcpy(&cbytes, chunk + 12, 4);
  const bool copied = (static_cast<unsigned char>(chunk[2]) & 0x02) != 0;  // BLOSC_MEMCPYED
  // OpenVDB pads shorter input with zeros to 128 bytes before compressing (its delayed-load metadata of a
  // file with fewer than 128 leaves, say): such a chunk gives 128 bytes, of which the first plain_bytes
  // count.
  const bool padded = plain_bytes < kBloscPadBytes && nbytes == kBloscPadBytes;
  if ((nbytes != plain_bytes && !padded) || cbytes != chunk_bytes || (copied && cbytes != nbytes + 16) ||
      blocksize == 0 || (nbytes > 0 && blocksize > nbytes))
    return in.fail("a blosc chunk whose header does not match its node");
  return true;
}

// One chunk of plain_bytes as io::readData reads it under the grid's compression flags.
bool check_chunk(VdbBytes& in, std::uint32_t compression, std::size_t plain_bytes) {
  if (!(compression & 0x5)) return in.take(plain_bytes) != nullptr;  // neither blosc nor zip
  std::int64_t declared = 0;
  if (!in.read(declared)) return false;
  if (declared <= 0) {
    if (declared < -(std::int64_t(1) << 40) || std::size_t(-declared) != plain_bytes)
      return in.fail("an uncompressed chunk of the wrong size");
    return in.take(plain_bytes) != nullptr;
  }
  const char* chunk = in.take(std::size_t(declared));
  if (!chunk) return false;
  return (compression & 0x4) ? check_blosc_header(in, chunk, std::size_t(declared), plain_bytes) : true;
}

// Bits set in a node mask.
std::size_t bits_on(const char* mask, std::size_t bytes) {
  std::size_t on = 0;
  for (std::size_t n = 0; n < bytes; ++n) on += std::bitset<8>(static_cast<unsigned char>(mask[n])).count();
  return on;
}

// io::readCompressedValues of a node of `values` floats whose value mask is mask.
bool check_node_values(VdbBytes& in, std::uint32_t compression, const char* mask, std::size_t values) {
  const std::size_t mask_bytes = values / 8;
  std::uint8_t kind = 0;  // NO_MASK_OR_INACTIVE_VALS .. NO_MASK_AND_ALL_VALS
  if (!in.read(kind)) return false;
  if (kind > 6) return in.fail("a node's compression kind " + std::to_string(kind));
  const int inactive_values = kind == 2 || kind == 4 ? 1 : kind == 5 ? 2 : 0;
  if (!in.take(4 * inactive_values)) return false;
  if ((kind >= 3 && kind <= 5) && !in.take(mask_bytes)) return false;  // the selection mask
  const bool active_only = (compression & 0x2) && kind != 6;
  return check_chunk(in, compression, 4 * (active_only ? bits_on(mask, mask_bytes) : values));
}

// Topology of an internal node whose children have child_values entries each (leaves: 512), counting its
// leaves. log2 is the node's Log2Dim (5 or 4).
bool check_internal(VdbBytes& in, std::uint32_t compression, int log2, std::size_t& leaves) {
  const std::size_t values = std::size_t(1) << (3 * log2), mask_bytes = values / 8;
  const char* child_mask = in.take(mask_bytes);
  const char* value_mask = child_mask ? in.take(mask_bytes) : nullptr;
  if (!value_mask) return false;
  if (bits_on(value_mask, mask_bytes) != 0) return in.fail("an internal node has active tiles");
  if (!check_node_values(in, compression, value_mask, values)) return false;
  const std::size_t children = bits_on(child_mask, mask_bytes);
  for (std::size_t c = 0; c < children; ++c) {
    if (log2 == 4) {
      if (!in.take(FloatLeaf::NodeMaskType::memUsage())) return false;  // a leaf's topology: its mask
      ++leaves;
    } else if (!check_internal(in, compression, 4, leaves)) {
      return false;
    }
  }
  return true;
}

// A root-level origin: aligned to the root's children (4096 voxels) and well inside int32.
bool root_origin_ok(const std::int32_t origin[3]) {
  for (int a = 0; a < 3; ++a)
    if (origin[a] % 4096 != 0 || origin[a] < -(1 << 30) || origin[a] >= (1 << 30)) return false;
  return true;
}

// Tree::readTopology and readBuffers of a float tree (5_4_3).
bool check_tree(VdbBytes& in, std::uint32_t compression) {
  std::int32_t buffers = 0;
  float background = 1.0f;
  std::uint32_t tiles = 0, children = 0;
  if (!in.read(buffers) || !in.read(background) || !in.read(tiles) || !in.read(children)) return false;
  if (buffers != 1) return in.fail("a tree with " + std::to_string(buffers) + " buffers");
  if (background != 0.0f) return in.fail("a grid whose background is not 0");
  std::set<std::array<std::int32_t, 3>> tile_origins;
  for (std::uint32_t t = 0; t < tiles; ++t) {
    std::array<std::int32_t, 3> origin;
    float value;
    std::uint8_t active = 0;
    if (!in.read(origin) || !in.read(value) || !in.read(active)) return false;
    if (!root_origin_ok(origin.data()) || active > 1 || !tile_origins.insert(origin).second)
      return in.fail("a root tile at an unaligned, repeated or far origin");
    if (active) return in.fail("an active root tile");
  }
  std::size_t leaves = 0;
  std::array<std::int32_t, 3> previous = {0, 0, 0};
  for (std::uint32_t c = 0; c < children; ++c) {
    std::array<std::int32_t, 3> origin;
    if (!in.read(origin)) return false;
    // Buffers follow the root's (sorted) table, so children must come sorted for the walk below.
    if (!root_origin_ok(origin.data()) || (c > 0 && !(previous < origin)) || tile_origins.count(origin))
      return in.fail("a root child at an unaligned, unsorted, repeated or far origin");
    previous = origin;
    if (!check_internal(in, compression, 5, leaves)) return false;
  }
  for (std::size_t l = 0; l < leaves; ++l) {
    const char* mask = in.take(FloatLeaf::NodeMaskType::memUsage());
    if (!mask || !check_node_values(in, compression, mask, FloatLeaf::SIZE)) return false;
  }
  return true;
}

// MetaMap::readMeta, accepting the plain types only (and OpenVDB's own delayed-load record).
bool check_delayed_load(VdbBytes& in, std::uint32_t bytes, std::size_t file_size);
bool check_metadata(VdbBytes& in, std::size_t file_size) {
  static const std::pair<const char*, std::uint32_t> kFixed[] = {{"bool", 1},   {"int32", 4},  {"int64", 8},
                                                                 {"float", 4},  {"double", 8}, {"vec3i", 12},
                                                                 {"vec3s", 12}, {"vec3d", 24}};
  std::uint32_t count = 0;
  if (!in.read(count)) return false;
  for (std::uint32_t m = 0; m < count; ++m) {
    std::string name, type;
    std::uint32_t bytes = 0;
    if (!in.string(name, 4096) || !in.string(type, 64) || !in.read(bytes)) return false;
    if (bytes > in.remaining())
      return in.fail("metadata " + file_text(name) + " runs past the end of the file");
    if (type == "string") {
      if (!in.take(bytes)) return false;
      continue;
    }
    if (type == "__delayedload") {
      if (!check_delayed_load(in, bytes, file_size)) return false;
      continue;
    }
    const auto* fixed =
        std::find_if(std::begin(kFixed), std::end(kFixed), [&](const auto& f) { return type == f.first; });
    if (fixed == std::end(kFixed))
      return in.fail("metadata " + file_text(name) + " of type " + file_text(type) +
                     ", which egk does not read");
    if (bytes != fixed->second) return in.fail("metadata " + file_text(name) + " of the wrong size");
    const char* value = in.take(bytes);
    if (!value) return false;
    if (type == "bool" && static_cast<unsigned char>(*value) > 1) return in.fail("a bool that is not 0 or 1");
  }
  return true;
}

// io::DelayedLoadMetadata (one mask byte and one int64 size per leaf, each raw or a blosc chunk): its
// parts must fill exactly its bytes and describe no more leaves than the file could hold.
bool check_delayed_load(VdbBytes& in, std::uint32_t bytes, std::size_t file_size) {
  if (bytes == 0) return true;
  const std::size_t end = in.offset() + bytes;
  std::uint32_t count = 0, part = 0;
  if (!in.read(count)) return false;
  if (count > file_size / 64) return in.fail("delayed-load metadata for more leaves than the file holds");
  for (std::size_t element : {std::size_t(1), std::size_t(8)}) {
    if (!in.read(part)) return false;
    if (element == 8 && part == UINT32_MAX) break;  // no sizes stored
    const std::size_t plain = std::size_t(count) * element;
    const char* chunk = in.take(part > 0 ? part : plain);
    if (!chunk || (part > 0 && !check_blosc_header(in, chunk, part, plain))) return false;
  }
  if (in.offset() != end) return in.fail("delayed-load metadata of the wrong size");
  return true;
}

// The transform: a scale map (uniform or not, with or without translation) of finite numbers.
bool check_transform(VdbBytes& in) {
  std::string type;
  if (!in.string(type, 64)) return false;
  const bool translated = type == "ScaleTranslateMap" || type == "UniformScaleTranslateMap";
  if (!translated && type != "ScaleMap" && type != "UniformScaleMap")
    return in.fail("a transform of type " + file_text(type) + " (egk writes a uniform scale map)");
  for (int v = 0; v < 3 * (translated ? 6 : 5); ++v) {
    double number;
    if (!in.read(number)) return false;
    if (!std::isfinite(number)) return in.fail("a transform with a non-finite number");
  }
  return true;
}

// One grid: descriptor (its unique name into names), compression, metadata, transform, tree.
bool check_grid(VdbBytes& in, std::size_t file_size, std::vector<std::string>& names) {
  std::string name, type, parent;
  std::int64_t positions[3];
  if (!in.string(name, 4096) || !in.string(type, 256) || !in.string(parent, 4096) || !in.read(positions))
    return false;
  if (type != "Tree_float_5_4_3")
    return in.fail("grid " + file_text(name) + " of type " + file_text(type) + " (egk merges float grids)");
  if (!parent.empty()) return in.fail("grid " + file_text(name) + " is an instance of another grid");
  names.push_back(name);
  std::uint32_t compression = 0;
  if (!in.read(compression)) return false;
  if (compression & ~std::uint32_t(0x7)) return in.fail("unknown compression flags");
  return check_metadata(in, file_size) && check_transform(in) && check_tree(in, compression);
}

// The whole file as io::Stream reads it; the grids' names in file order. False with in.error().
bool check_vdb(VdbBytes& in, std::vector<std::string>& names) {
  const std::size_t file_size = in.remaining();
  static const char kMagic[8] = {0x20, 0x42, 0x44, 0x56, 0, 0, 0, 0};
  const char* magic = in.take(8);
  if (!magic || std::memcmp(magic, kMagic, 8) != 0) return in.fail("not a VDB file");
  std::uint32_t version = 0, library[2];
  std::uint8_t offsets = 0;
  if (!in.read(version) || !in.read(library) || !in.read(offsets)) return false;
  if (version < 222 || version > 224)
    return in.fail("VDB format version " + std::to_string(version) + " (egk reads 222 to 224)");
  if (offsets > 1) return in.fail("a header flag that is not 0 or 1");
  const char* uuid = in.take(36);  // hex digits with hyphens at 8, 13, 18, 23
  for (int n = 0; uuid && n < 36; ++n)
    if ((n == 8 || n == 13 || n == 18 || n == 23) ? uuid[n] != '-'
                                                  : !std::isxdigit(static_cast<unsigned char>(uuid[n])))
      return in.fail("a malformed UUID");
  if (!uuid || !check_metadata(in, file_size)) return false;
  std::int32_t grids = 0;
  if (!in.read(grids)) return false;
  if (grids < 1 || grids > 1024) return in.fail(std::to_string(grids) + " grids");
  for (std::int32_t g = 0; g < grids; ++g)
    if (!check_grid(in, file_size, names)) return false;
  if (in.remaining() != 0) return in.fail(std::to_string(in.remaining()) + " bytes after the last grid");
  return true;
}

// A streambuf over bytes held in memory, for io::Stream.
class MemoryBuffer : public std::streambuf {
 public:
  explicit MemoryBuffer(std::vector<char>& bytes) {
    setg(bytes.data(), bytes.data(), bytes.data() + bytes.size());
  }

 protected:
  pos_type seekoff(off_type off, std::ios_base::seekdir dir, std::ios_base::openmode) override {
    char* base = dir == std::ios_base::beg ? eback() : dir == std::ios_base::cur ? gptr() : egptr();
    if (off < eback() - base || off > egptr() - base) return pos_type(off_type(-1));
    setg(eback(), base + off, egptr());
    return pos_type(gptr() - eback());
  }
  pos_type seekpos(pos_type pos, std::ios_base::openmode mode) override {
    return seekoff(off_type(pos), std::ios_base::beg, mode);
  }
};

// The bytes of a regular file; a FIFO, device or folder is refused at once (opened without blocking).
egk_status read_bytes(const char* path, std::vector<char>& bytes) {
  const int descriptor = open(path, O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (descriptor < 0)
    return egk_plugin_error(EGK_ERROR_IO, "vdb merge: cannot open %s: %s", path, std::strerror(errno));
  struct stat info;
  egk_status status = EGK_OK;
  if (fstat(descriptor, &info) != 0 || !S_ISREG(info.st_mode)) {
    status = egk_plugin_error(EGK_ERROR_IO, "vdb merge: %s is not a regular file", path);
  } else {
    bytes.resize(std::size_t(info.st_size));
    std::size_t got = 0;
    while (got < bytes.size()) {
      const ssize_t n = read(descriptor, bytes.data() + got, bytes.size() - got);
      if (n <= 0) break;
      got += std::size_t(n);
    }
    char extra;
    if (got != bytes.size() || read(descriptor, &extra, 1) != 0)
      status =
          egk_plugin_error(EGK_ERROR_IO, "vdb merge: %s could not be read whole (changed while read?)", path);
  }
  close(descriptor);
  return status;
}

// A part for merging: its weight and value grids and file metadata, read by OpenVDB after check_vdb.
struct MergePart {
  openvdb::FloatGrid::Ptr weight, value;
  openvdb::MetaMap::Ptr meta;
};

egk_status read_part(const char* path, MergePart& part) {
  std::vector<char> bytes;
  egk_status status = read_bytes(path, bytes);
  if (status != EGK_OK) return status;
  VdbBytes in(bytes);
  std::vector<std::string> names;
  if (!check_vdb(in, names))
    return egk_plugin_error(EGK_ERROR_FORMAT, "vdb merge: %s is not a VDB file egk can merge: %s", path,
                            in.error().c_str());
  MemoryBuffer buffer(bytes);
  std::istream stream(&buffer);
  openvdb::io::Stream archive(stream, /*delayLoad=*/false);
  const openvdb::GridPtrVecPtr grids = archive.getGrids();
  for (std::size_t g = 0; grids && g < grids->size() && g < names.size(); ++g) {
    auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>((*grids)[g]);
    if (names[g] == "weight" && !part.weight) part.weight = grid;
    if (names[g] == "value" && !part.value) part.value = grid;
  }
  part.meta = archive.getMetadata();
  if (!part.weight || !part.value)
    return egk_plugin_error(EGK_ERROR_FORMAT, "vdb merge: %s has no float grids 'weight' and 'value'", path);
  return EGK_OK;
}

// Sums the weight and value grids of files written by write_vdb with one voxel size; density = value /
// weight where the summed weight exceeds options->threshold (write the parts with threshold 0 so that no
// contribution is lost).
// A part's uniform voxel size h, or 0 if its transform is not egk's (linear, uniform, voxel (0,0,0) at
// the world origin, h finite in [1e-100, 1e100]).
double egk_voxel_of(const openvdb::FloatGrid& grid) {
  const openvdb::Vec3d size = grid.voxelSize();
  const double h = size[0];
  const openvdb::Vec3d origin = grid.transform().indexToWorld(openvdb::Coord(0, 0, 0));
  const bool uniform = std::abs(size[1] - h) <= 1e-12 * h && std::abs(size[2] - h) <= 1e-12 * h;
  if (!grid.transform().isLinear() || !(h >= 1e-100 && h <= 1e100) || !uniform ||
      !(origin.length() <= 1e-12 * h))
    return 0.0;
  return h;
}

// The part's value range (egk_value_min, egk_value_max) widened into [lo, hi]; false if the part has none
// (a file of egk 0.2, whose density is not clamped) or it is not a range.
bool add_value_range(const openvdb::MetaMap::Ptr& meta, double& lo, double& hi) {
  if (!meta || !(*meta)["egk_value_min"] || !(*meta)["egk_value_max"]) return false;
  const auto low = meta->getMetadata<openvdb::DoubleMetadata>("egk_value_min");
  const auto high = meta->getMetadata<openvdb::DoubleMetadata>("egk_value_max");
  if (!low || !high || !(low->value() <= high->value())) return false;
  lo = std::min(lo, low->value()), hi = std::max(hi, high->value());
  return true;
}

// The part's egk_kernels metadata added to total; false if it is not a count or the sum overflows.
bool add_kernel_count(const openvdb::MetaMap::Ptr& meta, openvdb::Int64& total) {
  if (!meta || !(*meta)["egk_kernels"]) return true;
  const auto count = meta->getMetadata<openvdb::Int64Metadata>("egk_kernels");
  if (!count || count->value() < 0 || count->value() > INT64_MAX - total) return false;
  total += count->value();
  return true;
}

egk_status merge_vdb(const char* const* inputs, std::size_t input_count, const char* path,
                     const egk_export_options* options) {
  try {
    openvdb::initialize();
    openvdb::FloatGrid::Ptr weight, value;
    double voxel = 0.0;
    openvdb::Int64 kernels = 0;
    // The clamp band of the whole: from every part's value range, none if a part has none.
    double value_min = HUGE_VAL, value_max = -HUGE_VAL;
    bool ranged = true;
    for (std::size_t f = 0; f < input_count; ++f) {
      MergePart part;
      const egk_status status = read_part(inputs[f], part);
      if (status != EGK_OK) return status;
      const double h = egk_voxel_of(*part.weight);
      if (!(h > 0.0) || egk_voxel_of(*part.value) != h)
        return egk_plugin_error(
            EGK_ERROR_FORMAT,
            "vdb merge: %s does not have egk's transform (uniform voxels of a finite size, "
            "voxel (0,0,0) at the world origin)",
            inputs[f]);
      if (f == 0) voxel = h;
      if (std::abs(h - voxel) > 1e-12 * voxel)
        return egk_plugin_error(EGK_ERROR_FORMAT,
                                "vdb merge: %s has voxel size %.17g, %s has %.17g: write every part with "
                                "the same voxel_size",
                                inputs[f], h, inputs[0], voxel);
      if (!add_kernel_count(part.meta, kernels))
        return egk_plugin_error(EGK_ERROR_FORMAT, "vdb merge: %s: egk_kernels is not a kernel count",
                                inputs[f]);
      ranged = add_value_range(part.meta, value_min, value_max) && ranged;
      if (f == 0) {
        weight = part.weight, value = part.value;
      } else {
        openvdb::tools::compSum(*weight, *part.weight);  // voxel-wise sums; the inputs are consumed
        openvdb::tools::compSum(*value, *part.value);
      }
    }
    openvdb::FloatGrid::Ptr density = make_grid("density", voxel), merged_weight = make_grid("weight", voxel),
                            merged_value = make_grid("value", voxel);
    auto d = density->getAccessor(), w = merged_weight->getAccessor(), v = merged_value->getAccessor();
    auto value_of = value->getConstAccessor();
    const ClampBand band = ranged ? clamp_band(value_min, value_max) : ClampBand{};
    for (auto voxel_on = weight->cbeginValueOn(); voxel_on; ++voxel_on) {
      const double sum = *voxel_on;
      if (!(sum > options->threshold)) continue;
      const openvdb::Coord c = voxel_on.getCoord();
      const double value_sum = value_of.getValue(c);
      d.setValue(c, float(density_of(value_sum, sum, band)));
      w.setValue(c, float(sum));
      v.setValue(c, float(value_sum));
    }
    openvdb::MetaMap meta;
    meta.insertMeta("egk_version", openvdb::StringMetadata(egk_version_string()));
    meta.insertMeta("egk_voxel_size", openvdb::DoubleMetadata(voxel));
    meta.insertMeta("egk_kernels", openvdb::Int64Metadata(kernels));
    meta.insertMeta("egk_threshold", openvdb::DoubleMetadata(options->threshold));
    meta.insertMeta("egk_merged_files", openvdb::Int64Metadata(openvdb::Int64(input_count)));
    if (ranged) {
      meta.insertMeta("egk_value_min", openvdb::DoubleMetadata(value_min));
      meta.insertMeta("egk_value_max", openvdb::DoubleMetadata(value_max));
    }
    return write_grids(path, {density, merged_weight, merged_value}, meta);
  } catch (const std::exception& error) {
    return egk_plugin_error(EGK_ERROR_IO, "vdb merge: %s", error.what());
  }
}

}  // namespace

// This file is the OpenVDB half of the vdb exporter, egk_vdb_openvdb.so: the plugin egk_plugin_vdb.so
// (vdb_plugin.cpp) loads it on its first write or merge, so that OpenVDB is loaded only when a vdb is made.
extern "C" EGK_PLUGIN_EXPORT egk_status egk_vdb_write(egk_ensemble ensemble, const char* path,
                                                      const egk_export_options* options) {
  return write_vdb(ensemble, path, options);
}

extern "C" EGK_PLUGIN_EXPORT egk_status egk_vdb_merge(const char* const* inputs, std::size_t input_count,
                                                      const char* path, const egk_export_options* options) {
  return merge_vdb(inputs, input_count, path, options);
}
