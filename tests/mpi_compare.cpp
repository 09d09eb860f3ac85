// Compares an MPI run of examples/mpi with the serial run (tests/mpi_check.sh):
//   mpi_compare SERIAL_DIR PARALLEL_DIR RANKS
// (1) every point's owned kernel (centre, value, axes, R) equals the serial kernel to 1e-9 relative, each
//     point owned by exactly one rank; (2) PARALLEL_DIR/merged.vdb (egk merge of the ranks' files) equals
//     SERIAL_DIR/whole.vdb: the same active voxels (but for ones within 1e-5 of the threshold) and weight,
//     value and density within 1e-6 relative (to the weight for the value sum, to max |f| for density).
#include <openvdb/openvdb.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "vdb_compare.hpp"

namespace {

using Kernels = std::map<long, std::vector<double>>;

bool read_kernels(const std::string& dir, int ranks, Kernels& kernels) {
  for (int r = 0; r < ranks; ++r) {
    std::ifstream in(dir + "/kernels_rank" + std::to_string(r) + ".txt");
    if (!in) return std::printf("cannot read %s/kernels_rank%d.txt\n", dir.c_str(), r), false;
    for (std::string line; std::getline(in, line);) {
      std::istringstream fields(line);
      long id = 0;
      fields >> id;
      std::vector<double> values;
      for (double v; fields >> v;) values.push_back(v);
      if (values.size() != 16)
        return std::printf("%s: a line with %zu numbers\n", dir.c_str(), values.size()), false;
      if (!kernels.emplace(id, values).second) return std::printf("point %ld owned twice\n", id), false;
    }
  }
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 4) return std::printf("usage: mpi_compare SERIAL_DIR PARALLEL_DIR RANKS\n"), 2;
  const std::string serial = argv[1], parallel = argv[2];
  const int ranks = std::atoi(argv[3]);
  Kernels reference, parts;
  if (!read_kernels(serial, 1, reference) || !read_kernels(parallel, ranks, parts)) return 1;
  int failures = 0;
  if (parts.size() != reference.size()) {
    std::printf("FAIL: %zu kernels from %d ranks, %zu serial\n", parts.size(), ranks, reference.size());
    ++failures;
  }
  double worst = 0.0;
  for (const auto& [id, values] : reference) {
    const auto found = parts.find(id);
    if (found == parts.end()) {
      std::printf("FAIL: point %ld has no kernel\n", id);
      ++failures;
      break;
    }
    for (std::size_t c = 0; c < values.size(); ++c)
      worst = std::max(worst, std::abs(found->second[c] - values[c]) / std::max(1.0, std::abs(values[c])));
  }
  std::printf("%d ranks: %zu owned kernels, largest relative difference to the serial kernels %.3g\n", ranks,
              parts.size(), worst);
  if (!(worst <= 1e-9)) ++failures;

  openvdb::initialize();
  const std::string whole = serial + "/whole.vdb", merged = parallel + "/merged.vdb";
  const double threshold = 1e-3;
  for (const char* name : {"weight", "value", "density"}) {
    const egk_test::GridDifference d = egk_test::compare_grids(whole, merged, name, threshold);
    std::printf(
        "merged vdb, %s: %zu voxels compared, %zu at the threshold, %zu only in one file, largest "
        "relative difference %.3g\n",
        name, d.compared, d.borderline, d.missing, d.largest);
    if (d.missing > 0 || d.compared < 1000 || !(d.largest <= 1e-6)) ++failures;
  }
  std::printf("%s\n", failures ? "FAIL" : "all equal");
  return failures ? 1 : 0;
}
