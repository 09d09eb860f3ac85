#include "sampling.hpp"

#include <algorithm>
#include <cmath>

#include "errors.hpp"

namespace egk {
namespace {

struct SplitMix64 {
  std::uint64_t state;
  double uniform() {  // [0, 1)
    std::uint64_t z = (state += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    z ^= z >> 31;
    return double(z >> 11) * 0x1.0p-53;
  }
};

// Barycentric weights of vertices 1..3 (vertex 0: 1 - their sum) of a point uniform in a tetrahedron.
Vec3 uniform_in_simplex(SplitMix64& random) {
  double s = random.uniform(), t = random.uniform(), u = random.uniform();
  if (s + t > 1.0) s = 1.0 - s, t = 1.0 - t;  // fold the cube onto the prism s + t <= 1
  if (t + u > 1.0) {                          // then the prism onto the simplex
    const double keep = u;
    u = 1.0 - s - t;
    t = 1.0 - keep;
  } else if (s + t + u > 1.0) {
    const double keep = u;
    u = s + t + u - 1.0;
    s = 1.0 - t - keep;
  }
  return Vec3(s, t, u);
}

}  // namespace

CellSamples sample_cells(const FitResult& result, std::size_t count, std::uint64_t seed) {
  const std::vector<Kernel>& kernels = result.kernels;
  const std::vector<Tet>& tets = result.tets;
  std::vector<double> cumulative(tets.size());
  double total = 0.0;
  for (std::size_t t = 0; t < tets.size(); ++t) {
    const Vec3& p0 = kernels[tets[t][0]].center;
    const Vec3 a = kernels[tets[t][1]].center - p0, b = kernels[tets[t][2]].center - p0,
               c = kernels[tets[t][3]].center - p0;
    const double volume = std::abs(a.dot(b.cross(c))) / 6.0;
    total += volume > 1e-12 * a.norm() * b.norm() * c.norm() ? volume : 0.0;
    cumulative[t] = total;
  }
  if (!(total > 0.0)) throw Error(ErrorCode::InvalidArgument, "the mesh has no tetrahedron with a volume");
  CellSamples samples;
  samples.points.reserve(count);
  samples.linear.reserve(count);
  samples.tet.reserve(count);
  samples.barycentric.reserve(count);
  SplitMix64 random{seed};
  for (std::size_t i = 0; i < count; ++i) {
    const double pick = random.uniform() * total;
    const auto found = std::upper_bound(cumulative.begin(), cumulative.end(), pick);
    const std::size_t tet = std::min(std::size_t(found - cumulative.begin()), tets.size() - 1);
    const Tet& corners = tets[tet];
    const Vec3 weights = uniform_in_simplex(random);
    const Kernel& k0 = kernels[corners[0]];
    Vec3 x = k0.center;
    double linear = k0.value;
    for (int j = 0; j < 3; ++j) {
      const Kernel& kj = kernels[corners[j + 1]];
      x += weights[j] * (kj.center - k0.center);
      linear += weights[j] * (kj.value - k0.value);
    }
    samples.points.push_back(x);
    samples.linear.push_back(linear);
    samples.tet.push_back(tet);
    samples.barycentric.push_back(weights);
  }
  return samples;
}

}  // namespace egk
