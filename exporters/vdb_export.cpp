// Exporter plugin: the resampled ensemble as an OpenVDB file for Blender and Houdini. Float grids
// "density" (normalised value, value / weight), "weight" (sum of the kernels) and "value" (sum of
// value x kernel), class fog volume, background 0, a linear transform with the voxel size h (default: the
// longest side of the kernel centres' bounding box / 256) and no offset: voxel (i, j, k) is centred at
// world (i h, j h, k h). So every file written with the same h shares one index space, and files of
// parts of an ensemble (MPI ranks) merge by adding voxels (write_merged). Voxels are active where the
// weight exceeds options->threshold (and, with inside_only, inside the mesh).
//
// Splatting is sparse: each kernel's truncated support (g >= cutoff, the core resampler's rule) is binned
// by the 8^3 leaves it overlaps; worker threads fill whole leaves (no write contention), each leaf summing
// its kernels in ensemble order, so the result does not depend on the thread count and equals the core
// resampler (egk_evaluate) at the same voxel centres to rounding. File metadata: egk version, voxel size,
// and the eq. 10 statistics of egk_evaluate on a 64^3 grid over the kernel centres. No "creator" tag is
// written (Blender rotates files that claim to come from Houdini).
#include <openvdb/io/Stream.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/Composite.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "atomic_file.hpp"
#include "common.hpp"
#include "egk/egk_plugin.h"

namespace {

using FloatLeaf = openvdb::FloatTree::LeafNodeType;
constexpr int kLeafLog2 = 3;  // OpenVDB's default 8^3 leaves
constexpr int kLeafDim = 1 << kLeafLog2;
constexpr int kMaxKernelVoxels = 4096;  // per axis: a kernel wider than this needs a larger voxel

// One kernel's splat data: centre, quadric, amplitude, value and its index box (inclusive).
struct Splat {
  double center[3], quadric[9], amplitude, value;
  int lo[3], hi[3];
};

// Floor division by the leaf size that is right for negative indices too.
int leaf_of(int index) {
  return index >= 0 ? index / kLeafDim : -((-index + kLeafDim - 1) / kLeafDim);
}

struct LeafKey {
  int x, y, z;
  bool operator<(const LeafKey& o) const { return x != o.x ? x < o.x : y != o.y ? y < o.y : z < o.z; }
  bool operator==(const LeafKey& o) const { return x == o.x && y == o.y && z == o.z; }
};

egk_status make_splats(const std::vector<egk_kernel>& kernels, double voxel, double cutoff,
                       std::vector<Splat>& splats) {
  const double q_max = std::log(1.0 / cutoff) / std::log(4.0);  // g = 0.25^q >= cutoff
  splats.reserve(kernels.size());
  for (const egk_kernel& k : kernels) {
    Splat s;
    for (int r = 0; r < 3; ++r) s.center[r] = k.center[r];
    std::copy(k.quadric, k.quadric + 9, s.quadric);
    s.amplitude = k.amplitude, s.value = k.value;
    // Half extents of x^T Q x <= q_max: sqrt(q_max (Q^-1)_aa), Q^-1 = R diag(a^2) R^T.
    for (int a = 0; a < 3; ++a) {
      double covariance = 0.0;
      for (int j = 0; j < 3; ++j)
        covariance += k.rotation[3 * a + j] * k.rotation[3 * a + j] * k.axes[j] * k.axes[j];
      const double extent = std::sqrt(q_max * covariance);
      const double lo = std::ceil((k.center[a] - extent) / voxel),
                   hi = std::floor((k.center[a] + extent) / voxel);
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
          const int offset =
              ((x - origin[0]) << (2 * kLeafLog2)) + ((y - origin[1]) << kLeafLog2) + (z - origin[2]);
          weight[offset] += g;
          value[offset] += g * s.value;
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
// null) has FloatLeaf::SIZE entries per leaf of bins.
void splat_grids(const Binning& bins, const egk_export_options& options, double voxel,
                 const std::vector<char>* inside_mask, Leaves& leaves) {
  const std::size_t leaf_count = bins.keys.size();
  leaves.density.assign(leaf_count, nullptr), leaves.weight.assign(leaf_count, nullptr);
  leaves.value.assign(leaf_count, nullptr);

  const double q_max = std::log(1.0 / options.cutoff) / std::log(4.0);
  unsigned threads = options.threads ? options.threads : std::max(1u, std::thread::hardware_concurrency());
  threads = unsigned(std::min<std::size_t>(threads, std::max<std::size_t>(leaf_count, 1)));
  std::atomic<std::size_t> next{0};
  auto work = [&] {
    std::vector<double> weight(FloatLeaf::SIZE), value(FloatLeaf::SIZE);
    for (std::size_t l; (l = next.fetch_add(1)) < leaf_count;) {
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
        d->setValueOn(offset, float(weight[offset] > 1e-9 ? value[offset] / weight[offset] : 0.0));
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
  for (unsigned t = 1; t < threads; ++t) pool.emplace_back(work);
  work();
  for (auto& thread : pool) thread.join();
}

openvdb::FloatGrid::Ptr make_grid(const char* name, double voxel) {
  openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(0.0f);
  grid->setName(name);
  grid->setGridClass(openvdb::GRID_FOG_VOLUME);
  grid->setTransform(openvdb::math::Transform::createLinearTransform(voxel));
  return grid;
}

egk_status write_grids(const char* path, const openvdb::GridPtrVec& grids, const openvdb::MetaMap& meta) {
  return egk_exporters::write_atomically_by_name(path, [&](const std::string& temporary) {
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

// inside_only: the core's inside test (tetrahedra rasterised by egk_evaluate) on each leaf's voxels.
egk_status inside_mask_of(egk_ensemble ensemble, const Binning& bins, const egk_export_options& options,
                          double voxel, std::vector<char>& mask) {
  // The mesh lies in the convex hull of the points, so inside voxels lie in the index box of the kernel
  // centres: the dense inside test needs no more.
  double lo_world[3] = {HUGE_VAL, HUGE_VAL, HUGE_VAL}, hi_world[3] = {-HUGE_VAL, -HUGE_VAL, -HUGE_VAL};
  for (const Splat& s : bins.splats)
    for (int a = 0; a < 3; ++a)
      lo_world[a] = std::min(lo_world[a], s.center[a]), hi_world[a] = std::max(hi_world[a], s.center[a]);
  int lo[3], hi[3];
  for (int a = 0; a < 3; ++a)
    lo[a] = int(std::ceil(lo_world[a] / voxel)),
    hi[a] = std::max(lo[a], int(std::floor(hi_world[a] / voxel)));
  egk_eval_options eval;
  egk_eval_options_default(&eval);
  eval.cutoff = options.cutoff;
  eval.threads = options.threads;
  for (int a = 0; a < 3; ++a) {
    eval.origin[a] = lo[a] * voxel, eval.spacing[a] = voxel;
    eval.dims[a] = std::size_t(hi[a] - lo[a] + 1);
  }
  if (double(eval.dims[0]) * double(eval.dims[1]) * double(eval.dims[2]) > 2e9)
    return egk_plugin_error(EGK_ERROR_INVALID_ARGUMENT,
                            "vdb: inside_only needs a dense grid of more than 2e9 "
                            "voxels: raise voxel_size");
  egk_volume volume = nullptr;
  egk_status status = egk_evaluate(ensemble, &eval, &volume);
  if (status != EGK_OK) return status;
  const std::size_t total = eval.dims[0] * eval.dims[1] * eval.dims[2];
  std::vector<double> inside(total);
  status = egk_volume_copy_field(volume, EGK_FIELD_INSIDE, inside.data(), total);
  egk_volume_release(volume);
  if (status != EGK_OK) return status;
  const std::vector<LeafKey>& keys = bins.keys;
  mask.assign(keys.size() * FloatLeaf::SIZE, 0);
  for (std::size_t l = 0; l < keys.size(); ++l)
    for (int x = 0; x < kLeafDim; ++x)
      for (int y = 0; y < kLeafDim; ++y)
        for (int z = 0; z < kLeafDim; ++z) {
          const long i = long(keys[l].x * kLeafDim + x) - lo[0], j = long(keys[l].y * kLeafDim + y) - lo[1],
                     k = long(keys[l].z * kLeafDim + z) - lo[2];
          if (i < 0 || j < 0 || k < 0 || i >= long(eval.dims[0]) || j >= long(eval.dims[1]) ||
              k >= long(eval.dims[2]))
            continue;
          mask[l * FloatLeaf::SIZE + (x << 6) + (y << 3) + z] =
              inside[std::size_t(i) + eval.dims[0] * (std::size_t(j) + eval.dims[1] * std::size_t(k))] != 0.0;
        }
  return EGK_OK;
}

double default_voxel(const std::vector<egk_kernel>& kernels) {
  double lo[3] = {HUGE_VAL, HUGE_VAL, HUGE_VAL}, hi[3] = {-HUGE_VAL, -HUGE_VAL, -HUGE_VAL};
  for (const egk_kernel& k : kernels)
    for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], k.center[a]), hi[a] = std::max(hi[a], k.center[a]);
  return std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]}) / 256.0;
}

egk_status write_vdb(egk_ensemble ensemble, const char* path, const egk_export_options* options) {
  std::vector<egk_kernel> kernels;
  egk_status status = egk_exporters::data_kernels(ensemble, kernels);
  if (status != EGK_OK) return status;
  if (kernels.empty()) return egk_plugin_error(EGK_ERROR_INVALID_ARGUMENT, "vdb: no kernels to write");
  const double voxel = options->voxel_size > 0.0 ? options->voxel_size : default_voxel(kernels);
  if (!(voxel > 0.0))
    return egk_plugin_error(EGK_ERROR_INVALID_ARGUMENT, "vdb: the kernels span no volume: give voxel_size");
  egk_eval_stats stats{};
  if ((status = statistics(ensemble, *options, stats)) != EGK_OK) return status;
  Binning bins;
  if ((status = bin_kernels(kernels, voxel, options->cutoff, bins)) != EGK_OK) return status;
  std::vector<char> inside;
  if (options->inside_only && (status = inside_mask_of(ensemble, bins, *options, voxel, inside)) != EGK_OK)
    return status;
  try {
    openvdb::initialize();
    Leaves leaves;
    splat_grids(bins, *options, voxel, options->inside_only ? &inside : nullptr, leaves);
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
    meta.insertMeta("egk_kernels", openvdb::Int64Metadata(openvdb::Int64(kernels.size())));
    meta.insertMeta("egk_threshold", openvdb::DoubleMetadata(options->threshold));
    meta.insertMeta("egk_stats_grid", openvdb::StringMetadata("64^3 over the kernel centres"));
    meta.insertMeta("egk_inside_points", openvdb::Int64Metadata(openvdb::Int64(stats.inside_points)));
    meta.insertMeta("egk_S", openvdb::DoubleMetadata(stats.S));
    meta.insertMeta("egk_max_weight", openvdb::DoubleMetadata(stats.max_weight));
    meta.insertMeta("egk_mean_weight", openvdb::DoubleMetadata(stats.mean_weight));
    meta.insertMeta("egk_leakage", openvdb::DoubleMetadata(stats.leakage));
    return write_grids(path, {density, weight, value}, meta);
  } catch (const std::exception& error) {
    return egk_plugin_error(EGK_ERROR_IO, "vdb: writing %s failed: %s", path, error.what());
  }
}

// Sums the weight and value grids of files written by write_vdb with one voxel size; density = value /
// weight where the summed weight exceeds options->threshold (write the parts with threshold 0 so that no
// contribution is lost).
egk_status merge_vdb(const char* const* inputs, std::size_t input_count, const char* path,
                     const egk_export_options* options) {
  try {
    openvdb::initialize();
    openvdb::FloatGrid::Ptr weight, value;
    double voxel = 0.0;
    openvdb::Int64 kernels = 0;
    for (std::size_t f = 0; f < input_count; ++f) {
      openvdb::io::File file(inputs[f]);
      try {
        file.open();
      } catch (const std::exception& error) {
        return egk_plugin_error(EGK_ERROR_IO, "vdb merge: cannot open %s: %s", inputs[f], error.what());
      }
      openvdb::MetaMap::Ptr meta = file.getMetadata();
      auto read = [&](const char* name) -> openvdb::FloatGrid::Ptr {
        if (!file.hasGrid(name)) return nullptr;
        return openvdb::gridPtrCast<openvdb::FloatGrid>(file.readGrid(name));
      };
      openvdb::FloatGrid::Ptr w = read("weight"), v = read("value");
      file.close();
      if (!w || !v)
        return egk_plugin_error(EGK_ERROR_FORMAT, "vdb merge: %s has no float grids 'weight' and 'value'",
                                inputs[f]);
      const double h = w->voxelSize()[0];
      const openvdb::Vec3d origin = w->transform().indexToWorld(openvdb::Coord(0, 0, 0));
      if (!w->transform().isLinear() || std::abs(w->voxelSize()[1] - h) > 1e-12 * h ||
          std::abs(w->voxelSize()[2] - h) > 1e-12 * h || origin.length() > 1e-12 * h)
        return egk_plugin_error(EGK_ERROR_FORMAT,
                                "vdb merge: %s does not have egk's transform (uniform voxels, voxel (0,0,0) "
                                "at the world origin)",
                                inputs[f]);
      if (f == 0) voxel = h;
      if (std::abs(h - voxel) > 1e-12 * voxel)
        return egk_plugin_error(EGK_ERROR_FORMAT,
                                "vdb merge: %s has voxel size %.17g, %s has %.17g: write every part with "
                                "the same voxel_size",
                                inputs[f], h, inputs[0], voxel);
      if (meta && (*meta)["egk_kernels"]) kernels += meta->metaValue<openvdb::Int64>("egk_kernels");
      if (f == 0) {
        weight = w, value = v;
      } else {
        openvdb::tools::compSum(*weight, *w);  // voxel-wise sums; the inputs are consumed
        openvdb::tools::compSum(*value, *v);
      }
    }
    openvdb::FloatGrid::Ptr density = make_grid("density", voxel), merged_weight = make_grid("weight", voxel),
                            merged_value = make_grid("value", voxel);
    auto d = density->getAccessor(), w = merged_weight->getAccessor(), v = merged_value->getAccessor();
    auto value_of = value->getConstAccessor();
    for (auto voxel_on = weight->cbeginValueOn(); voxel_on; ++voxel_on) {
      const double sum = *voxel_on;
      if (!(sum > options->threshold)) continue;
      const openvdb::Coord c = voxel_on.getCoord();
      const double value_sum = value_of.getValue(c);
      d.setValue(c, float(sum > 1e-9 ? value_sum / sum : 0.0));
      w.setValue(c, float(sum));
      v.setValue(c, float(value_sum));
    }
    openvdb::MetaMap meta;
    meta.insertMeta("egk_version", openvdb::StringMetadata(egk_version_string()));
    meta.insertMeta("egk_voxel_size", openvdb::DoubleMetadata(voxel));
    meta.insertMeta("egk_kernels", openvdb::Int64Metadata(kernels));
    meta.insertMeta("egk_threshold", openvdb::DoubleMetadata(options->threshold));
    meta.insertMeta("egk_merged_files", openvdb::Int64Metadata(openvdb::Int64(input_count)));
    return write_grids(path, {density, merged_weight, merged_value}, meta);
  } catch (const std::exception& error) {
    return egk_plugin_error(EGK_ERROR_IO, "vdb merge: %s", error.what());
  }
}

const egk_exporter_desc kExporters[] = {{"vdb", "vdb",
                                         "OpenVDB fog volumes density, weight, value (Blender, Houdini); "
                                         "mergeable",
                                         write_vdb, merge_vdb}};
const egk_plugin_desc kPlugin = {EGK_PLUGIN_ABI_VERSION, "vdb", 0, nullptr, 1, kExporters};

}  // namespace

extern "C" EGK_PLUGIN_EXPORT const egk_plugin_desc* egk_plugin_entry(void) {
  return &kPlugin;
}
