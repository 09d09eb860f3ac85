// Step 1 of the data flow: tetrahedra over the input points (Delaunay or the caller's cells).
#pragma once
#include <array>
#include <cstddef>
#include <vector>

#include "types.hpp"

namespace egk {

using Tet = std::array<Index, 4>;

// Duplicate detection: representative[i] is the smallest index j with point j == point i (exactly).
struct UniquePoints {
  std::vector<Index> representative;
  std::size_t unique_count = 0;
};
UniquePoints find_unique_points(const std::vector<Vec3>& points);

// True if the representative points spread over enough of the parallel insertion's lock grid (50^3
// boxes over their bounding box; effectively >= 1000 of them) for its threads not to keep colliding.
bool parallel_delaunay_pays(const std::vector<Vec3>& points, const UniquePoints& unique);

// CGAL Delaunay_triangulation_3 (exact predicates) of the representative points; the tetrahedra refer
// to representative indices, each sorted, in sorted order (the triangulation is unique, so the list does
// not depend on the insertion order). Returns the dimension of the triangulation (< 3: the points are flat).
// threads > 1: CGAL's parallel insertion (Parallel_tag, TBB) on that many threads where it pays
// (parallel_delaunay_pays), else the sequential one; the same tetrahedra either way.
int delaunay_tetrahedra(const std::vector<Vec3>& points, const UniquePoints& unique, std::vector<Tet>& tets,
                        unsigned threads = 1);

// Structured grid nx*ny*nz (i fastest): each hexahedron split into 5 tetrahedra, the split alternating
// with the parity of i+j+k so that neighbouring cells share face diagonals (conforming mesh).
std::vector<Tet> structured_tetrahedra(std::size_t nx, std::size_t ny, std::size_t nz);

// Replace every index by its representative (twins of a duplicate point become one vertex).
void map_to_representatives(const UniquePoints& unique, std::vector<Tet>& tets);

}  // namespace egk
