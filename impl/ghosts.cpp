#include "ghosts.hpp"

#include <algorithm>
#include <array>
#include <cmath>

#include "hull.hpp"

namespace egk {

std::size_t add_mirror_ghosts(std::vector<Vec3>& points, std::vector<Tet>& tets) {
  return add_mirror_ghosts(points, tets, boundary_faces(tets));
}

std::size_t add_mirror_ghosts(std::vector<Vec3>& points, std::vector<Tet>& tets,
                              const std::vector<BoundaryFace>& faces) {
  std::size_t added = 0;
  for (const BoundaryFace& face : faces) {
    const Vec3 &a = points[face.vertices[0]], &b = points[face.vertices[1]], &c = points[face.vertices[2]];
    const Vec3 normal = (b - a).cross(c - a);
    const double area2 = normal.squaredNorm();
    const Vec3 o = points[face.opposite];
    if (area2 > 0.0 && std::isfinite(area2)) {
      const Vec3 unit = normal / std::sqrt(area2);
      const double height = (o - a).dot(unit);
      if (std::abs(height) > 1e-9 * std::sqrt(std::sqrt(area2))) {
        points.push_back(o - 2.0 * height * unit);
        tets.push_back({face.vertices[0], face.vertices[1], face.vertices[2], Index(points.size() - 1)});
        ++added;
      }
    }
  }
  return added;
}

}  // namespace egk
