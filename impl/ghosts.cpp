#include "ghosts.hpp"

#include <algorithm>
#include <array>
#include <cmath>

namespace egk {

std::size_t add_mirror_ghosts(std::vector<Vec3>& points, std::vector<Tet>& tets) {
  struct Face {
    std::array<Index, 3> key;  // sorted vertex indices
    Index opposite;
  };
  std::vector<Face> faces;
  faces.reserve(4 * tets.size());
  for (const Tet& t : tets)
    for (int skip = 0; skip < 4; ++skip) {
      Face face{{}, t[skip]};
      int m = 0;
      for (int j = 0; j < 4; ++j)
        if (j != skip) face.key[m++] = t[j];
      std::sort(face.key.begin(), face.key.end());
      faces.push_back(face);
    }
  std::sort(faces.begin(), faces.end(), [](const Face& a, const Face& b) { return a.key < b.key; });
  std::size_t added = 0;
  for (std::size_t i = 0; i < faces.size();) {
    std::size_t j = i + 1;
    while (j < faces.size() && faces[j].key == faces[i].key) ++j;
    const Face& face = faces[i];
    const bool repeated_vertex = face.key[0] == face.key[1] || face.key[1] == face.key[2];
    if (j == i + 1 && !repeated_vertex) {
      const Vec3 &a = points[face.key[0]], &b = points[face.key[1]], &c = points[face.key[2]];
      const Vec3 normal = (b - a).cross(c - a);
      const double area2 = normal.squaredNorm();
      const Vec3 o = points[face.opposite];
      if (area2 > 0.0 && std::isfinite(area2)) {
        const Vec3 unit = normal / std::sqrt(area2);
        const double height = (o - a).dot(unit);
        if (std::abs(height) > 1e-9 * std::sqrt(std::sqrt(area2))) {
          points.push_back(o - 2.0 * height * unit);
          tets.push_back({face.key[0], face.key[1], face.key[2], Index(points.size() - 1)});
          ++added;
        }
      }
    }
    i = j;
  }
  return added;
}

}  // namespace egk
