#include "geometry.hpp"

#include <Eigen/Geometry>
#include <cmath>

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

}  // namespace egk
