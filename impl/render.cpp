#include "render.hpp"

#include <algorithm>
#include <cmath>
#include <thread>

namespace egk {

Camera orbit_camera(const std::vector<Vec3>& points, double azimuth, double elevation, int width, int height,
                    double zoom) {
  Camera camera;
  camera.width = width;
  camera.height = height;
  Vec3 lo = points.empty() ? Vec3::Zero() : points[0], hi = lo;
  for (const Vec3& p : points) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  camera.target = 0.5 * (lo + hi);
  const double radius = std::max(0.5 * (hi - lo).norm(), 1e-300);
  const double az = azimuth * M_PI / 180.0, el = elevation * M_PI / 180.0;
  const Vec3 eye(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
  const Vec3 forward = -eye;
  Vec3 right = forward.cross(Vec3::UnitZ());
  if (right.norm() < 1e-9) right = forward.cross(Vec3::UnitY());
  right.normalize();
  const Vec3 up = right.cross(forward);
  camera.view.row(0) = right;
  camera.view.row(1) = up;
  camera.view.row(2) = forward;
  camera.pixel_size = 2.0 * radius / (double(std::min(width, height)) * zoom);
  return camera;
}

XrayImage render_xray(const std::vector<Kernel>& kernels, const std::vector<char>& skip, const Camera& camera,
                      double cutoff, unsigned threads) {
  XrayImage image;
  image.width = camera.width;
  image.height = camera.height;
  image.pixel_size = camera.pixel_size;
  const std::size_t pixels = std::size_t(camera.width) * std::size_t(camera.height);
  image.weight.assign(pixels, 0.0);
  image.value_sum.assign(pixels, 0.0);

  // Per kernel: screen position (in pixels), inverse screen covariance (in pixels^-2), peak, extents.
  struct Footprint {
    double x, y, i00, i01, i11, peak, value, half_x, half_y;
    bool used;
  };
  const double m2_max = 2.0 * std::log(1.0 / cutoff);
  const double inv_ln4x2 = 1.0 / (2.0 * std::log(4.0));
  std::vector<Footprint> prints(kernels.size());
  for (std::size_t k = 0; k < kernels.size(); ++k) {
    const Kernel& kernel = kernels[k];
    Footprint& f = prints[k];
    f.used = !(!skip.empty() && skip[k]) && kernel.amplitude != 0.0;
    if (!f.used) continue;
    const Mat3 covariance =
        kernel.rotation * (kernel.axes.cwiseAbs2() * inv_ln4x2).asDiagonal() * kernel.rotation.transpose();
    const Mat3 view_cov = camera.view * covariance * camera.view.transpose();
    const double s = 1.0 / camera.pixel_size;
    const double a00 = view_cov(0, 0) * s * s, a01 = view_cov(0, 1) * s * s, a11 = view_cov(1, 1) * s * s;
    const double det_a = a00 * a11 - a01 * a01;
    const Vec3 p = camera.view * (kernel.center - camera.target);
    f.x = 0.5 * camera.width + p[0] * s;
    f.y = 0.5 * camera.height - p[1] * s;  // rows grow downwards
    f.i00 = a11 / det_a;
    f.i01 = -a01 / det_a;
    f.i11 = a00 / det_a;
    // line integral: sqrt(2 pi det Sigma / det A_world) in world units
    const double det_a_world = view_cov(0, 0) * view_cov(1, 1) - view_cov(0, 1) * view_cov(0, 1);
    f.peak = kernel.amplitude * std::sqrt(2.0 * M_PI * view_cov.determinant() / det_a_world);
    f.value = kernel.value;
    f.half_x = std::sqrt(m2_max * a00);
    f.half_y = std::sqrt(m2_max * a11);
  }

  threads = std::max(1u, std::min<unsigned>(threads, unsigned(std::max(1, camera.height))));
  std::vector<std::thread> pool;
  for (unsigned t = 0; t < threads; ++t) {
    const int row_begin = int(std::size_t(camera.height) * t / threads);
    const int row_end = int(std::size_t(camera.height) * (t + 1) / threads);
    pool.emplace_back([&, row_begin, row_end] {
      for (const Footprint& f : prints) {
        if (!f.used) continue;
        const int y0 = std::max(row_begin, int(std::ceil(f.y - f.half_y - 0.5)));
        const int y1 = std::min(row_end - 1, int(std::floor(f.y + f.half_y - 0.5)));
        const int x0 = std::max(0, int(std::ceil(f.x - f.half_x - 0.5)));
        const int x1 = std::min(camera.width - 1, int(std::floor(f.x + f.half_x - 0.5)));
        for (int j = y0; j <= y1; ++j) {
          // screen y grows upwards while rows grow downwards: dy = -(row offset)
          const double dy = -((j + 0.5) - f.y);
          for (int i = x0; i <= x1; ++i) {
            const double dx = (i + 0.5) - f.x;
            const double m2 = f.i00 * dx * dx + 2.0 * f.i01 * dx * dy + f.i11 * dy * dy;
            if (m2 > m2_max) continue;
            const double g = f.peak * std::exp(-0.5 * m2);
            const std::size_t v = std::size_t(j) * std::size_t(camera.width) + std::size_t(i);
            image.weight[v] += g;
            image.value_sum[v] += g * f.value;
          }
        }
      }
    });
  }
  for (auto& thread : pool) thread.join();
  return image;
}

}  // namespace egk
