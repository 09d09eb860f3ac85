// The OpenVDB exporter, read back with OpenVDB: grid names, class, transform, metadata, and >= 1000
// active voxels against the core resampler (egk_evaluate) at the same voxel centres; the reconstruction
// contract (first-order terms, clamp) against a brute-force sum; merging; the splat's budget for the
// default and a given voxel size.
#include <openvdb/openvdb.h>
#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "egk/egk.h"
#include "vdb_compare.hpp"

extern "C" {
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <cmocka.h>
}

// The folder the test writes into: EGK_TEST_TMP, else a new folder under /tmp (never the working directory).
static std::string tmp_dir() {
  static std::string folder;
  if (folder.empty()) {
    const char* given = std::getenv("EGK_TEST_TMP");
    char made[] = "/tmp/egk_test_vdb_XXXXXX";
    folder = given && *given ? given : mkdtemp(made) ? made : "/tmp";
  }
  return folder;
}

namespace {

#define CHECK_OK(call) assert_int_equal((call), EGK_OK)

openvdb::FloatGrid::Ptr read_grid(const std::string& path, const char* name) {
  openvdb::FloatGrid::Ptr grid = egk_test::read_grid(path, name);
  assert_non_null(grid.get());
  return grid;
}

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
  egk_fit_options_default_v2(&fit);
  fit.ghosts = 0;  // the kernels of bare boundary cells: the largest, the budget's case
  egk_ensemble ensemble = nullptr;
  CHECK_OK(egk_fit(context, &fit, &ensemble));
  CHECK_OK(egk_ensemble_refine(ensemble, nullptr, nullptr));
  const std::string path = tmp_dir() + "/kernels.vdb";
  egk_export_options options;
  egk_export_options_default_v2(&options);
  options.inside_only = 0;  // the kernels' whole support, against the core resampler
  options.voxel_size = 0.04;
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
    assert_true(std::abs(base->voxelSize()[0] - 0.04) < 1e-12 &&
                std::abs(base->voxelSize()[2] - 0.04) < 1e-12);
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

  // egk's index space: voxel (i, j, k) is centred at world (i h, j h, k h).
  const openvdb::Vec3d zero = weight->transform().indexToWorld(openvdb::Coord(0, 0, 0));
  assert_true(zero.length() < 1e-12);
  const openvdb::Vec3d one = weight->transform().indexToWorld(openvdb::Coord(1, 2, 3));
  assert_true(std::abs(one[0] - 0.04) < 1e-12 && std::abs(one[1] - 0.08) < 1e-12 &&
              std::abs(one[2] - 0.12) < 1e-12);
  // The core resampler on the grid whose point (i, j, k) is the centre of voxel box.min + (i, j, k).
  const openvdb::CoordBBox box = weight->evalActiveVoxelBoundingBox();
  const openvdb::Vec3d origin = weight->transform().indexToWorld(box.min());
  egk_eval_options eval;
  egk_eval_options_default(&eval);
  for (int a = 0; a < 3; ++a) {
    eval.origin[a] = origin[a];
    eval.spacing[a] = 0.04;
    eval.dims[a] = std::size_t(box.max()[a] - box.min()[a]) + 1;
  }
  egk_volume volume = nullptr;
  CHECK_OK(egk_evaluate(ensemble, &eval, &volume));
  const std::size_t total = eval.dims[0] * eval.dims[1] * eval.dims[2];
  std::vector<double> w(total), d(total), v(total);
  CHECK_OK(egk_volume_copy_field(volume, EGK_FIELD_WEIGHT, w.data(), total));
  CHECK_OK(egk_volume_copy_field(volume, EGK_FIELD_DENSITY, d.data(), total));
  CHECK_OK(egk_volume_copy_field(volume, EGK_FIELD_VALUE_SUM, v.data(), total));
  std::size_t compared = 0;
  double worst = 0.0, largest_density = 0.0;
  for (double x : d) largest_density = std::max(largest_density, std::abs(x));
  auto density_access = density->getConstAccessor();
  auto value_access = value->getConstAccessor();
  // density and value are read at the voxel's own coordinate
  for (auto voxel = weight->cbeginValueOn(); voxel; ++voxel) {
    const openvdb::Coord c = voxel.getCoord() - box.min();
    const std::size_t n =
        std::size_t(c.x()) + eval.dims[0] * (std::size_t(c.y()) + eval.dims[1] * std::size_t(c.z()));
    const double pairs[3][2] = {{*voxel, w[n]},
                                {density_access.getValue(voxel.getCoord()), d[n]},
                                {value_access.getValue(voxel.getCoord()), v[n]}};
    // relative to the weight, to max |density| and to weight x max |density| (the value sum crosses 0)
    const double scales[3] = {w[n], largest_density, w[n] * largest_density};
    for (int p = 0; p < 3; ++p)
      worst = std::max(worst, std::abs(pairs[p][0] - pairs[p][1]) / std::max(scales[p], 1e-30));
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

  // inside_only: exactly the voxels above the threshold that the core's inside test (rasterised
  // tetrahedra) marks inside.
  options.inside_only = 1;
  const std::string inside_path = tmp_dir() + "/kernels_inside.vdb";
  CHECK_OK(egk_export_file(ensemble, inside_path.c_str(), &options));
  openvdb::FloatGrid::Ptr inside_weight = read_grid(inside_path, "weight");
  std::vector<double> inside(total);
  CHECK_OK(egk_volume_copy_field(volume, EGK_FIELD_INSIDE, inside.data(), total));
  std::size_t expected_inside = 0;
  for (std::size_t n = 0; n < total; ++n) expected_inside += w[n] > options.threshold && inside[n] != 0.0;
  for (auto voxel = inside_weight->cbeginValueOn(); voxel; ++voxel) {
    const openvdb::Coord c = voxel.getCoord() - box.min();
    assert_true(inside[std::size_t(c.x()) +
                       eval.dims[0] * (std::size_t(c.y()) + eval.dims[1] * std::size_t(c.z()))] != 0.0);
  }
  print_message("VDB inside_only: %zu active voxels (%zu expected)\n",
                std::size_t(inside_weight->activeVoxelCount()), expected_inside);
  assert_int_equal(inside_weight->activeVoxelCount(), expected_inside);
  assert_true(expected_inside > 100 && expected_inside < compared);
  egk_volume_release(volume);
  egk_ensemble_release(ensemble);
  egk_context_release(context);
}

// Two parts of one point set (each owning half, the rest ghost points) written with threshold 0 and
// merged equal the whole ensemble's file: the same active voxels (but for ones within 1e-5 of the
// threshold) with weight, value and density within 1e-6 relative (to the weight for the value sum, whose
// parts may cancel, and to max |f| = 1 for the density).
void test_vdb_merge(void**) {
  const std::size_t count = 500;
  std::vector<double> xyz(3 * count), values(count);
  unsigned long long seed = 11;
  auto random = [&] {
    seed ^= seed >> 12, seed ^= seed << 25, seed ^= seed >> 27;
    return double((seed * 2685821657736338717ULL) >> 11) / 9007199254740992.0;
  };
  for (double& v : xyz) v = random();
  for (std::size_t i = 0; i < count; ++i) values[i] = std::cos(3.0 * xyz[3 * i + 1]);
  egk_context context = nullptr;
  CHECK_OK(egk_context_create(&context));
  CHECK_OK(egk_context_set_points(context, &xyz[0], &xyz[1], &xyz[2], count, 24, EGK_ARRAY_BORROW));
  CHECK_OK(egk_context_set_values(context, values.data(), count, 0, EGK_ARRAY_BORROW));
  egk_fit_options fit;
  egk_fit_options_default_v2(&fit);
  // Refinement and interpolating coefficients solve over the whole ensemble; first-order terms need only
  // the mesh neighbours, which the ghost points give each part: parts then sum to the whole.
  fit.refine = 0;
  fit.terms = EGK_TERMS_FIRST_ORDER;
  egk_ensemble whole = nullptr;
  CHECK_OK(egk_fit(context, &fit, &whole));
  const std::string dir = tmp_dir();
  egk_export_options options;
  egk_export_options_default_v2(&options);
  options.inside_only = 0;  // parts to merge carry their whole support (the merge has no mesh)
  options.voxel_size = 0.05;
  CHECK_OK(egk_export_file(whole, (dir + "/whole.vdb").c_str(), &options));
  std::vector<std::string> parts;
  egk_export_options part_options = options;
  part_options.threshold = 0.0;
  for (int part = 0; part < 2; ++part) {
    std::vector<unsigned char> ghost(count);
    for (std::size_t i = 0; i < count; ++i) ghost[i] = (xyz[3 * i] < 0.5) != (part == 0);
    CHECK_OK(egk_context_set_ghost_points(context, ghost.data(), count, 0, EGK_ARRAY_BORROW));
    egk_ensemble half = nullptr;
    CHECK_OK(egk_fit(context, &fit, &half));
    parts.push_back(dir + "/part" + std::to_string(part) + ".vdb");
    CHECK_OK(egk_export_file(half, parts.back().c_str(), &part_options));
    egk_ensemble_release(half);
  }
  const char* inputs[2] = {parts[0].c_str(), parts[1].c_str()};
  const std::string merged_path = dir + "/merged.vdb";
  CHECK_OK(egk_merge_files(inputs, 2, merged_path.c_str(), &options));

  for (const char* name : {"weight", "value", "density"}) {
    const egk_test::GridDifference d =
        egk_test::compare_grids(dir + "/whole.vdb", merged_path, name, options.threshold);
    print_message(
        "VDB merge, %s: %zu voxels compared, %zu at the threshold, %zu only in one file, largest "
        "relative difference %.3g\n",
        name, d.compared, d.borderline, d.missing, d.largest);
    assert_int_equal(d.missing, 0);
    assert_true(d.compared > 10000);
    assert_true(d.largest <= 1e-6);
  }
  // Bad merges leave the target untouched.
  std::FILE* keep = std::fopen((dir + "/kept.vdb").c_str(), "w");
  std::fputs("keep me", keep);
  std::fclose(keep);
  egk_export_options other = options;
  other.voxel_size = 0.07;  // another voxel size (0.03 is beyond the splat budget of these kernels)
  CHECK_OK(egk_export_file(whole, (dir + "/coarse.vdb").c_str(), &other));
  const char* mixed[2] = {parts[0].c_str(), (dir + "/coarse.vdb").c_str()};
  const std::string coarse = dir + "/coarse.vdb";
  mixed[1] = coarse.c_str();
  assert_int_equal(egk_merge_files(mixed, 2, (dir + "/kept.vdb").c_str(), &options), EGK_ERROR_FORMAT);
  print_message("refused: %s\n", egk_last_error_message());
  const std::string missing = dir + "/no-such-file.vdb";
  const char* absent[1] = {missing.c_str()};
  assert_int_equal(egk_merge_files(absent, 1, (dir + "/kept.vdb").c_str(), &options), EGK_ERROR_IO);
  assert_int_equal(egk_merge_files(inputs, 2, (dir + "/kept.csv").c_str(), &options), EGK_ERROR_NOT_FOUND);
  char text[16] = {0};
  keep = std::fopen((dir + "/kept.vdb").c_str(), "r");
  assert_non_null(std::fgets(text, sizeof text, keep));
  std::fclose(keep);
  assert_string_equal(text, "keep me");
  egk_ensemble_release(whole);
  egk_context_release(context);
}

// The contract (egk.h, "The reconstruction contract") at voxel centre x, brute force over the kernels.
struct Contract {
  double weight = 0.0, value = 0.0, density = 0.0, unclamped = 0.0, plain = 0.0;
};

Contract contract_at(const std::vector<egk_kernel>& kernels, double cutoff, const double x[3]) {
  double lo = HUGE_VAL, hi = -HUGE_VAL;
  for (const egk_kernel& k : kernels)
    if (!(k.flags & (EGK_KERNEL_DUPLICATE | EGK_KERNEL_GHOST_POINT)))
      lo = std::min(lo, k.value), hi = std::max(hi, k.value);
  Contract c;
  double plain_sum = 0.0;
  for (const egk_kernel& k : kernels) {
    if (k.flags & (EGK_KERNEL_DUPLICATE | EGK_KERNEL_GHOST_POINT)) continue;
    const double d[3] = {x[0] - k.center[0], x[1] - k.center[1], x[2] - k.center[2]};
    double q = 0.0;
    for (int r = 0; r < 3; ++r)
      for (int col = 0; col < 3; ++col) q += d[r] * k.quadric[3 * r + col] * d[col];
    if (std::pow(0.25, q) < cutoff) continue;
    const double w = k.amplitude * std::pow(0.25, q);
    c.weight += w;
    c.value += w * (k.coefficient + k.gradient[0] * d[0] + k.gradient[1] * d[1] + k.gradient[2] * d[2]);
    plain_sum += w * k.value;
  }
  if (c.weight > 0.0) {
    c.unclamped = c.value / c.weight;
    c.density = std::min(std::max(c.unclamped, lo - 0.05 * (hi - lo)), hi + 0.05 * (hi - lo));
    c.plain = plain_sum / c.weight;
  }
  return c;
}

// The file follows the reconstruction contract with first-order terms: a jittered grid's step field on a
// slope (whose interpolating coefficients ring, so the clamp binds), and a ghost point with an
// out-of-range value (which takes no part, in the clamp band neither). At every active voxel the density
// equals egk_evaluate's at the voxel centre to float precision; at a sample of them weight, value and density
// equal the contract summed here from egk_ensemble_get_kernel (egk_evaluate's to 1e-12); a file written with
// threshold 0 and merged alone gives the same density (the clamp band travels in the metadata).
void test_vdb_contract(void**) {
  const std::size_t nx = 12, ny = 11, nz = 10, count = nx * ny * nz;
  std::vector<double> xyz(3 * count), values(count);
  unsigned long long seed = 17;
  auto random = [&] {
    seed ^= seed >> 12, seed ^= seed << 25, seed ^= seed >> 27;
    return double((seed * 2685821657736338717ULL) >> 11) / 9007199254740992.0;
  };
  const std::size_t sides[3] = {nx, ny, nz};
  for (std::size_t p = 0; p < count; ++p) {
    const std::size_t ijk[3] = {p % nx, p / nx % ny, p / (nx * ny)};
    bool inner = true;
    for (int a = 0; a < 3; ++a) inner = inner && ijk[a] > 0 && ijk[a] + 1 < sides[a];
    for (int a = 0; a < 3; ++a)
      xyz[3 * p + a] = (double(ijk[a]) + (inner ? 0.6 * (random() - 0.5) : 0.0)) / double(sides[a] - 1);
    values[p] = (xyz[3 * p] + 0.3 * xyz[3 * p + 1] > 0.55 ? 1.0 : 0.0) + 0.2 * xyz[3 * p + 2];
  }
  const std::size_t ghost_point = 5 + nx * (5 + ny * 5);
  values[ghost_point] = -30.0;
  std::vector<unsigned char> ghost(count, 0);
  ghost[ghost_point] = 1;
  egk_context context = nullptr;
  CHECK_OK(egk_context_create(&context));
  CHECK_OK(egk_context_set_points(context, &xyz[0], &xyz[1], &xyz[2], count, 24, EGK_ARRAY_BORROW));
  CHECK_OK(egk_context_set_values(context, values.data(), count, 0, EGK_ARRAY_BORROW));
  CHECK_OK(egk_context_set_structured(context, nx, ny, nz));
  CHECK_OK(egk_context_set_ghost_points(context, ghost.data(), count, 0, EGK_ARRAY_BORROW));
  egk_fit_options fit;
  egk_fit_options_default_v2(&fit);
  egk_ensemble ensemble = nullptr;
  CHECK_OK(egk_fit(context, &fit, &ensemble));
  egk_fit_stats fit_stats;
  fit_stats.struct_size = sizeof fit_stats;
  CHECK_OK(egk_ensemble_get_stats(ensemble, &fit_stats));
  assert_int_equal(fit_stats.terms, EGK_TERMS_INTERPOLATING);
  std::vector<egk_kernel> kernels(count);
  std::size_t sloped = 0;
  for (std::size_t i = 0; i < count; ++i) {
    kernels[i].struct_size = sizeof(egk_kernel);
    CHECK_OK(egk_ensemble_get_kernel(ensemble, i, &kernels[i]));
    sloped += kernels[i].gradient[0] != 0.0 || kernels[i].gradient[1] != 0.0 || kernels[i].gradient[2] != 0.0;
  }
  assert_true(kernels[ghost_point].flags & EGK_KERNEL_GHOST_POINT);
  assert_true(sloped > count / 2);

  const double h = 0.03;
  const std::string dir = tmp_dir();
  const std::string path = dir + "/contract.vdb", part = dir + "/contract_part.vdb",
                    merged = dir + "/contract_merged.vdb";
  egk_export_options options;
  egk_export_options_default_v2(&options);
  options.inside_only = 0;  // the contract on the whole support; parts to merge need it too
  options.voxel_size = h;
  CHECK_OK(egk_export_file(ensemble, path.c_str(), &options));
  egk_export_options part_options = options;
  part_options.threshold = 0.0;
  CHECK_OK(egk_export_file(ensemble, part.c_str(), &part_options));
  const char* inputs[1] = {part.c_str()};
  CHECK_OK(egk_merge_files(inputs, 1, merged.c_str(), &options));

  openvdb::FloatGrid::Ptr density = read_grid(path, "density"), weight = read_grid(path, "weight"),
                          value = read_grid(path, "value");
  // egk_evaluate at the voxel centres of the active box.
  const openvdb::CoordBBox box = weight->evalActiveVoxelBoundingBox();
  egk_eval_options eval;
  egk_eval_options_default(&eval);
  eval.cutoff = options.cutoff;
  eval.density_only = 1;
  for (int a = 0; a < 3; ++a) {
    eval.origin[a] = box.min()[a] * h;
    eval.spacing[a] = h;
    eval.dims[a] = std::size_t(box.max()[a] - box.min()[a]) + 1;
  }
  egk_volume volume = nullptr;
  CHECK_OK(egk_evaluate(ensemble, &eval, &volume));
  const std::size_t total = eval.dims[0] * eval.dims[1] * eval.dims[2];
  std::vector<double> d(total);
  CHECK_OK(egk_volume_copy_field(volume, EGK_FIELD_DENSITY, d.data(), total));
  egk_volume_release(volume);

  auto density_access = density->getConstAccessor(), value_access = value->getConstAccessor();
  std::size_t compared = 0, sampled = 0, clamped = 0, sloping = 0;
  double worst_eval = 0.0, worst_contract = 0.0, worst_core = 0.0;
  for (auto voxel = weight->cbeginValueOn(); voxel; ++voxel) {
    const openvdb::Coord ijk = voxel.getCoord(), c = ijk - box.min();
    const std::size_t n =
        std::size_t(c.x()) + eval.dims[0] * (std::size_t(c.y()) + eval.dims[1] * std::size_t(c.z()));
    const double f = density_access.getValue(ijk);
    worst_eval = std::max(worst_eval, std::abs(f - d[n]) / std::max(1.0, std::abs(d[n])));
    if (compared++ % 7 != 0) continue;
    const double x[3] = {ijk.x() * h, ijk.y() * h, ijk.z() * h};
    const Contract k = contract_at(kernels, options.cutoff, x);
    const double pairs[3][2] = {{*voxel, k.weight}, {value_access.getValue(ijk), k.value}, {f, k.density}};
    for (const auto& pair : pairs)
      worst_contract = std::max(worst_contract, std::abs(pair[0] - pair[1]) / std::max(k.weight, 1.0));
    worst_core = std::max(worst_core, std::abs(d[n] - k.density));
    clamped += std::abs(k.unclamped - k.density) > 1e-3;
    sloping += std::abs(k.density - k.plain) > 1e-3;
    ++sampled;
  }
  print_message(
      "VDB contract: %zu active voxels against egk_evaluate (largest difference %.3g), %zu against the "
      "contract (%.3g; egk_evaluate %.3g), %zu clamped, %zu off the plain sum\n",
      compared, worst_eval, sampled, worst_contract, worst_core, clamped, sloping);
  assert_true(compared >= 20000 && sampled >= 2000);
  assert_true(worst_eval <= 1e-6);
  assert_true(worst_contract <= 1e-6);
  assert_true(worst_core <= 1e-12);
  assert_true(clamped >= 10 && sloping >= 100);

  const egk_test::GridDifference m = egk_test::compare_grids(path, merged, "density", options.threshold);
  print_message(
      "VDB contract, merged alone: %zu voxels compared, %zu only in one file, largest difference %.3g\n",
      m.compared, m.missing, m.largest);
  assert_int_equal(m.missing, 0);
  assert_true(double(m.compared) >= 0.999 * double(compared));  // but for voxels at the threshold
  assert_true(m.largest <= 1e-6);
  egk_ensemble_release(ensemble);
  egk_context_release(context);
}

// The default voxel size caps the splat's work. 7 points (5 on a line, 2 off it) fit kernels up to ~4 wide
// in a box 4 long: the box's longest side / 256 would mean ~3e9 voxel visits (minutes, gigabytes). The
// default grows the voxel so that the estimated visits stay within the budget (2^26 + 2^14 per kernel,
// exporters/write_vdb.cpp), and a given voxel size beyond it is refused with one that fits.
void test_vdb_voxel_budget(void**) {
  const double xyz[7][3] = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {3, 0, 0}, {4, 0, 0}, {1, 1, 0}, {2, 0, 1}};
  const double values[7] = {1, 2, 3, 4, 5, 2, 3};
  egk_context context = nullptr;
  CHECK_OK(egk_context_create(&context));
  CHECK_OK(egk_context_set_points(context, &xyz[0][0], &xyz[0][1], &xyz[0][2], 7, 24, EGK_ARRAY_BORROW));
  CHECK_OK(egk_context_set_values(context, values, 7, 0, EGK_ARRAY_BORROW));
  egk_fit_options fit;
  egk_fit_options_default_v2(&fit);
  fit.compact = 0;  // the paper's guides: compact kernels stay within 3 d8, far below the budget
  egk_ensemble ensemble = nullptr;
  CHECK_OK(egk_fit(context, &fit, &ensemble));
  const std::string dir = tmp_dir() + "/budget";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const double budget = double(1 << 26) + 7.0 * double(1 << 14);

  egk_export_options options;
  egk_export_options_default_v2(&options);
  const std::string path = dir + "/default.vdb";
  CHECK_OK(egk_export_file(ensemble, path.c_str(), &options));
  openvdb::initialize();
  openvdb::io::File file(path);
  file.open();
  openvdb::MetaMap::Ptr meta = file.getMetadata();
  file.close();
  const double voxel = meta->metaValue<double>("egk_voxel_size");
  const auto visits = meta->metaValue<openvdb::Int64>("egk_voxel_visits");
  const std::string rule = meta->metaValue<std::string>("egk_voxel_size_rule");
  const openvdb::Index64 active = read_grid(path, "weight")->activeVoxelCount();
  print_message("7 points: voxel %.4g (box / 256 = %.4g), %lld voxel visits, %llu active voxels; %s\n", voxel,
                4.0 / 256, static_cast<long long>(visits), static_cast<unsigned long long>(active),
                rule.c_str());
  assert_true(voxel > 2.0 * 4.0 / 256);
  assert_true(rule.find("grown") != std::string::npos);
  assert_true(visits > 0 && double(visits) <= budget);
  assert_true(active > 1000 && double(active) <= double(visits));

  // The box's longest side / 256, given explicitly, is refused: nothing written, and the size it names fits.
  options.voxel_size = 4.0 / 256;
  const std::string refused = dir + "/refused.vdb";
  assert_int_equal(egk_export_file(ensemble, refused.c_str(), &options), EGK_ERROR_INVALID_ARGUMENT);
  const std::string message = egk_last_error_message();
  print_message("refused: %s\n", message.c_str());
  assert_true(message.find("voxel visits") != std::string::npos);
  const std::size_t named = message.find("use voxel_size ");
  assert_true(named != std::string::npos);
  std::size_t files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) files += entry.path() != path;
  assert_int_equal(files, 0);
  options.voxel_size = std::strtod(message.c_str() + named + std::strlen("use voxel_size "), nullptr);
  assert_true(options.voxel_size >= voxel && options.voxel_size < 1.1 * voxel);
  if (!std::getenv("EGK_UNDER_VALGRIND"))  // another 2^26 voxel visits: natively only
    CHECK_OK(egk_export_file(ensemble, refused.c_str(), &options));
  std::filesystem::remove_all(dir);  // two files of ~130 MB
  egk_ensemble_release(ensemble);
  egk_context_release(context);
}

// The default VDB looks like the data: of Blunt Fin's and Combustion's summed density at most 2 % lies
// outside the points' bounding box (the kernels' whole support, --no-inside-only, puts 54 % and 10 %
// there). Natively only (two fits and four splats of the datasets).
void test_vdb_default_stays_in_the_data(void**) {
  const char* dir = std::getenv("EGK_DATA_DIR");
  const std::string data = dir && *dir ? dir : "../shared/data";
  if (std::getenv("EGK_UNDER_VALGRIND") || !std::filesystem::exists(data + "/bluntfinxyz.bin")) {
    print_message("the datasets are not at %s (or under valgrind): not checked\n", data.c_str());
    return;
  }
  for (const char* name : {"bluntfin", "comb"}) {
    egk_context context = nullptr;
    CHECK_OK(egk_context_create(&context));
    egk_read_options read;
    egk_read_options_default(&read);
    const std::string q = data + "/" + name + "q.bin";
    read.aux_path = q.c_str();
    CHECK_OK(egk_read_file(context, (data + "/" + name + "xyz.bin").c_str(), &read));
    egk_ensemble ensemble = nullptr;
    CHECK_OK(egk_fit(context, nullptr, &ensemble));
    double lo[3] = {HUGE_VAL, HUGE_VAL, HUGE_VAL}, hi[3] = {-HUGE_VAL, -HUGE_VAL, -HUGE_VAL};
    size_t count = 0;
    CHECK_OK(egk_ensemble_count(ensemble, &count));
    for (size_t i = 0; i < count; ++i) {
      egk_kernel k;
      k.struct_size = sizeof k;
      CHECK_OK(egk_ensemble_get_kernel(ensemble, i, &k));
      for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], k.center[a]), hi[a] = std::max(hi[a], k.center[a]);
    }
    double share[2] = {0, 0};
    for (int whole = 0; whole < 2; ++whole) {
      egk_export_options options;
      egk_export_options_default_v2(&options);
      options.inside_only = whole ? 0 : 1;
      const std::string path = tmp_dir() + "/" + name + (whole ? "_whole.vdb" : "_default.vdb");
      CHECK_OK(egk_export_file(ensemble, path.c_str(), whole ? &options : nullptr));
      const openvdb::FloatGrid::Ptr density = read_grid(path, "density");
      double total = 0.0, outside = 0.0;
      for (auto voxel = density->cbeginValueOn(); voxel; ++voxel) {
        const openvdb::Vec3d x = density->indexToWorld(voxel.getCoord());
        bool out = false;
        for (int a = 0; a < 3; ++a) out = out || x[a] < lo[a] || x[a] > hi[a];
        total += *voxel;
        outside += out ? *voxel : 0.0;
      }
      share[whole] = outside / total;
      std::remove(path.c_str());
    }
    print_message(
        "%s: %.2f %% of the default VDB's density outside the data's box (whole support: %.2f %%)\n", name,
        100 * share[0], 100 * share[1]);
    assert_true(share[0] <= 0.02);
    assert_true(share[1] > 0.05);  // the check can fail: the whole support does reach out
    egk_ensemble_release(ensemble);
    egk_context_release(context);
  }
}

// egk_export_options.progress: every call is phase EXPORT, fractions rise from 0 to 1, the vdb reports
// fractions between while it splats; a callback that cancels, before the exporter or during the splat,
// gives EGK_ERROR_CANCELLED and leaves the target as it was. A csv export reports 0 and 1 only.
struct ProgressLog {
  std::vector<double> fractions;
  bool wrong_phase = false;
  double cancel_above = 2.0;  // cancel at the first fraction above this
};

int log_progress(void* user, egk_phase phase, double fraction) {
  auto* log = static_cast<ProgressLog*>(user);
  log->wrong_phase |= phase != EGK_PHASE_EXPORT;
  log->fractions.push_back(fraction);
  return fraction > log->cancel_above ? 1 : 0;
}

void test_vdb_export_progress(void**) {
  const std::size_t count = 2000;
  std::vector<double> xyz(3 * count), values(count);
  unsigned long long seed = 11;
  for (double& v : xyz) {
    seed ^= seed >> 12, seed ^= seed << 25, seed ^= seed >> 27;
    v = double((seed * 2685821657736338717ULL) >> 11) / 9007199254740992.0;
  }
  for (std::size_t i = 0; i < count; ++i) values[i] = xyz[3 * i];
  egk_context context = nullptr;
  CHECK_OK(egk_context_create(&context));
  CHECK_OK(egk_context_set_points(context, &xyz[0], &xyz[1], &xyz[2], count, 24, EGK_ARRAY_BORROW));
  CHECK_OK(egk_context_set_values(context, values.data(), count, 0, EGK_ARRAY_BORROW));
  egk_ensemble ensemble = nullptr;
  CHECK_OK(egk_fit(context, nullptr, &ensemble));
  const std::string path = tmp_dir() + "/progress.vdb";
  std::remove(path.c_str());
  egk_export_options options;
  egk_export_options_default_v2(&options);
  options.threads = 2;
  ProgressLog log;
  options.progress = log_progress;
  options.progress_user_data = &log;
  CHECK_OK(egk_export_file(ensemble, path.c_str(), &options));
  print_message("vdb export: %zu progress calls\n", log.fractions.size());
  assert_false(log.wrong_phase);
  assert_true(log.fractions.size() >= 4);
  assert_true(log.fractions.front() == 0.0 && log.fractions.back() == 1.0);
  std::size_t between = 0;
  for (std::size_t k = 1; k < log.fractions.size(); ++k) {
    assert_true(log.fractions[k] >= log.fractions[k - 1]);
    between += log.fractions[k] > 0.05 && log.fractions[k] < 0.85;
  }
  assert_true(between >= 1);  // the splat's own reports
  struct stat before {};
  assert_int_equal(stat(path.c_str(), &before), 0);

  // Cancelled before the exporter, during the inside test (0.05-0.3) and during the splat (0.3-0.85).
  const double cancels[3][2] = {{-1.0, 0.0}, {0.06, 0.3}, {0.31, 0.85}};
  for (const auto& cancel : cancels) {
    ProgressLog cancelling;
    cancelling.cancel_above = cancel[0];
    options.progress_user_data = &cancelling;
    assert_int_equal(egk_export_file(ensemble, path.c_str(), &options), EGK_ERROR_CANCELLED);
    assert_true(std::strstr(egk_last_error_message(), "cancelled") != nullptr);
    assert_true(cancelling.fractions.back() > cancel[0] && cancelling.fractions.back() <= cancel[1]);
    struct stat after {};  // left as it was: a written file would be a new one renamed over it
    assert_int_equal(stat(path.c_str(), &after), 0);
    assert_true(after.st_ino == before.st_ino && after.st_size == before.st_size);
  }
  std::size_t leftovers = 0;  // no temporary file stays behind
  for (const auto& entry : std::filesystem::directory_iterator(tmp_dir()))
    leftovers += entry.path().filename().string().find(".egk-") == 0;
  assert_int_equal(leftovers, 0);

  ProgressLog csv;
  options.progress_user_data = &csv;
  CHECK_OK(egk_export_file(ensemble, (tmp_dir() + "/progress.csv").c_str(), &options));
  assert_true(csv.fractions == std::vector<double>({0.0, 1.0}));
  std::remove(path.c_str());
  egk_ensemble_release(ensemble);
  egk_context_release(context);
}

}  // namespace

int main() {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_vdb_round_trip),      cmocka_unit_test(test_vdb_merge),
      cmocka_unit_test(test_vdb_contract),        cmocka_unit_test(test_vdb_voxel_budget),
      cmocka_unit_test(test_vdb_export_progress), cmocka_unit_test(test_vdb_default_stays_in_the_data)};
  return cmocka_run_group_tests(tests, nullptr, nullptr);
}
