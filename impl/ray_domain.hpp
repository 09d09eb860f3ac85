// The data's domain along the pixels' rays: the boundary of a tetrahedral mesh, rasterized for a camera
// into per-pixel depth intervals inside the mesh (for the clipped X-ray, render.hpp).
#pragma once
#include <array>
#include <cstddef>
#include <memory>
#include <mutex>
#include <vector>

#include "render.hpp"
#include "triangulation.hpp"
#include "types.hpp"

namespace egk {

// The faces that belong to exactly one tetrahedron, each oriented outward ((b - a) x (c - a) points out
// of its tetrahedron). Flat tetrahedra (|det| <= 1e-12 times the product of the three edges from the first
// vertex, e.g. those of twin points) take no part; faces with a repeated index neither. In general each
// face is kept as often, and in the orientation, that the outward copies of it sum to (each tetrahedron
// oriented by the sign of its determinant): a face between two tetrahedra on its two sides cancels; one
// between two on the same side (a folded or overlapping mesh, as some cells of curvilinear grids) is
// kept twice, so that the faces' winding number at a point is the number of tetrahedra covering it.
struct Boundary {
  std::vector<Vec3> points;  // the mesh's points, as given
  std::vector<std::array<Index, 3>> faces;
};
Boundary mesh_boundary(const std::vector<Vec3>& points, const std::vector<Tet>& tets);
// The same over the kernels' centres (a fit's points, which its tetrahedra index).
Boundary mesh_boundary(const std::vector<Kernel>& kernels, const std::vector<Tet>& tets);

// The boundary of a mesh that does not change (an ensemble's kernels' centres and tetrahedra), made on
// first use and kept; safe to call from several threads.
class BoundaryCache {
 public:
  std::shared_ptr<const Boundary> get(const std::vector<Kernel>& kernels, const std::vector<Tet>& tets) {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (!boundary_) boundary_ = std::make_shared<const Boundary>(mesh_boundary(kernels, tets));
    return boundary_;
  }

 private:
  std::mutex mutex_;
  std::shared_ptr<const Boundary> boundary_;
};

// Per pixel, the sorted, disjoint intervals of view depth Z (render.hpp Camera: relative to the target
// for orthographic, to the eye for perspective) along the ray through the pixel centre that lie inside
// the boundary, in CSR form: pixel v = j * width + i has the intervals n in [offsets[v], offsets[v + 1]),
// interval n = [bounds[2 n], bounds[2 n + 1]].
//
// Every boundary face is projected to the image, its vertices snapped to 2^-20 pixel, and rasterized at
// the pixel centres with exact integer edge functions and a tie-break equal to moving the pixel centre by
// an infinitesimal (epsilon, epsilon^2) in (column, row): a centre on an edge or vertex shared by
// several faces is counted by exactly those faces whose interior the moved point is in, so a closed
// surface is crossed an even number of times (watertight), and a fold (silhouette) by both of its faces
// or neither. Each crossing's depth is the face's plane at the exact ray; it enters where the face faces
// the camera and leaves where it faces away. The inside is where the count of entries minus exits (over
// the crossings sorted by depth, entries first among equal depths) is positive — the union of the
// tetrahedra, also where they overlap; empty intervals are dropped and touching ones merged.
//
// Perspective: faces entirely behind the eye are ignored; if a face reaches the eye's plane (Z <= 0 at a
// vertex while another is in front), the rays start inside or beside the mesh in a way this does not
// resolve, and `available` is false (the X-ray is then not clipped). Vertices that project more than
// 2^30 pixels from the image centre are moved to that distance along their direction (only possible far
// off the image, with a perspective face close to the eye plane).
struct RayDomain {
  bool available = false;
  int width = 0, height = 0;
  LargeArray<std::size_t> offsets;  // width * height + 1
  LargeArray<double> bounds;        // 2 per interval
  std::size_t crossings = 0;        // boundary crossings found (before pairing)
};
// Throws Error (OutOfRange) where the crossings would not fit in memory.
RayDomain ray_domain(const Boundary& boundary, const Camera& camera, unsigned threads);

}  // namespace egk
