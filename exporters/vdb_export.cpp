// Exporter plugin: the resampled ensemble as an OpenVDB file for Blender and Houdini. Float grids
// "density" (normalised value), "weight" (sum of the kernels) and "value" (sum of value x kernel), class
// fog volume, background 0, a linear transform with the voxel size (default: the longest side of the
// kernel centers' bounding box / 256) whose index (0,0,0) sits at the grid origin; voxels active where the
// weight exceeds options->threshold (and, with inside_only, inside the mesh). The voxel values are those
// of egk_evaluate on the same grid (the core resampler: kernel bounding boxes, z-slab workers), so they
// equal the evaluation exactly. File metadata: egk version, grid size, eq. 10 statistics. No "creator"
// tag is written (Blender rotates files that claim to come from Houdini).
#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "atomic_file.hpp"
#include "egk/egk_plugin.h"

namespace {

struct Box {
  double lo[3] = {HUGE_VAL, HUGE_VAL, HUGE_VAL}, hi[3] = {-HUGE_VAL, -HUGE_VAL, -HUGE_VAL};
  double reach = 0.0;  // largest truncated kernel extent
};

egk_status kernel_box(egk_ensemble ensemble, double cutoff, Box& box) {
  size_t count = 0;
  egk_status status = egk_ensemble_count(ensemble, &count);
  const double q_max = std::log(1.0 / cutoff) / std::log(4.0);
  for (size_t i = 0; status == EGK_OK && i < count; ++i) {
    egk_kernel k;
    k.struct_size = sizeof k;
    if ((status = egk_ensemble_get_kernel(ensemble, i, &k)) != EGK_OK) break;
    for (int a = 0; a < 3; ++a)
      box.lo[a] = std::min(box.lo[a], k.center[a]), box.hi[a] = std::max(box.hi[a], k.center[a]);
    box.reach = std::max(box.reach, k.axes[0] * std::sqrt(q_max));
  }
  return status;
}

egk_status write_vdb(egk_ensemble ensemble, const char* path, const egk_export_options* options) {
  egk_export_options defaults;
  egk_export_options_default(&defaults);
  if (!options) options = &defaults;
  if (!(options->voxel_size >= 0.0) || !(options->threshold >= 0.0) ||
      !(options->cutoff > 0.0 && options->cutoff < 1.0))
    return egk_plugin_error(EGK_ERROR_INVALID_ARGUMENT,
                            "vdb: voxel_size and threshold must be >= 0, cutoff in (0, 1)");
  Box box;
  egk_status status = kernel_box(ensemble, options->cutoff, box);
  if (status != EGK_OK) return status;
  const double longest = std::max({box.hi[0] - box.lo[0], box.hi[1] - box.lo[1], box.hi[2] - box.lo[2]});
  const double voxel = options->voxel_size > 0.0 ? options->voxel_size : longest / 256.0;
  if (!(voxel > 0.0)) return egk_plugin_error(EGK_ERROR_INVALID_ARGUMENT, "vdb: the kernels span no volume");
  const double margin = std::min(box.reach, 64.0 * voxel);  // room for the boundary kernels' tails
  egk_eval_options eval;
  egk_eval_options_default(&eval);
  eval.cutoff = options->cutoff;
  eval.threads = options->threads;
  for (int a = 0; a < 3; ++a) {
    eval.origin[a] = box.lo[a] - margin;
    eval.spacing[a] = voxel;
    eval.dims[a] = std::size_t(std::ceil((box.hi[a] - box.lo[a] + 2.0 * margin) / voxel)) + 1;
    if (eval.dims[a] > 4096)
      return egk_plugin_error(EGK_ERROR_INVALID_ARGUMENT,
                              "vdb: %zu voxels along an axis (at most 4096): raise voxel_size", eval.dims[a]);
  }
  egk_volume volume = nullptr;
  if ((status = egk_evaluate(ensemble, &eval, &volume)) != EGK_OK) return status;
  egk_eval_stats stats;
  stats.struct_size = sizeof stats;
  egk_volume_get_stats(volume, &stats);
  const std::size_t total = eval.dims[0] * eval.dims[1] * eval.dims[2];
  std::vector<double> weight(total), density(total), value(total), inside(total);
  egk_volume_copy_field(volume, EGK_FIELD_WEIGHT, weight.data(), total);
  egk_volume_copy_field(volume, EGK_FIELD_DENSITY, density.data(), total);
  egk_volume_copy_field(volume, EGK_FIELD_VALUE_SUM, value.data(), total);
  if (options->inside_only) egk_volume_copy_field(volume, EGK_FIELD_INSIDE, inside.data(), total);
  egk_volume_release(volume);

  try {
    openvdb::initialize();
    openvdb::math::Transform::Ptr transform = openvdb::math::Transform::createLinearTransform(voxel);
    transform->postTranslate(openvdb::Vec3d(eval.origin[0], eval.origin[1], eval.origin[2]));
    auto make = [&](const char* name) {
      openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(0.0f);
      grid->setName(name);
      grid->setGridClass(openvdb::GRID_FOG_VOLUME);
      grid->setTransform(transform);
      return grid;
    };
    openvdb::FloatGrid::Ptr density_grid = make("density"), weight_grid = make("weight"),
                            value_grid = make("value");
    auto d = density_grid->getAccessor(), w = weight_grid->getAccessor(), v = value_grid->getAccessor();
    std::size_t n = 0;
    for (std::size_t k = 0; k < eval.dims[2]; ++k)
      for (std::size_t j = 0; j < eval.dims[1]; ++j)
        for (std::size_t i = 0; i < eval.dims[0]; ++i, ++n) {
          if (!(weight[n] > options->threshold) || (options->inside_only && inside[n] == 0.0)) continue;
          const openvdb::Coord ijk{int(i), int(j), int(k)};
          d.setValue(ijk, float(density[n]));
          w.setValue(ijk, float(weight[n]));
          v.setValue(ijk, float(value[n]));
        }
    openvdb::GridPtrVec grids{density_grid, weight_grid, value_grid};
    openvdb::MetaMap meta;
    meta.insertMeta("egk_version", openvdb::StringMetadata(egk_version_string()));
    meta.insertMeta("egk_voxel_size", openvdb::DoubleMetadata(voxel));
    meta.insertMeta("egk_inside_points", openvdb::Int64Metadata(openvdb::Int64(stats.inside_points)));
    meta.insertMeta("egk_S", openvdb::DoubleMetadata(stats.S));
    meta.insertMeta("egk_max_weight", openvdb::DoubleMetadata(stats.max_weight));
    meta.insertMeta("egk_mean_weight", openvdb::DoubleMetadata(stats.mean_weight));
    meta.insertMeta("egk_leakage", openvdb::DoubleMetadata(stats.leakage));
    return egk_exporters::write_atomically_by_name(path, [&](const std::string& temporary) {
      openvdb::io::File file(temporary);
      file.write(grids, meta);
      file.close();
      return EGK_OK;
    });
  } catch (const std::exception& error) {
    return egk_plugin_error(EGK_ERROR_IO, "vdb: writing %s failed: %s", path, error.what());
  }
}

const egk_exporter_desc kExporters[] = {
    {"vdb", "vdb", "OpenVDB fog volumes density, weight, value (Blender, Houdini)", write_vdb}};
const egk_plugin_desc kPlugin = {EGK_PLUGIN_ABI_VERSION, "vdb", 0, nullptr, 1, kExporters};

}  // namespace

extern "C" EGK_PLUGIN_EXPORT const egk_plugin_desc* egk_plugin_entry(void) {
  return &kPlugin;
}
