// Step 2 of the data flow: weighted guide points of each point (paper section 3.1).
#pragma once
#include <cstdint>
#include <vector>

#include "triangulation.hpp"

namespace egk {

// For each point, the tetrahedra incident to it (compressed rows).
struct Incidence {
  std::vector<Index> start;         // size points + 1
  std::vector<std::uint32_t> tets;  // tetrahedron indices (fewer than 2^32, build_incidence checks)
};
Incidence build_incidence(std::size_t point_count, const std::vector<Tet>& tets);

// Guide points of one point, relative to it, with solid-angle weights.
struct GuideSet {
  std::vector<Vec3> offsets;
  std::vector<double> weights;
  double weight_sum = 0.0;  // total solid angle: 4*pi when the tetrahedra surround the point
  double max_radius = 0.0;  // largest |offset|
  int far_replaced = 0;     // circumcenters replaced by the opposite face's circumcenter
  int pulled_in = 0;        // guides moved in to the reach
};

// Gathers the guide points of `point`: the circumcenter of each incident tetrahedron, weighted by the
// tetrahedron's solid angle at the point. A circumcenter farther than far_factor times the longest
// edge of the tetrahedron at the point (or that of a flat tetrahedron) is replaced by the circumcenter
// of the face opposite the point. Tetrahedra with no solid angle at the point (flat, or with a repeated
// vertex) give no guide. reach > 0: a guide farther than reach from the point is then moved in along
// its direction to that distance (the point cloud's neighbour-based bound, pipeline.cpp).
void gather_guides(Index point, const std::vector<Vec3>& points, const std::vector<Tet>& tets,
                   const Incidence& incidence, double far_factor, double reach, GuideSet& guides);

}  // namespace egk
