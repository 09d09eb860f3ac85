#include "geometry.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <utility>

namespace egk {

double solid_angle(const Vec3& a, const Vec3& b, const Vec3& c) {
  const double la = a.norm(), lb = b.norm(), lc = c.norm();
  const double numerator = std::abs(a.dot(b.cross(c)));
  const double denominator = la * lb * lc + a.dot(b) * lc + a.dot(c) * lb + b.dot(c) * la;
  double half = std::atan2(numerator, denominator);  // in [0, pi)
  if (half < 0.0) half += M_PI;
  return 2.0 * half;
}

bool tet_circumcenter(const Vec3& a, const Vec3& b, const Vec3& c, Vec3& center) {
  const Vec3 bc = b.cross(c);
  const double det = a.dot(bc);
  const double scale = a.norm() * b.norm() * c.norm();
  if (!(std::abs(det) > 1e-12 * scale)) return false;
  center = (a.squaredNorm() * bc + b.squaredNorm() * c.cross(a) + c.squaredNorm() * a.cross(b)) / (2.0 * det);
  return true;
}

bool triangle_circumcenter(const Vec3& p, const Vec3& q, const Vec3& r, Vec3& center) {
  const Vec3 u = q - p, v = r - p;
  const Vec3 n = u.cross(v);
  const double n2 = n.squaredNorm();
  if (!(n2 > 1e-24 * u.squaredNorm() * v.squaredNorm())) return false;
  center = p + (u.squaredNorm() * v - v.squaredNorm() * u).cross(n) / (2.0 * n2);
  return true;
}

Mat3 rotation_exp(const Vec3& w) {
  const double angle = w.norm();
  if (angle < 1e-300) return Mat3::Identity();
  return Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
}

void sort_along_z_curve(const std::vector<Vec3>& points, std::vector<Index>& indices) {
  if (indices.empty()) return;
  Vec3 lo = points[indices[0]], hi = lo;
  for (Index i : indices) lo = lo.cwiseMin(points[i]), hi = hi.cwiseMax(points[i]);
  const Vec3 extent = hi - lo;
  constexpr int kBits = 21;  // 3 x 21 bits in one 64-bit key
  std::vector<std::pair<std::uint64_t, Index>> keyed(indices.size());
  for (std::size_t k = 0; k < indices.size(); ++k) {
    std::uint64_t cell[3];
    for (int a = 0; a < 3; ++a) {
      const double unit = extent[a] > 0.0 ? (points[indices[k]][a] - lo[a]) / extent[a] : 0.0;
      cell[a] = std::uint64_t(std::clamp(unit * double(1 << kBits), 0.0, double((1 << kBits) - 1)));
    }
    std::uint64_t key = 0;
    for (int bit = kBits - 1; bit >= 0; --bit)
      for (int a = 0; a < 3; ++a) key = (key << 1) | ((cell[a] >> bit) & 1u);
    keyed[k] = {key, indices[k]};
  }
  std::sort(keyed.begin(), keyed.end());
  for (std::size_t k = 0; k < indices.size(); ++k) indices[k] = keyed[k].second;
}

}  // namespace egk
