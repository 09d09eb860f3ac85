// Distances to the nearest neighbours of each point (a k-d tree): the neighbour-based length scale of a
// point cloud, which a far circumcenter cannot inflate.
#pragma once
#include <vector>

#include "types.hpp"

namespace egk {

// For each of `sites` (indices into points, distinct positions), the distance to its nearest and to
// its k-th nearest other site (k >= 1); with fewer than k other sites, the farthest one. Deterministic
// for any thread count.
struct NeighbourDistances {
  std::vector<double> nearest;  // per site, in the order of `sites`
  std::vector<double> kth;
};
NeighbourDistances neighbour_distances(const std::vector<Vec3>& points, const std::vector<Index>& sites,
                                       int k, unsigned threads);

}  // namespace egk
