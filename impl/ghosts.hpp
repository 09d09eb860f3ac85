// Ghost splats (the paper's future work, section 7): mirrored tetrahedra across the mesh boundary.
#pragma once
#include <vector>

#include "triangulation.hpp"

namespace egk {

// For every boundary face of `tets` (a face of exactly one tetrahedron) appends a ghost point, the
// mirror image of that tetrahedron's fourth vertex in the face's plane, and the mirrored tetrahedron
// (face + ghost). Ghosts only shape the guide points of boundary points: their circumcenters are the
// mirror images of the inner ones, so a boundary point's Voronoi cell is closed symmetrically instead
// of being left open (and its kernel inflated) on the outside. Returns the number of ghosts added.
std::size_t add_mirror_ghosts(std::vector<Vec3>& points, std::vector<Tet>& tets);
// The same with the boundary faces of `tets` already found (boundary_faces, hull.hpp).
struct BoundaryFace;
std::size_t add_mirror_ghosts(std::vector<Vec3>& points, std::vector<Tet>& tets,
                              const std::vector<BoundaryFace>& faces);

}  // namespace egk
