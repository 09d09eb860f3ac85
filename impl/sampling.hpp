// Held-out test points: points drawn uniformly by volume inside a fit's tetrahedra, with the
// piecewise-linear interpolation of the kernels' values there (the simple alternative a reconstruction
// is measured against). The points took no part in the fit: neither data points nor a grid.
#pragma once
#include <cstdint>
#include <vector>

#include "pipeline.hpp"

namespace egk {

struct CellSamples {
  std::vector<Vec3> points;
  std::vector<double> linear;  // barycentric interpolation of the kernels' values in the point's tetrahedron
  std::vector<std::size_t> tet;   // the tetrahedron each point was drawn from (index into result.tets)
  std::vector<Vec3> barycentric;  // its weights of vertices 1..3 there (vertex 0: 1 - their sum)
};

// `count` points, the same for the same seed on every platform (splitmix64): a tetrahedron is picked
// with probability proportional to its volume (flat ones, volume <= 1e-12 of its edge product, never),
// then a point uniform inside it (the unit cube folded onto the simplex, Rocchini & Cignoni 2000).
// Throws Error if the mesh has no tetrahedron with a volume.
CellSamples sample_cells(const FitResult& result, std::size_t count, std::uint64_t seed);

}  // namespace egk
