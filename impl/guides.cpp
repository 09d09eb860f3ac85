#include "guides.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "errors.hpp"
#include "geometry.hpp"

namespace egk {

Incidence build_incidence(std::size_t point_count, const std::vector<Tet>& tets) {
  if (tets.size() >= std::numeric_limits<std::uint32_t>::max())
    throw Error(ErrorCode::OutOfRange, "2^32 tetrahedra or more");
  Incidence incidence;
  incidence.start.assign(point_count + 1, 0);
  for (const Tet& t : tets)
    for (Index v : t) ++incidence.start[v + 1];
  for (std::size_t i = 0; i < point_count; ++i) incidence.start[i + 1] += incidence.start[i];
  incidence.tets.resize(incidence.start[point_count]);
  std::vector<Index> fill(incidence.start.begin(), incidence.start.end() - 1);
  for (std::size_t t = 0; t < tets.size(); ++t)
    for (Index v : tets[t]) incidence.tets[fill[v]++] = std::uint32_t(t);
  return incidence;
}

void gather_guides(Index point, const std::vector<Vec3>& points, const std::vector<Tet>& tets,
                   const Incidence& incidence, double far_factor, double reach, GuideSet& guides) {
  guides.offsets.clear();
  guides.weights.clear();
  guides.weight_sum = guides.max_radius = 0.0;
  guides.far_replaced = guides.pulled_in = 0;
  const Vec3& v = points[point];
  for (Index k = incidence.start[point]; k < incidence.start[point + 1]; ++k) {
    const Tet& tet = tets[incidence.tets[k]];
    Vec3 others[3];
    int n = 0;
    for (Index w : tet)
      if (w != point && n < 3) others[n++] = points[w];
    if (n < 3) continue;  // a repeated vertex: the tet is degenerate at this point
    const Vec3 a = others[0] - v, b = others[1] - v, c = others[2] - v;
    const double weight = solid_angle(a, b, c);
    if (!(weight > 1e-14)) continue;
    const double longest_edge = std::sqrt(std::max({a.squaredNorm(), b.squaredNorm(), c.squaredNorm()}));
    Vec3 guide;
    const bool has_center = tet_circumcenter(a, b, c, guide);
    if (!has_center || guide.norm() > far_factor * longest_edge) {
      if (!triangle_circumcenter(a, b, c, guide)) continue;
      ++guides.far_replaced;
    }
    const double distance = guide.norm();
    if (reach > 0.0 && distance > reach) {
      guide *= reach / distance;
      ++guides.pulled_in;
    }
    guides.offsets.push_back(guide);
    guides.weights.push_back(weight);
    guides.weight_sum += weight;
    guides.max_radius = std::max(guides.max_radius, guide.norm());
  }
}

}  // namespace egk
