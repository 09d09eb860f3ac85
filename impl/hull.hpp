// Kernels kept inside the data's convex hull (compact kernels on the Delaunay topology).
#pragma once
#include <vector>

#include "triangulation.hpp"

namespace egk {

// The faces of exactly one of `tets` (without a repeated vertex), with that tetrahedron's fourth vertex.
struct BoundaryFace {
  std::array<Index, 3> vertices;  // sorted
  Index opposite;
};
std::vector<BoundaryFace> boundary_faces(const std::vector<Tet>& tets);

// The boundary faces' planes (for a Delaunay mesh: the convex hull's facets), the normal pointing away
// from the centroid of the mesh's vertices; needles (area below 1e-6 x the longest edge squared, whose
// computed normal is mostly rounding) are left out.
struct HullFacet {
  Vec3 normal;    // unit, outward
  double offset;  // normal . x on the facet's plane
  Vec3 lo, hi;    // the facet's bounding box
  Vec3 corner[3];
};
std::vector<HullFacet> boundary_facets(const std::vector<Vec3>& points, const std::vector<Tet>& tets,
                                       const std::vector<BoundaryFace>& faces);

// For each kernel k in `which` (centred on points[k]; DEGENERATE ones are left spheres): wherever its 0.25
// ellipsoid reaches more than margin[k] beyond a facet's plane (a facet the centre lies beyond by more than
// margin[k] is not a convex hull's and is passed over), the ellipsoid is scaled along that facet's normal (x
// -> x + (t - 1) (n.x) n about the centre) until it reaches exactly margin[k]; such kernels get
// kFlagFlattened. The facets considered are those whose triangle meets the ellipsoid's bounding box (found
// through a grid of at most 64^3 cells, which only speeds the search: the result does not depend on it, nor
// on which other kernels are flattened). Returns the number flattened.
std::size_t flatten_against_hull(std::vector<Kernel>& kernels, const std::vector<Index>& which,
                                 const std::vector<Vec3>& points, const std::vector<HullFacet>& facets,
                                 const std::vector<double>& margin, unsigned threads);

}  // namespace egk
