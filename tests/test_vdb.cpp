// The OpenVDB exporter, read back with OpenVDB: grid names, class, transform, metadata, and >= 1000
// active voxels against the core resampler (egk_evaluate) at the same voxel centres.
#include <openvdb/openvdb.h>

#include <cmath>
#include <cstdlib>
#include <string>
#include <vector>

#include "egk/egk.h"

extern "C" {
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <cmocka.h>
}

namespace {

#define CHECK_OK(call) assert_int_equal((call), EGK_OK)

void test_vdb_round_trip(void**) {
  const std::size_t count = 400;
  std::vector<double> xyz(3 * count), values(count);
  unsigned long long seed = 5;
  auto random = [&] {
    seed ^= seed >> 12, seed ^= seed << 25, seed ^= seed >> 27;
    return double((seed * 2685821657736338717ULL) >> 11) / 9007199254740992.0;
  };
  for (double& v : xyz) v = random();
  for (std::size_t i = 0; i < count; ++i) values[i] = 1.0 + xyz[3 * i];
  egk_context context = nullptr;
  CHECK_OK(egk_context_create(&context));
  CHECK_OK(egk_context_set_points(context, &xyz[0], &xyz[1], &xyz[2], count, 24, EGK_ARRAY_BORROW));
  CHECK_OK(egk_context_set_values(context, values.data(), count, 0, EGK_ARRAY_BORROW));
  egk_fit_options fit;
  egk_fit_options_default(&fit);
  egk_ensemble ensemble = nullptr;
  CHECK_OK(egk_fit(context, &fit, &ensemble));
  CHECK_OK(egk_ensemble_refine(ensemble, nullptr, nullptr));
  const char* tmp = std::getenv("EGK_TEST_TMP");
  const std::string path = std::string(tmp ? tmp : ".") + "/kernels.vdb";
  egk_export_options options;
  egk_export_options_default(&options);
  options.voxel_size = 0.02;
  CHECK_OK(egk_export_file(ensemble, path.c_str(), &options));

  openvdb::initialize();
  openvdb::io::File file(path);
  file.open();
  openvdb::MetaMap::Ptr meta = file.getMetadata();
  assert_true(meta->metaValue<std::string>("egk_version") == egk_version_string());
  assert_true((*meta)["creator"] == nullptr);
  openvdb::GridPtrVecPtr grids = file.getGrids();
  file.close();
  assert_int_equal(grids->size(), 3);
  openvdb::FloatGrid::Ptr density, weight, value;
  for (const auto& base : *grids) {
    assert_true(base->getGridClass() == openvdb::GRID_FOG_VOLUME);
    assert_true(std::abs(base->voxelSize()[0] - 0.02) < 1e-12 &&
                std::abs(base->voxelSize()[2] - 0.02) < 1e-12);
    auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>(base);
    assert_non_null(grid.get());
    assert_true(grid->background() == 0.0f);
    if (base->getName() == "density") density = grid;
    if (base->getName() == "weight") weight = grid;
    if (base->getName() == "value") value = grid;
  }
  assert_non_null(density.get());
  assert_non_null(weight.get());
  assert_non_null(value.get());

  // The core resampler on the grid whose point (i, j, k) is the centre of voxel (i, j, k).
  const openvdb::Vec3d origin = weight->transform().indexToWorld(openvdb::Coord(0, 0, 0));
  const openvdb::CoordBBox box = weight->evalActiveVoxelBoundingBox();
  assert_true(box.min().x() >= 0 && box.min().y() >= 0 && box.min().z() >= 0);
  egk_eval_options eval;
  egk_eval_options_default(&eval);
  for (int a = 0; a < 3; ++a) {
    eval.origin[a] = origin[a];
    eval.spacing[a] = 0.02;
    eval.dims[a] = std::size_t(box.max()[a]) + 1;
  }
  egk_volume volume = nullptr;
  CHECK_OK(egk_evaluate(ensemble, &eval, &volume));
  const std::size_t total = eval.dims[0] * eval.dims[1] * eval.dims[2];
  std::vector<double> w(total), d(total), v(total);
  CHECK_OK(egk_volume_copy_field(volume, EGK_FIELD_WEIGHT, w.data(), total));
  CHECK_OK(egk_volume_copy_field(volume, EGK_FIELD_DENSITY, d.data(), total));
  CHECK_OK(egk_volume_copy_field(volume, EGK_FIELD_VALUE_SUM, v.data(), total));
  std::size_t compared = 0;
  double worst = 0.0;
  auto density_access = density->getConstAccessor();
  auto value_access = value->getConstAccessor();
  for (auto voxel = weight->cbeginValueOn(); voxel; ++voxel) {
    const openvdb::Coord c = voxel.getCoord();
    const std::size_t n =
        std::size_t(c.x()) + eval.dims[0] * (std::size_t(c.y()) + eval.dims[1] * std::size_t(c.z()));
    const double pairs[3][2] = {
        {*voxel, w[n]}, {density_access.getValue(c), d[n]}, {value_access.getValue(c), v[n]}};
    for (const auto& pair : pairs)
      worst = std::max(worst, std::abs(pair[0] - pair[1]) / std::max(std::abs(pair[1]), 1e-30));
    assert_true(w[n] > options.threshold);
    ++compared;
  }
  print_message("VDB: %zu active voxels compared, largest relative difference %.3g\n", compared, worst);
  assert_true(compared >= 1000);
  assert_true(worst <= 1e-5);
  // voxels below the threshold are inactive
  std::size_t below = 0;
  for (std::size_t n = 0; n < total; ++n) below += w[n] <= options.threshold;
  assert_int_equal(weight->activeVoxelCount() + below, total);
  egk_volume_release(volume);
  egk_ensemble_release(ensemble);
  egk_context_release(context);
}

}  // namespace

int main() {
  const struct CMUnitTest tests[] = {cmocka_unit_test(test_vdb_round_trip)};
  return cmocka_run_group_tests(tests, nullptr, nullptr);
}
