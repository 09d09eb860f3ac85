// Voxel-by-voxel comparison of two egk VDB files' grids (tests/test_vdb.cpp, tests/mpi_compare.cpp).
#pragma once
#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>
#include <string>

namespace egk_test {

inline openvdb::FloatGrid::Ptr read_grid(const std::string& path, const char* name) {
  openvdb::initialize();
  openvdb::io::File file(path);
  file.open();
  openvdb::FloatGrid::Ptr grid = openvdb::gridPtrCast<openvdb::FloatGrid>(file.readGrid(name));
  file.close();
  return grid;
}

struct GridDifference {
  std::size_t compared = 0;    // voxels active in both
  std::size_t borderline = 0;  // active in one only, with a weight within 1e-5 of the threshold
  std::size_t missing = 0;     // active in one only, not explained by the threshold
  double largest = 0.0;        // largest relative difference over the compared voxels
};

// Grid `name` of files a and b. Differences are relative to the voxel's scale: the weight for `weight`
// and for `value` (a sum of weight x f with |f| <= 1, whose parts may cancel), 1 (= max |f|) for
// `density`.
inline GridDifference compare_grids(const std::string& a_path, const std::string& b_path, const char* name,
                                    double threshold) {
  const auto a = read_grid(a_path, name), b = read_grid(b_path, name);
  const auto wa = read_grid(a_path, "weight"), wb = read_grid(b_path, "weight");
  auto a_access = a->getConstAccessor(), b_access = b->getConstAccessor();
  auto wa_access = wa->getConstAccessor(), wb_access = wb->getConstAccessor();
  GridDifference d;
  auto one_sided = [&](double weight) {
    (std::abs(weight - threshold) < 1e-5 * threshold + 1e-9 ? d.borderline : d.missing) += 1;
  };
  for (auto voxel = a->cbeginValueOn(); voxel; ++voxel) {
    if (!b_access.isValueOn(voxel.getCoord())) {
      one_sided(wa_access.getValue(voxel.getCoord()));
      continue;
    }
    const double x = *voxel, y = b_access.getValue(voxel.getCoord());
    const double scale = name[0] == 'd' ? 1.0 : wa_access.getValue(voxel.getCoord());
    d.largest = std::max(d.largest, std::abs(x - y) / std::max(std::abs(x), scale));
    ++d.compared;
  }
  for (auto voxel = b->cbeginValueOn(); voxel; ++voxel)
    if (!a_access.isValueOn(voxel.getCoord())) one_sided(wb_access.getValue(voxel.getCoord()));
  return d;
}

}  // namespace egk_test
