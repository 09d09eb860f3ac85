#include "render.hpp"

#include "errors.hpp"
#include "parallel.hpp"
#include "ray_domain.hpp"
#include "reconstruct.hpp"
#include "settings.hpp"
#include "transfer.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <memory>
#include <thread>

namespace egk {
namespace {

// Rows are dealt to the workers in stripes of 4, so that kernels crowded in one part of the image keep
// every worker busy; each pixel still belongs to one worker (deterministic sums).
bool owns_row(int row, unsigned worker, unsigned workers) {
  return unsigned(row / 4) % workers == worker;
}

}  // namespace

Camera orbit_camera(const std::vector<Vec3>& points, double azimuth, double elevation, int width, int height,
                    double zoom, double fov) {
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
  if (fov > 0.0) {
    const double half = 0.5 * fov * M_PI / 180.0;
    const double distance = radius / std::sin(half) / zoom;
    camera.perspective = true;
    camera.eye = camera.target + distance * eye;
    camera.focal = 0.5 * double(std::min(width, height)) / std::tan(half);
    camera.pixel_size = distance / camera.focal;
  }
  return camera;
}

Projected project(const Kernel& kernel, const Camera& camera, double m2_max) {
  Projected p;
  const double inv_ln4x2 = 1.0 / (2.0 * std::log(4.0));
  const Mat3 covariance =
      kernel.rotation * (kernel.axes.cwiseAbs2() * inv_ln4x2).asDiagonal() * kernel.rotation.transpose();
  const Vec3 origin = camera.perspective ? camera.eye : camera.target;
  const Vec3 c = camera.view * (kernel.center - origin);
  Mat3 jacobian = Mat3::Zero();  // d(column, row, Z) / d(X, Y, Z)
  double obliquity = 1.0;
  if (camera.perspective) {
    if (!(c[2] > 1e-9 * camera.focal * camera.pixel_size)) return p;  // behind or at the eye
    const double f = camera.focal / c[2];
    p.column = 0.5 * camera.width + f * c[0];
    p.row = 0.5 * camera.height - f * c[1];
    jacobian << f, 0, -f * c[0] / c[2], 0, -f, f * c[1] / c[2], 0, 0, 1;
    obliquity = c.norm() / c[2];
  } else {
    const double s = 1.0 / camera.pixel_size;
    p.column = 0.5 * camera.width + s * c[0];
    p.row = 0.5 * camera.height - s * c[1];
    jacobian << s, 0, 0, 0, -s, 0, 0, 0, 1;
  }
  const Mat3 ray = jacobian * camera.view * covariance * camera.view.transpose() * jacobian.transpose();
  const Eigen::Matrix2d a = ray.topLeftCorner<2, 2>();
  const Eigen::Vector2d b = ray.topRightCorner<2, 1>();
  const double det_a = a.determinant();
  if (!(det_a > 0.0)) return p;
  const Eigen::Matrix2d a_inv = a.inverse();
  p.i00 = a_inv(0, 0), p.i01 = a_inv(0, 1), p.i11 = a_inv(1, 1);
  p.column_step = std::exp(-p.i00);
  p.inverse_i00 = 1.0 / p.i00;
  p.peak = kernel.amplitude * obliquity * std::sqrt(2.0 * M_PI * ray.determinant() / det_a);
  p.half_column = std::sqrt(m2_max * a(0, 0));
  p.half_row = std::sqrt(m2_max * a(1, 1));
  const Eigen::Vector2d drift = a_inv * b;  // d mu / d(column, row)
  p.depth = c[2];
  p.depth_sigma = std::sqrt(std::max(ray(2, 2) - b.dot(drift), 1e-300));
  p.drift_column = drift[0];
  p.drift_row = drift[1];
  const double extent = std::sqrt(m2_max * ray(2, 2));
  p.depth_lo = p.depth - extent;
  p.depth_hi = p.depth + extent;
  // The first-order term c + grad . (x - center) = c + h . dq in ray space, x - center = V^T J^-1 dq
  // (the footprint's affine map), so h = J^-T V grad; at the conditional mean dq = (dc, dr, drift . (dc,
  // dr)).
  p.value = kernel.coefficient;
  if (!kernel.gradient.isZero(0.0)) {
    // J^-1: orthographic diag(1/s, -1/s, 1); perspective [[1/f, 0, X/Z], [0, -1/f, Y/Z], [0, 0, 1]].
    Mat3 inverse = Mat3::Identity();
    inverse(0, 0) = 1.0 / jacobian(0, 0);
    inverse(1, 1) = 1.0 / jacobian(1, 1);
    if (camera.perspective) inverse(0, 2) = c[0] / c[2], inverse(1, 2) = c[1] / c[2];
    const Vec3 h = inverse.transpose() * (camera.view * kernel.gradient);
    p.slope_column = h[0] + h[2] * drift[0];
    p.slope_row = h[1] + h[2] * drift[1];
    p.slope_depth = h[2];
  }
  p.used = kernel.amplitude != 0.0 && std::isfinite(p.peak) && std::isfinite(p.value) &&
           std::isfinite(p.slope_column) && std::isfinite(p.slope_row) && std::isfinite(p.slope_depth);
  return p;
}

namespace {

// The pixels whose centres a footprint's box (column +- half_column, row +- half_row) covers, clipped to
// the image: columns [x0, x1], rows [y0, y1] (empty when x0 > x1 or y0 > y1).
struct PixelBox {
  int x0, x1, y0, y1;
};
PixelBox pixel_box(const Projected& f, const Camera& camera) {
  return {std::max(0, int(std::ceil(f.column - f.half_column - 0.5))),
          std::min(camera.width - 1, int(std::floor(f.column + f.half_column - 0.5))),
          std::max(0, int(std::ceil(f.row - f.half_row - 0.5))),
          std::min(camera.height - 1, int(std::floor(f.row + f.half_row - 0.5)))};
}

// One row of a footprint: the columns [first, last] where m2 <= m2_max (the roots of m2, quadratic in
// the column offset), and amp-weighted peak exp(-m2/2) along them. Because m2 is quadratic, the value
// follows a recurrence, g(i+1) = g(i) ratio(i), ratio(i+1) = ratio(i) exp(-i00): two multiplications per
// pixel instead of an exp. Footprints narrower than a pixel (i00 > 50) could overflow the ratio and are
// evaluated directly.
class FootprintRow {
 public:
  FootprintRow(const Projected& f, double dr, int x0, int x1, double m2_max) : f_(f), dr_(dr) {
    const double half_b = f.i01 * dr, c = f.i11 * dr * dr - m2_max;  // i00 dc^2 + 2 half_b dc + c <= 0
    const double discriminant = half_b * half_b - f.i00 * c;
    if (!(discriminant >= 0.0)) return;
    const double root = std::sqrt(discriminant);
    first = std::max(x0, int(std::ceil((-half_b - root) * f.inverse_i00 + f.column - 0.5)));
    last = std::min(x1, int(std::floor((-half_b + root) * f.inverse_i00 + f.column - 0.5)));
    column_ = first;
    direct_ = f.i00 > 50.0;
    const double dc0 = (first + 0.5) - f.column;
    g_ = direct_ ? 0.0 : f.peak * std::exp(-0.5 * m2(dc0));
    ratio_ = std::exp(-0.5 * (2.0 * f.i00 * dc0 + f.i00 + 2.0 * f.i01 * dr));
    step_ = f.column_step;
  }
  int first = 0, last = -1;

  // The footprint at the current column (starting at first); next() moves one column right.
  double value() const { return direct_ ? f_.peak * std::exp(-0.5 * m2((column_ + 0.5) - f_.column)) : g_; }
  void next() {
    ++column_;
    g_ *= ratio_;
    ratio_ *= step_;
  }

 private:
  double m2(double dc) const { return f_.i00 * dc * dc + 2.0 * f_.i01 * dc * dr_ + f_.i11 * dr_ * dr_; }
  const Projected& f_;
  double dr_;
  int column_ = 0;
  bool direct_ = false;
  double g_ = 0.0, ratio_ = 1.0, step_ = 1.0;
};

}  // namespace

namespace {

double normal_cdf(double x) {
  return 0.5 * std::erfc(-x / std::sqrt(2.0));
}

// The standard normal CDF from a table: cubic Hermite interpolation of Phi and its derivative phi on
// [-9, 9] in steps of 1/128 (error below 2e-11, against ~25 ns for erfc), each step's cubic stored in the
// power basis of its offset u in [0, 1) (one 32-byte read, Horner's rule). Outside, 0 or 1
// (Phi(-9) = 1e-19). with_pdf() also gives phi as the derivative of the same cubic (error below 1e-8).
class NormalCdfTable {
 public:
  NormalCdfTable() {
    const auto pdf = [](double x) { return std::exp(-0.5 * x * x) / std::sqrt(2.0 * M_PI) / kPerUnit; };
    for (int k = 0; k < kSteps; ++k) {
      const double x0 = -kRange + k / kPerUnit, x1 = -kRange + (k + 1) / kPerUnit;
      const double c0 = normal_cdf(x0), p0 = pdf(x0), c1 = normal_cdf(x1), p1 = pdf(x1);  // p per step
      cubic_[k] = {c0, p0, 3.0 * (c1 - c0) - 2.0 * p0 - p1, 2.0 * (c0 - c1) + p0 + p1};
    }
  }
  double operator()(double x) const {
    const double t = (x + kRange) * kPerUnit;
    if (!(t > 0.0)) return 0.0;
    if (!(t < kSteps)) return 1.0;
    const int k = int(t);
    const double u = t - k;
    const std::array<double, 4>& c = cubic_[k];
    return c[0] + u * (c[1] + u * (c[2] + u * c[3]));
  }
  // Phi(x) (the same number as operator()) and phi(x).
  double with_pdf(double x, double& pdf) const {
    const double t = (x + kRange) * kPerUnit;
    pdf = 0.0;
    if (!(t > 0.0)) return 0.0;
    if (!(t < kSteps)) return 1.0;
    const int k = int(t);
    const double u = t - k;
    const std::array<double, 4>& c = cubic_[k];
    pdf = kPerUnit * (c[1] + u * (2.0 * c[2] + u * (3.0 * c[3])));
    return c[0] + u * (c[1] + u * (c[2] + u * c[3]));
  }

 private:
  static constexpr double kRange = 9.0, kPerUnit = 128.0;
  static constexpr int kSteps = int(2 * kRange * kPerUnit);
  alignas(32) std::array<double, 4> cubic_[kSteps];
};

}  // namespace

namespace {

// An X-ray image of the camera's size, its channels 0 (the length channel too with with_length).
XrayImage empty_xray(const Camera& camera, bool with_length = false) {
  XrayImage image;
  image.width = camera.width;
  image.height = camera.height;
  image.pixel_size = camera.pixel_size;
  const std::size_t pixels = std::size_t(camera.width) * std::size_t(camera.height);
  // Fresh memory costs its page faults and the system's zeroing (about 1 ms per MB on the benchmarks'
  // virtual machine): the channels are made at once on threads of their own.
  LargeArray<double>* channels[3] = {&image.weight, &image.value_sum, &image.length};
  parallel_for(
      with_length ? 3 : 2, 2, 1,
      [&](std::size_t begin, std::size_t end) {
        for (std::size_t c = begin; c < end; ++c) channels[c]->assign(pixels, 0.0);
      },
      nullptr);
  return image;
}

// Every kernel in ray space (skipped ones unused), in `threads` contiguous parts at once.
LargeArray<Projected> project_all(const std::vector<Kernel>& kernels, const std::vector<char>& skip,
                                  const Camera& camera, double m2_max, unsigned threads) {
  LargeArray<Projected> prints(kernels.size());
  const auto project_part = [&](std::size_t begin, std::size_t end) {
    for (std::size_t k = begin; k < end; ++k)
      if (skip.empty() || !skip[k]) prints[k] = project(kernels[k], camera, m2_max);
  };
  constexpr std::size_t kPart = 4096;  // fewer kernels than this are not worth a thread
  const std::size_t parts = std::max<std::size_t>(1, std::min<std::size_t>(threads, kernels.size() / kPart));
  for_each_worker(unsigned(parts), [&](unsigned t) {
    project_part(kernels.size() * t / parts, kernels.size() * (t + 1) / parts);
  });
  return prints;
}

// The clipped X-ray's value channel is the reconstruction contract's field integrated along the ray
// inside the mesh. Splatted kernels give, per pixel, the integrals W = int sum_k w_k and V = int sum_k
// w_k t_k (t_k the kernel's first-order term); their ratio is a weighted mean of the terms, and V itself
// is the field's integral only where the weights sum to 1. They do not exactly (eq. 10 S of a few %), and
// the deviation along a ray does not average out against the field's own variation. So every kernel-pixel
// pair adds its W and V to the two depth nodes around its conditional mean depth mu(p) (tent weights,
// which keep its first moment in depth), the nodes at the centres of kDepthBins equal bins over the
// domain's depth range, and per pixel the nodes' means V / W, joined linearly, are integrated over the
// inside intervals (BandBins). Measured on Combustion's wave field against the analytic X-ray
// (examples/bench/xray_reference.cpp, docs/rendering.md): 53 dB unnormalised, 68.4 / 70.6 dB with 16 / 32
// nodes, linear tetrahedra 69 dB.
constexpr int kDepthBins = 32;

struct DepthBins {
  double origin = 0.0, thickness = 1.0, inverse = 1.0;
  int count = 1;
  int of(double t) const {
    const double x = (t - origin) * inverse;
    if (!(x > 0.0)) return 0;
    return x < double(count - 1) ? int(x) : count - 1;
  }
};

DepthBins depth_bins(const RayDomain& domain) {
  DepthBins bins;
  double lo = HUGE_VAL, hi = -HUGE_VAL;
  for (std::size_t n = 0; 2 * n < domain.bounds.size(); ++n)
    lo = std::min(lo, domain.bounds[2 * n]), hi = std::max(hi, domain.bounds[2 * n + 1]);
  if (!(hi > lo)) return bins;
  bins.count = kDepthBins;
  bins.origin = lo;
  bins.thickness = (hi - lo) / kDepthBins;
  bins.inverse = 1.0 / bins.thickness;
  return bins;
}

// A band of rows' depth nodes, one at each bin's centre: a pixel's nodes are those of its inside hull's
// bins, [first, last], and each gathers (W, V) of the pixel's pairs near it with linear (tent) weights.
// Stored node-major (node k of the band's pixel p at k * pixels + p), so that the pixels of a footprint's
// row, which mostly share their nodes, are next to each other; one row of nodes more stays empty (a pair
// at the last node needs no test). A worker keeps one for all its bands: what finish() reads it zeroes.
class BandBins {
 public:
  BandBins(const DepthBins& bins, const RayDomain& domain, const Camera& camera, int band_rows)
      : bins_(bins),
        domain_(domain),
        camera_(camera),
        width_(camera.width),
        pixels_(std::size_t(band_rows) * std::size_t(camera.width)) {
    cells_.resize(pixels_);
    sums_.assign(std::size_t(bins.count + 2) * pixels_, {0.0, 0.0});
  }

  // Starts the band of rows [j0, j1] (at most band_rows).
  void start(int j0, int j1) {
    j0_ = j0;
    rows_ = j1 - j0 + 1;
    const std::size_t base = std::size_t(j0) * std::size_t(width_);
    for (std::size_t p = 0; p < std::size_t(rows_) * std::size_t(width_); ++p) {
      const std::size_t a = domain_.offsets[base + p], b = domain_.offsets[base + p + 1];
      Cell& cell = cells_[p];
      cell.first = 0.0, cell.last = -1.0;
      if (b > a) {
        cell.first = bins_.of(domain_.bounds[2 * a]);
        cell.last = bins_.of(domain_.bounds[2 * b - 1]);
      }
    }
  }

  // Pair (pixel i of row j, conditional mean depth mu) adds weight g and value gv, split between the two
  // nodes around mu in proportion to its distance from them. Node k is stored in row k + 1, so that a
  // pair whose chord lies inside the pixel's intervals (`inside`: mu within its hull, so between its
  // nodes first - 1 and last + 1) needs only the image's bounds; finish() gives what nodes first - 1 and
  // last + 1 hold to nodes first and last, which is clamping mu to them. Other pairs are clamped here.
  template <bool inside>
  void add(int j, int i, double mu, double g, double gv) {
    const std::size_t p = std::size_t(j - j0_) * std::size_t(width_) + std::size_t(i);
    double x = (mu - bins_.origin) * bins_.inverse + 0.5;  // node k at row k + 1
    if (inside) {
      const double last_row = double(bins_.count);  // x < last_row keeps row r + 1 within the padding
      x = x > 0.0 ? (x < last_row ? x : last_row) : 0.0;
    } else {
      const Cell& cell = cells_[p];
      if (!(cell.last >= cell.first)) return;  // no inside interval (its pairs are skipped before this)
      x = x > cell.first + 1.0 ? (x < cell.last + 1.0 ? x : cell.last + 1.0) : cell.first + 1.0;
    }
    const std::size_t r = std::size_t(x);
    const double u = x - double(r);
    std::array<double, 2>& s0 = sums_[r * pixels_ + p];
    std::array<double, 2>& s1 = sums_[(r + 1) * pixels_ + p];
    s0[0] += g - u * g;
    s0[1] += gv - u * gv;
    s1[0] += u * g;
    s1[1] += u * gv;
  }

  // The pairs of pixels first..last of row j whose chords all lie inside (add<true> for each), along a
  // footprint's row: weights from `row` (advanced), terms from `term` and depths from `mu`, which advance
  // by d_term and d_mu per pixel. The node row r stays the same over stretches of pixels, so it is found
  // once per stretch (r = 0 takes every mu before the first node, r = count - 1 every one after the
  // last, the split u clamped to [0, 1] there: the same sums as add<true>'s clamp).
  void add_inside_run(int j, int first, int last, FootprintRow& row, double& term, double d_term, double& mu,
                      double d_mu) {
    const std::size_t p0 = std::size_t(j - j0_) * std::size_t(width_);
    const std::size_t top = std::size_t(bins_.count - 1);
    double x = (mu - bins_.origin) * bins_.inverse + 0.5;  // node k at row k + 1
    const double d_x = d_mu * bins_.inverse;
    for (int i = first; i <= last;) {
      const std::size_t r = std::size_t(x > 0.0 ? std::min(x, double(top)) : 0.0);  // NaN: 0
      const double lo = r == 0 ? -HUGE_VAL : double(r), hi = r == top ? HUGE_VAL : double(r + 1);
      std::array<double, 2>* s0 = &sums_[r * pixels_ + p0];
      std::array<double, 2>* s1 = s0 + pixels_;
      do {
        double u = x - double(r);
        u = u > 0.0 ? (u < 1.0 ? u : 1.0) : 0.0;  // NaN: 0, as add<true>
        const double g = row.value(), gv = g * term;
        s0[i][0] += g - u * g;
        s0[i][1] += gv - u * gv;
        s1[i][0] += u * g;
        s1[i][1] += u * gv;
        ++i, row.next(), term += d_term, mu += d_mu, x += d_x;
      } while (i <= last && x >= lo && x < hi);
    }
  }

  // The band's pixels: the weight channel (the nodes' W), the value channel, the inside lengths. The
  // value integrates over the pixel's inside intervals the nodes' means V / W (clamped to [lo, hi];
  // nodes without weight left out) joined linearly, constant before the first and after the last.
  void finish(double lo, double hi, double* weight, double* value_sum, double* length) {
    const std::size_t base = std::size_t(j0_) * std::size_t(width_);
    std::array<double, kDepthBins> depth{}, mean{};
    for (std::size_t p = 0; p < std::size_t(rows_) * std::size_t(width_); ++p) {
      const Cell& cell = cells_[p];
      if (cell.last < cell.first) continue;
      std::size_t nodes = 0;
      double w = 0.0;
      const int first = int(cell.first), last = int(cell.last);
      const auto row = [&](int k) -> std::array<double, 2>& {
        return sums_[std::size_t(k + 1) * pixels_ + p];
      };
      for (int k : {first - 1, last + 1}) {  // clamped to the end nodes
        std::array<double, 2>& beyond = row(k);
        std::array<double, 2>& end = row(k < first ? first : last);
        end[0] += beyond[0], end[1] += beyond[1];
        beyond = {0.0, 0.0};
      }
      for (int k = first; k <= last; ++k) {
        std::array<double, 2>& s = row(k);
        w += s[0];
        if (s[0] > 0.0) {
          depth[nodes] = bins_.origin + (double(k) + 0.5) * bins_.thickness;
          mean[nodes++] = std::clamp(s[1] / s[0], lo, hi);
        }
        s = {0.0, 0.0};
      }
      double value = 0.0, total = 0.0;
      for (std::size_t n = domain_.offsets[base + p]; n < domain_.offsets[base + p + 1]; ++n) {
        const double t0 = domain_.bounds[2 * n], t1 = domain_.bounds[2 * n + 1];
        total += t1 - t0;
        if (nodes > 0) value += integral(depth.data(), mean.data(), nodes, t0, t1);
      }
      // Depth to length along the ray: the obliquity |x - eye| / Z (perspective; 1 orthographic).
      double obliquity = 1.0;
      if (camera_.perspective) {
        const double dc = (double(p % std::size_t(width_)) + 0.5 - 0.5 * camera_.width) / camera_.focal;
        const double dr =
            (double(j0_) + double(p / std::size_t(width_)) + 0.5 - 0.5 * camera_.height) / camera_.focal;
        obliquity = std::sqrt(1.0 + dc * dc + dr * dr);
      }
      weight[base + p] = w;
      value_sum[base + p] = value * obliquity;
      length[base + p] = total * obliquity;
    }
  }

 private:
  // The integral over [t0, t1] of the piecewise-linear function through (depth[k], mean[k]), constant
  // before the first node and after the last.
  static double integral(const double* depth, const double* mean, std::size_t nodes, double t0, double t1) {
    double sum = 0.0;
    if (t0 < depth[0]) sum += mean[0] * (std::min(t1, depth[0]) - t0);
    if (t1 > depth[nodes - 1]) sum += mean[nodes - 1] * (t1 - std::max(t0, depth[nodes - 1]));
    for (std::size_t k = 0; k + 1 < nodes; ++k) {
      const double z0 = std::max(t0, depth[k]), z1 = std::min(t1, depth[k + 1]);
      if (!(z1 > z0)) continue;
      const double slope = (mean[k + 1] - mean[k]) / (depth[k + 1] - depth[k]);
      sum += (z1 - z0) * (mean[k] + slope * (0.5 * (z0 + z1) - depth[k]));
    }
    return sum;
  }

  struct Cell {
    double first = 0.0, last = -1.0;  // its first and last node (last < first: none)
  };
  const DepthBins& bins_;
  const RayDomain& domain_;
  const Camera& camera_;
  int width_, j0_ = 0, rows_ = 0;
  std::size_t pixels_;  // the most a band has
  std::vector<Cell> cells_;
  LargeArray<std::array<double, 2>> sums_;
};

// The X-ray inside the domain. Along pixel p's ray kernel k's weight is F(p) times the normal density of
// depth around mu(p) = depth + drift . offset with deviation s = depth_sigma; over an inside interval
// [t0, t1], with a = (t0 - mu) / s, b = (t1 - mu) / s, it adds (render_composite's slab integrals)
//   W = F [Phi(b) - Phi(a)],  V = W t(p) + F slope_depth s [phi(a) - phi(b)],
// t(p) the kernel's term at mu. In depth the kernel ends where its truncation ellipsoid does, m2(p) +
// ((z - mu) / s)^2 <= m2_max (the footprint's own cutoff): where the ray's chord through it lies in one
// interval the kernel adds F and F t(p) as unclipped (the row recurrence, no CDF), where it meets no
// interval nothing, and only where an interval's end falls within it are the CDF (and, with a depth
// slope, the density) looked up, an end beyond the chord counting as infinite. What that leaves out is
// below cutoff times the kernel's peak, as the footprint's truncation. The tests run at the chord's
// widest, mu -/+ sqrt(m2_max) s, first (per kernel over tiles, per run of a row over a tile, per pixel
// over its interval), and narrow it to the pixel's chord only where an interval's end is within that.
// The weight channel sums W; the value channel normalises V in depth bins (kDepthBins). Workers take
// bands of 8 rows (one row of tiles) in turn; each band's kernels are visited in index order.
XrayImage render_xray_clipped(const std::vector<Kernel>& kernels, const std::vector<char>& skip,
                              const Camera& camera, double cutoff, unsigned threads,
                              const RayDomain& domain) {
  XrayImage image = empty_xray(camera, true);
  const std::size_t pixels = image.weight.size();
  if (domain.offsets.size() != pixels + 1 || domain.bounds.size() != 2 * domain.offsets[pixels])
    throw Error(ErrorCode::InvalidArgument, "render: the ray domain's arrays do not match its size");

  const double m2_max = 2.0 * std::log(1.0 / cutoff);
  const double reach = std::sqrt(m2_max);
  const LargeArray<Projected> prints = project_all(kernels, skip, camera, m2_max, threads);
  double clamp_lo = -HUGE_VAL, clamp_hi = HUGE_VAL;
  clamp_band(kernels, clamp_lo, clamp_hi);
  const DepthBins bins = depth_bins(domain);
  static const NormalCdfTable cdf;
  const std::size_t* offsets = domain.offsets.data();
  const double* bounds = domain.bounds.data();
  // Tiles of 8 x 8 pixels: whether every pixel has exactly one interval, the latest entry and the earliest
  // exit among those (one interval per pixel), and the earliest and latest bound of any interval. A
  // kernel whose depth reach over its footprint's part in a band lies inside every pixel's interval of
  // the band's tiles its box meets is splatted as unclipped; one whose reach meets no interval there is
  // skipped (the same sums as the per-pixel tests would give).
  constexpr int kTile = 8;
  const int tiles_x = (camera.width + kTile - 1) / kTile, tiles_y = (camera.height + kTile - 1) / kTile;
  struct Tile {
    bool single = true;
    double latest_entry = -HUGE_VAL, earliest_exit = HUGE_VAL, first = HUGE_VAL, last = -HUGE_VAL;
  };
  // Per pixel the hull of its intervals (first entry, last exit; empty: +inf, -inf) next to each other, and
  // whether it has more than one: most pixel tests read only the hull. With the tiles of the band and the
  // same bounds over each of its rows' runs of 8 pixels (one 8-column tile's row), made per band into a
  // worker's own buffers (the image-sized arrays they replace cost more in page faults than in work).
  struct Hull {
    double bound[2] = {HUGE_VAL, -HUGE_VAL};  // entry, exit
  };
  struct BandDomain {
    std::vector<Tile> tiles, runs;  // tiles_x; kTile * tiles_x (row j - j0 at (j - j0) * tiles_x)
    std::vector<Hull> hulls;        // kTile * width, as the runs
    std::vector<unsigned char> several;
  };
  const auto prepare_band = [&](int j0, int j1, BandDomain& b) {
    b.tiles.assign(std::size_t(tiles_x), Tile());
    b.runs.assign(std::size_t(kTile) * std::size_t(tiles_x), Tile());
    b.hulls.assign(std::size_t(kTile) * std::size_t(camera.width), Hull());
    b.several.assign(b.hulls.size(), 0);
    for (int j = j0; j <= j1; ++j)
      for (int i = 0; i < camera.width; ++i) {
        const std::size_t v = std::size_t(j) * std::size_t(camera.width) + std::size_t(i);
        const std::size_t local = std::size_t(j - j0) * std::size_t(camera.width) + std::size_t(i);
        const std::size_t count = offsets[v + 1] - offsets[v];
        if (count > 0) b.hulls[local] = {{bounds[2 * offsets[v]], bounds[2 * offsets[v + 1] - 1]}};
        b.several[local] = count > 1;
        for (Tile* tile : {&b.tiles[std::size_t(i / kTile)],
                           &b.runs[std::size_t(j - j0) * std::size_t(tiles_x) + std::size_t(i / kTile)]}) {
          if (count != 1) {
            tile->single = false;
          } else {
            tile->latest_entry = std::max(tile->latest_entry, bounds[2 * offsets[v]]);
            tile->earliest_exit = std::min(tile->earliest_exit, bounds[2 * offsets[v] + 1]);
          }
          if (count > 0) {
            tile->first = std::min(tile->first, bounds[2 * offsets[v]]);
            tile->last = std::max(tile->last, bounds[2 * offsets[v + 1] - 1]);
          }
        }
      }
  };
  threads = std::max(1u, std::min<unsigned>(threads, unsigned(std::max(1, tiles_y))));

  // The kernels whose pixel box meets each band (a row of tiles), in index order.
  std::vector<std::size_t> band_start(std::size_t(tiles_y) + 1, 0), band_kernels;
  for (const Projected& f : prints) {
    if (!f.used) continue;
    const PixelBox box = pixel_box(f, camera);
    if (box.x0 > box.x1 || box.y0 > box.y1) continue;
    for (int b = box.y0 / kTile; b <= box.y1 / kTile; ++b) ++band_start[std::size_t(b) + 1];
  }
  for (int b = 0; b < tiles_y; ++b) band_start[std::size_t(b) + 1] += band_start[std::size_t(b)];
  band_kernels.resize(band_start.back());
  {
    std::vector<std::size_t> cursor(band_start.begin(), band_start.end() - 1);
    for (std::size_t k = 0; k < prints.size(); ++k) {
      if (!prints[k].used) continue;
      const PixelBox box = pixel_box(prints[k], camera);
      if (box.x0 > box.x1 || box.y0 > box.y1) continue;
      for (int b = box.y0 / kTile; b <= box.y1 / kTile; ++b) band_kernels[cursor[std::size_t(b)]++] = k;
    }
  }

  // One band: its kernels in index order, then its pixels' value channel from the depth bins.
  const auto splat_band = [&](int band, BandBins& sums, BandDomain& near) {
    const int j0 = band * kTile, j1 = std::min(camera.height - 1, j0 + kTile - 1);
    sums.start(j0, j1);
    prepare_band(j0, j1, near);
    for (std::size_t e = band_start[std::size_t(band)]; e < band_start[std::size_t(band) + 1]; ++e) {
      const Projected& f = prints[band_kernels[e]];
      const PixelBox box = pixel_box(f, camera);
      const int x0 = box.x0, x1 = box.x1, y0 = std::max(box.y0, j0), y1 = std::min(box.y1, j1);
      const double sigma = f.depth_sigma, inv_sigma = 1.0 / sigma, extent = reach * sigma;
      // Over the footprint (m2 <= m2_max) |mu - depth| <= reach sqrt(c - s^2), c the depth variance.
      const double spread = f.depth_hi - f.depth;  // reach sqrt(c)
      const double wander = std::sqrt(std::max(spread * spread - extent * extent, 0.0));
      const double reach_lo = f.depth - wander - extent, reach_hi = f.depth + wander + extent;
      bool inside = true, outside = true;
      for (int tx = x0 / kTile; tx <= x1 / kTile; ++tx) {
        const Tile& tile = near.tiles[std::size_t(tx)];
        inside = inside && tile.single && tile.latest_entry <= reach_lo && tile.earliest_exit >= reach_hi;
        outside = outside && (tile.first >= reach_hi || tile.last <= reach_lo);
      }
      if (outside) continue;
      for (int j = y0; j <= y1; ++j) {
        const double dr = (j + 0.5) - f.row;
        FootprintRow row(f, dr, x0, x1, m2_max);
        const std::size_t base = std::size_t(j) * std::size_t(camera.width);
        const double dc0 = (row.first + 0.5) - f.column;
        double term = f.value + f.slope_row * dr + f.slope_column * dc0;
        double mu = f.depth + f.drift_row * dr + f.drift_column * dc0;
        if (inside) {  // as unclipped
          sums.add_inside_run(j, row.first, row.last, row, term, f.slope_column, mu, f.drift_column);
          continue;
        }
        // The row in runs over the 8-column tiles: a run whose pixels all hold the kernel's reach in their
        // one interval (by the tile's bounds) adds as unclipped, one that meets no interval is skipped,
        // the others test each pixel against its interval (hull), and where an interval's end is within
        // reach (or the pixel has several) take the CDF.
        const std::size_t local_base = std::size_t(j - j0) * std::size_t(camera.width);
        const Hull* hull = &near.hulls[local_base];
        const unsigned char* several = &near.several[local_base];
        const Tile* tile_row = &near.runs[std::size_t(j - j0) * std::size_t(tiles_x)];
        for (int i = row.first; i <= row.last;) {
          const int run_end = std::min(row.last, (i / kTile) * kTile + kTile - 1);
          const Tile& tile = tile_row[i / kTile];
          const double mu_end = mu + f.drift_column * (run_end - i);
          const double run_lo = std::min(mu, mu_end) - extent, run_hi = std::max(mu, mu_end) + extent;
          if (tile.first >= run_hi || tile.last <= run_lo) {  // no interval there meets the reach
            for (; i <= run_end; ++i, row.next(), term += f.slope_column, mu += f.drift_column) {
            }
            continue;
          }
          if (tile.single && tile.latest_entry <= run_lo && tile.earliest_exit >= run_hi) {
            // The runs after it that pass the same test join it: one stretch for add_inside_run.
            int stretch_end = run_end;
            while (stretch_end < row.last) {
              const int next_end = std::min(row.last, stretch_end + kTile);
              const Tile& next = tile_row[(stretch_end + 1) / kTile];
              const double mu_a = mu + f.drift_column * (stretch_end + 1 - i);
              const double mu_b = mu + f.drift_column * (next_end - i);
              if (!(next.single && next.latest_entry <= std::min(mu_a, mu_b) - extent &&
                    next.earliest_exit >= std::max(mu_a, mu_b) + extent))
                break;
              stretch_end = next_end;
            }
            sums.add_inside_run(j, i, stretch_end, row, term, f.slope_column, mu, f.drift_column);
            i = stretch_end + 1;
            continue;
          }
          for (; i <= run_end; ++i, row.next(), term += f.slope_column, mu += f.drift_column) {
            double lo = mu - extent, hi = mu + extent;
            if (hull[i].bound[1] <= lo || hull[i].bound[0] >= hi) continue;  // no interval meets the reach
            const std::size_t v = base + std::size_t(i);
            if (hull[i].bound[0] <= lo && hull[i].bound[1] >= hi && !several[i]) {  // within the one interval
              const double g = row.value();
              sums.add<true>(j, i, mu, g, g * term);
              continue;
            }
            // An interval's end within the reach, or several intervals: the reach narrows to the kernel's
            // truncation ellipsoid m2 + (z - mu)^2 / s^2 <= m2_max at this pixel (what it leaves out is
            // below cutoff times the peak, as the footprint's truncation).
            {
              const double dc = (i + 0.5) - f.column;
              const double m2 = f.i00 * dc * dc + 2.0 * f.i01 * dc * dr + f.i11 * dr * dr;
              const double slice = sigma * std::sqrt(std::max(m2_max - m2, 0.0));
              lo = mu - slice, hi = mu + slice;
            }
            // One interval: the hull itself; several: the CSR arrays.
            const double* interval = hull[i].bound;
            std::size_t n = 0, end = 1;
            if (several[i]) {
              interval = bounds;
              n = offsets[v], end = offsets[v + 1];
            }
            while (n < end && interval[2 * n + 1] <= lo) ++n;
            if (n == end || interval[2 * n] >= hi) continue;  // between intervals
            const double g = row.value();
            if (interval[2 * n] <= lo && interval[2 * n + 1] >= hi) {  // within one of them
              sums.add<true>(j, i, mu, g, g * term);
              continue;
            }
            double mass = 0.0, moment = 0.0;  // sum of Phi(b) - Phi(a), and of phi(a) - phi(b)
            for (; n < end && interval[2 * n] < hi; ++n) {
              const double t0 = interval[2 * n], t1 = interval[2 * n + 1];
              double pdf_a = 0.0, pdf_b = 0.0, cdf_a = 0.0, cdf_b = 1.0;
              if (f.slope_depth == 0.0) {
                if (t0 > lo) cdf_a = cdf((t0 - mu) * inv_sigma);
                if (t1 < hi) cdf_b = cdf((t1 - mu) * inv_sigma);
              } else {
                if (t0 > lo) cdf_a = cdf.with_pdf((t0 - mu) * inv_sigma, pdf_a);
                if (t1 < hi) cdf_b = cdf.with_pdf((t1 - mu) * inv_sigma, pdf_b);
              }
              mass += cdf_b - cdf_a;
              moment += pdf_a - pdf_b;
            }
            sums.add<false>(j, i, mu, g * mass, g * (mass * term + f.slope_depth * sigma * moment));
          }
        }
      }
    }
    sums.finish(clamp_lo, clamp_hi, image.weight.data(), image.value_sum.data(), image.length.data());
  };

  // A worker's buffers are allocated on its thread: parallel_for passes a failure (bad_alloc) on to the
  // caller.
  std::atomic<int> next_band{0};
  parallel_for(
      threads, threads, 1,
      [&](std::size_t, std::size_t) {
        BandBins sums(bins, domain, camera, kTile);
        BandDomain near;
        for (int band = next_band++; band < tiles_y; band = next_band++) splat_band(band, sums, near);
      },
      nullptr);
  return image;
}

}  // namespace

XrayImage render_xray(const std::vector<Kernel>& kernels, const std::vector<char>& skip, const Camera& camera,
                      double cutoff, unsigned threads, const RayDomain* domain) {
  if (domain && domain->available) {
    if (domain->width != camera.width || domain->height != camera.height)
      throw Error(ErrorCode::InvalidArgument, "render: the ray domain is not the camera's");
    return render_xray_clipped(kernels, skip, camera, cutoff, threads, *domain);
  }
  XrayImage image = empty_xray(camera);

  const double m2_max = 2.0 * std::log(1.0 / cutoff);
  const LargeArray<Projected> prints = project_all(kernels, skip, camera, m2_max, threads);

  threads = std::max(1u, std::min<unsigned>(threads, unsigned(std::max(1, camera.height))));
  for_each_worker(threads, [&](unsigned t) {
    for (const Projected& f : prints) {
      if (!f.used) continue;
      const auto [x0, x1, y0, y1] = pixel_box(f, camera);
      for (int j = y0; j <= y1; ++j) {
        if (!owns_row(j, t, threads)) continue;
        const double dr = (j + 0.5) - f.row;
        FootprintRow row(f, dr, x0, x1, m2_max);
        double* weight = &image.weight[std::size_t(j) * std::size_t(camera.width)];
        double* value_sum = &image.value_sum[std::size_t(j) * std::size_t(camera.width)];
        // The kernel's term at the conditional mean depth, linear along the row.
        double term = f.value + f.slope_row * dr + f.slope_column * ((row.first + 0.5) - f.column);
        for (int i = row.first; i <= row.last; ++i, row.next(), term += f.slope_column) {
          const double g = row.value();
          weight[i] += g;
          value_sum[i] += g * term;
        }
      }
    }
  });
  return image;
}

}  // namespace egk

namespace egk {

void TransferFunction::lookup(double v, double rgba[4]) const {
  if (points.empty()) {
    rgba[0] = rgba[1] = rgba[2] = rgba[3] = 0.0;
    return;
  }
  if (v < points.front().value || points.size() == 1) {
    const Point& p = points.front();
    rgba[0] = p.r, rgba[1] = p.g, rgba[2] = p.b, rgba[3] = p.a;
    return;
  }
  if (v >= points.back().value) {
    const Point& p = points.back();
    rgba[0] = p.r, rgba[1] = p.g, rgba[2] = p.b, rgba[3] = p.a;
    return;
  }
  std::size_t hi = 1;
  while (points[hi].value < v) ++hi;
  const Point &a = points[hi - 1], &b = points[hi];
  const double t = b.value > a.value ? (v - a.value) / (b.value - a.value) : 1.0;
  rgba[0] = a.r + t * (b.r - a.r);
  rgba[1] = a.g + t * (b.g - a.g);
  rgba[2] = a.b + t * (b.b - a.b);
  rgba[3] = a.a + t * (b.a - a.a);
}

namespace {

// The composite's work, counted before it is done: every kernel visits each pixel of its clipped
// footprint box once per chunk of sheets it overlaps, and there the sheets within its depth reach; every
// sheet is cleared and composited over the whole image. Past kMaxCompositeWork (a minute or more on one
// core, where most of the work is sheet updates) the render is refused with the number of sheets that would
// fit, instead of running for minutes.
constexpr double kMaxCompositeWork = double(1ull << 32);

double composite_work(const std::vector<Projected>& slabs, const Camera& camera, int sheets, double thickness,
                      double reach) {
  double work = 4.0 * double(sheets) * double(camera.width) * double(camera.height);
  for (const Projected& k : slabs) {
    const double columns = std::clamp(2.0 * k.half_column + 1.0, 1.0, double(camera.width));
    const double rows = std::clamp(2.0 * k.half_row + 1.0, 1.0, double(camera.height));
    const double reached =
        thickness > 0.0 ? std::min(double(sheets), 2.0 * reach * k.depth_sigma / thickness + 1.0) : 1.0;
    work += columns * rows * (reached + 1.0);
  }
  return work;
}

void check_composite_work(const std::vector<Projected>& slabs, const Camera& camera, int sheets,
                          double thickness, double reach) {
  const double work = composite_work(slabs, camera, sheets, thickness, reach);
  if (work <= kMaxCompositeWork) return;
  int fitting = sheets;
  while (fitting > 1 &&
         composite_work(slabs, camera, fitting, thickness * sheets / fitting, reach) > kMaxCompositeWork)
    fitting /= 2;
  char text[320];
  std::snprintf(text, sizeof text,
                "composite: %d sheets of %d x %d pixels would take %.3g pixel-sheet updates (the limit is "
                "%.3g): use at most %d sheets or a smaller image",
                sheets, camera.width, camera.height, work, kMaxCompositeWork, fitting);
  throw Error(ErrorCode::InvalidArgument, text);
}

}  // namespace

CompositeImage render_composite(const std::vector<Kernel>& kernels, const std::vector<char>& skip,
                                const Camera& camera, const TransferFunction& transfer,
                                const CompositeSettings& settings) {
  CompositeImage image;
  image.width = camera.width;
  image.height = camera.height;
  image.pixel_size = camera.pixel_size;
  const std::size_t pixels = std::size_t(camera.width) * std::size_t(camera.height);
  image.rgba.assign(4 * pixels, 0.0f);
  image.weight_sum.assign(pixels, 0.0);
  const double m2_max = 2.0 * std::log(1.0 / settings.cutoff);
  std::vector<Projected> slabs;
  double depth_lo = HUGE_VAL, depth_hi = -HUGE_VAL;
  for (std::size_t k = 0; k < kernels.size(); ++k) {
    if (!skip.empty() && skip[k]) continue;
    const Projected p = project(kernels[k], camera, m2_max);
    if (!p.used) continue;
    depth_lo = std::min(depth_lo, p.depth_lo);
    depth_hi = std::max(depth_hi, p.depth_hi);
    slabs.push_back(p);
  }
  const double px = camera.pixel_size;
  const int sheets = std::max(1, settings.sheets);
  if (settings.sample_values) settings.sample_values->assign(std::size_t(sheets) * pixels, 0.0);
  if (slabs.empty()) return image;
  // Kernels in the Morton order of their 16 x 16 pixel tile (ties in kernel order): consecutive kernels
  // write neighbouring pixels, so the chunk's buffers stay in cache (in depth order they jumped across
  // the image and the splat waited on memory; Blunt Fin 512²: about 20 % less CPU time). Each pixel still
  // sums its kernels in one fixed order (deterministic whatever the thread count).
  {
    const auto tile = [&](double pixel, int size) {
      return std::uint32_t(std::clamp(int(std::floor(pixel / 16.0)), 0, std::max(0, (size - 1) / 16)));
    };
    const auto spread = [](std::uint32_t x) {  // bits of x at the even positions
      std::uint64_t v = x;
      v = (v | (v << 16)) & 0x0000FFFF0000FFFFull;
      v = (v | (v << 8)) & 0x00FF00FF00FF00FFull;
      v = (v | (v << 4)) & 0x0F0F0F0F0F0F0F0Full;
      v = (v | (v << 2)) & 0x3333333333333333ull;
      v = (v | (v << 1)) & 0x5555555555555555ull;
      return v;
    };
    std::vector<std::pair<std::uint64_t, std::size_t>> order(slabs.size());
    for (std::size_t k = 0; k < slabs.size(); ++k)
      order[k] = {
          spread(tile(slabs[k].column, camera.width)) | (spread(tile(slabs[k].row, camera.height)) << 1), k};
    std::sort(order.begin(), order.end());
    std::vector<Projected> sorted(slabs.size());
    for (std::size_t k = 0; k < slabs.size(); ++k) sorted[k] = slabs[order[k].second];
    slabs.swap(sorted);
  }
  const double thickness = (depth_hi - depth_lo) / sheets;
  image.sheet_thickness = thickness;
  image.depth_near = depth_lo;
  check_composite_work(slabs, camera, sheets, thickness, std::sqrt(m2_max));
  // The contract's clamp: the value range of the kernels that take part, widened by kClampMargin.
  double clamp_lo = -HUGE_VAL, clamp_hi = HUGE_VAL;
  {
    double v_lo = HUGE_VAL, v_hi = -HUGE_VAL;
    for (const Kernel& k : kernels)
      if (!(k.flags & (kFlagDuplicate | kFlagGhostPoint)))
        v_lo = std::min(v_lo, k.value), v_hi = std::max(v_hi, k.value);
    if (v_lo <= v_hi) {
      clamp_lo = v_lo - kClampMargin * (v_hi - v_lo);
      clamp_hi = v_hi + kClampMargin * (v_hi - v_lo);
    }
  }

  // The chunk's buffers hold a pixel's sheets next to each other (slot v * chunk + sheet): a kernel
  // writes a few consecutive sheets of each pixel, so this keeps its writes in one cache line (a
  // sheet-major layout left the splat waiting on memory: Blunt Fin 512² took 1.99 s, now 1.85 s).
  // Sheets are filled a chunk at a time, kernel-major: every kernel computes its footprint and depth
  // mean once per pixel and then only the CDF differences of the sheets within s * sqrt(m2_max) of the
  // mean (its conditional depth spread), which is far fewer than the sheets its whole extent crosses.
  const std::size_t chunk =
      std::clamp<std::size_t>((std::size_t(8) << 20) / std::max<std::size_t>(pixels, 1), 1, 32);
  const double reach = std::sqrt(m2_max);
  // Slot (v * chunk + sheet) holds the pair (W, V) at sums[2 slot], sums[2 slot + 1]: a kernel's writes
  // to a pixel's sheets are one contiguous run (separate W and V buffers took about 10 % more CPU time).
  // Left uninitialised here: each worker zeroes its own rows' slots before each chunk, so that the
  // 134 MB of a 512² image's chunk are first touched (and cleared) in parallel.
  const std::unique_ptr<double[]> sums(new double[2 * chunk * pixels]);
  std::vector<double> previous(pixels, 0.0);
  std::vector<double> color(3 * pixels, 0.0), alpha(pixels, 0.0);
  const unsigned threads = std::max(1u, std::min<unsigned>(settings.threads, unsigned(camera.height)));
  const double exponent = thickness / transfer.opacity_length;
  static const NormalCdfTable cdf;  // built once, thread-safe (C++11 static initialisation)
  for (int first = 0; first < sheets; first += int(chunk)) {
    const int count = std::min(int(chunk), sheets - first);
    const double c0 = depth_lo + first * thickness, c1 = c0 + count * thickness;
    for_each_worker(threads, [&](unsigned t) {
      const std::size_t row_slots = 2 * std::size_t(camera.width) * chunk;
      for (int j = 0; j < camera.height; ++j)
        if (owns_row(j, t, threads)) {
          std::fill_n(&sums[std::size_t(j) * row_slots], row_slots, 0.0);
        }
      for (const Projected& k : slabs) {
        if (k.depth_lo > c1 || k.depth_hi < c0) continue;
        const auto [x0, x1, y0, y1] = pixel_box(k, camera);
        const double sigma = k.depth_sigma, inv_sigma = 1.0 / sigma, step = thickness * inv_sigma;
        // Along a row mu is linear in the column: only the columns whose mu +- reach sigma meets the
        // chunk's depths [c0, c1] can add to it (one column of slack for rounding; each pixel's sheet
        // range below is exact).
        const double lo_mu = c0 - reach * sigma, hi_mu = c1 + reach * sigma;
        for (int j = y0; j <= y1; ++j) {
          if (!owns_row(j, t, threads)) continue;
          const double dr = (j + 0.5) - k.row;
          const double mu_row = k.depth + k.drift_row * dr;  // at dc = 0
          int first_column = x0, last_column = x1;
          if (k.drift_column != 0.0) {
            double dc_a = (lo_mu - mu_row) / k.drift_column, dc_b = (hi_mu - mu_row) / k.drift_column;
            if (dc_a > dc_b) std::swap(dc_a, dc_b);
            first_column = std::max(x0, int(std::clamp(std::ceil(dc_a + k.column - 0.5), -1e9, 1e9)) - 1);
            last_column = std::min(x1, int(std::clamp(std::floor(dc_b + k.column - 0.5), -1e9, 1e9)) + 1);
          } else if (mu_row < lo_mu || mu_row > hi_mu) {
            continue;
          }
          if (first_column > last_column) continue;
          const double row_term = k.value + k.slope_row * dr;
          FootprintRow row(k, dr, first_column, last_column, m2_max);
          for (int i = row.first; i <= row.last; ++i, row.next()) {
            const double dc = (i + 0.5) - k.column;
            const double footprint = row.value();
            const double mu = mu_row + k.drift_column * dc;
            const int s_lo = std::max(first, int(std::floor((mu - reach * sigma - depth_lo) / thickness)));
            const int s_hi =
                std::min(first + count - 1, int(std::floor((mu + reach * sigma - depth_lo) / thickness)));
            if (s_lo > s_hi) continue;
            const std::size_t v = std::size_t(j) * std::size_t(camera.width) + std::size_t(i);
            double* slot = &sums[2 * (v * chunk + std::size_t(s_lo - first))];
            // The sheets' near sides in units of sigma from mu, x = (depth_lo + sheet thickness - mu) /
            // sigma.
            double x = (depth_lo + s_lo * thickness - mu) * inv_sigma;
            // The kernel's term at mu; along the ray it changes by slope_depth per unit depth, whose
            // slab integral is F slope_depth s [phi(a) - phi(b)] (the truncated normal's first moment).
            const double term = row_term + k.slope_column * dc;
            if (k.slope_depth == 0.0) {
              double below = cdf(x);
              for (int n = s_hi - s_lo; n >= 0; --n, slot += 2) {
                x += step;
                const double above = cdf(x);
                const double g = footprint * (above - below);
                below = above;
                slot[0] += g;
                slot[1] += g * term;
              }
            } else {
              const double moment = footprint * k.slope_depth * sigma;
              double below_pdf, above_pdf;
              double below = cdf.with_pdf(x, below_pdf);
              for (int n = s_hi - s_lo; n >= 0; --n, slot += 2) {
                x += step;
                const double above = cdf.with_pdf(x, above_pdf);
                const double g = footprint * (above - below);
                slot[0] += g;
                slot[1] += g * term + moment * (below_pdf - above_pdf);
                below = above;
                below_pdf = above_pdf;
              }
            }
          }
        }
      }
      // The worker's rows are complete: their sheet values v = clamp(V / W) min(1, W / thickness),
      // in place of V.
      for (int j = 0; j < camera.height; ++j) {
        if (!owns_row(j, t, threads)) continue;
        for (int i = 0; i < camera.width; ++i) {
          const std::size_t v = std::size_t(j) * std::size_t(camera.width) + std::size_t(i);
          for (int sheet = 0; sheet < count; ++sheet) {
            const std::size_t slot = v * chunk + std::size_t(sheet);
            const double w = sums[2 * slot];
            const double normalised = w > 0.0 ? std::clamp(sums[2 * slot + 1] / w, clamp_lo, clamp_hi) *
                                                    std::min(1.0, w / thickness)
                                              : 0.0;
            sums[2 * slot + 1] = normalised;
            if (settings.sample_values)
              (*settings.sample_values)[std::size_t(first + sheet) * pixels + v] = normalised;
          }
        }
      }
    });
    // Classify, shade and composite the chunk's sheets front to back, a band of rows per worker
    // (neighbouring rows are read from the chunk's buffers, so bands are independent).
    const auto normalised_at = [&](int sheet, std::size_t v) {
      return sums[2 * (v * chunk + std::size_t(sheet)) + 1];
    };
    for_each_worker(threads, [&](unsigned t) {
      const int row_begin = int(std::size_t(camera.height) * t / threads);
      const int row_end = int(std::size_t(camera.height) * (t + 1) / threads);
      {
        for (int sheet = 0; sheet < count; ++sheet)
          for (int j = row_begin; j < row_end; ++j)
            for (int i = 0; i < camera.width; ++i) {
              const std::size_t v = std::size_t(j) * std::size_t(camera.width) + std::size_t(i);
              image.weight_sum[v] += sums[2 * (v * chunk + std::size_t(sheet))];
              if (alpha[v] > 0.999) continue;  // early ray termination
              const double here = normalised_at(sheet, v);
              double rgba[4];
              transfer.lookup(here, rgba);
              if (rgba[3] <= 0.0) continue;
              const double a = 1.0 - std::pow(1.0 - std::min(rgba[3], 1.0), exponent);
              double light = 1.0;
              if (settings.shading) {
                const auto at = [&](int ii, int jj) {
                  ii = std::clamp(ii, 0, camera.width - 1), jj = std::clamp(jj, 0, camera.height - 1);
                  return normalised_at(sheet, std::size_t(jj) * std::size_t(camera.width) + std::size_t(ii));
                };
                const double before = sheet == 0 ? previous[v] : normalised_at(sheet - 1, v);
                const Vec3 gradient((at(i + 1, j) - at(i - 1, j)) / (2 * px),
                                    (at(i, j - 1) - at(i, j + 1)) / (2 * px), (here - before) / thickness);
                const double norm = gradient.norm();
                if (norm > 0.0) {
                  const double n_dot_l = std::abs(gradient[2]) / norm;  // headlight along the view axis
                  const double p2 = n_dot_l * n_dot_l, p4 = p2 * p2, p5 = p4 * n_dot_l, p10 = p5 * p5;
                  light = 0.3 + 0.7 * n_dot_l + 0.2 * (p10 * p10);  // specular exponent 20
                }
              }
              const double weight_front = (1.0 - alpha[v]) * a;
              for (int c = 0; c < 3; ++c) color[3 * v + c] += weight_front * std::min(1.0, rgba[c] * light);
              alpha[v] += weight_front;
            }
        for (int j = row_begin; j < row_end; ++j)
          for (int i = 0; i < camera.width; ++i) {
            const std::size_t v = std::size_t(j) * std::size_t(camera.width) + std::size_t(i);
            previous[v] = normalised_at(count - 1, v);
          }
      }
    });
  }
  for (std::size_t v = 0; v < pixels; ++v) {
    for (int c = 0; c < 3; ++c) image.rgba[4 * v + c] = float(color[3 * v + c]);
    image.rgba[4 * v + 3] = float(alpha[v]);
  }
  return image;
}

namespace {

Camera camera_of(const std::vector<Vec3>& centers, const RenderSettings& s) {
  Camera camera = orbit_camera(centers, s.azimuth, s.elevation, s.width, s.height, s.zoom, s.fov);
  if (s.use_target) {
    camera.eye += s.target - camera.target;
    camera.target = s.target;
  }
  if (s.extent > 0.0) {
    camera.pixel_size = s.extent / double(std::min(s.width, s.height));
    if (camera.perspective) camera.focal = (camera.eye - camera.target).norm() / camera.pixel_size;
  }
  return camera;
}

// The transfer function over the kernels' value range; its opacity length defaults to 1/64 of the
// kernel centres' box diagonal.
TransferFunction transfer_of(const std::vector<Kernel>& kernels, const RenderSettings& s) {
  double lo = HUGE_VAL, hi = -HUGE_VAL;
  Vec3 box_lo = kernels.empty() ? Vec3::Zero() : kernels[0].center, box_hi = box_lo;
  for (const Kernel& k : kernels) {
    lo = std::min(lo, k.value), hi = std::max(hi, k.value);
    box_lo = box_lo.cwiseMin(k.center), box_hi = box_hi.cwiseMax(k.center);
  }
  const double length = s.opacity_length > 0.0 ? s.opacity_length : (box_hi - box_lo).norm() / 64.0;
  return transfer_from_spec(s.transfer, lo, hi, length);
}

unsigned char to_byte(double x) {
  return static_cast<unsigned char>(std::lround(255.0 * std::clamp(x, 0.0, 1.0)));
}

}  // namespace

RenderedImage render(const std::vector<Kernel>& kernels, const std::vector<char>& skip,
                     const RenderSettings& s) {
  return render(kernels, skip, s, std::vector<Tet>());
}

RenderedImage render(const std::vector<Kernel>& kernels, const std::vector<char>& skip,
                     const RenderSettings& s, const std::vector<Tet>& tets) {
  return render(kernels, skip, s, tets, nullptr);
}

RenderedImage render(const std::vector<Kernel>& kernels, const std::vector<char>& skip,
                     const RenderSettings& s, const std::vector<Tet>& tets, const Boundary* boundary) {
  check(s);
  std::vector<Vec3> centers(kernels.size());
  for (std::size_t i = 0; i < centers.size(); ++i) centers[i] = kernels[i].center;
  RenderedImage rendered;
  rendered.camera = camera_of(centers, s);
  const unsigned threads = worker_threads(s.threads);
  if (!s.composite) {
    RayDomain domain;
    if (!tets.empty())
      domain = ray_domain(boundary ? *boundary : mesh_boundary(kernels, tets), rendered.camera, threads);
    rendered.image = render_xray(kernels, skip, rendered.camera, s.cutoff, threads, &domain);
  } else {
    CompositeSettings composite;
    composite.sheets = s.sheets;
    composite.cutoff = s.cutoff;
    composite.shading = s.shading;
    composite.threads = threads;
    rendered.composite = render_composite(kernels, skip, rendered.camera, transfer_of(kernels, s), composite);
    rendered.is_composite = true;
    XrayImage& image = rendered.image;
    image.width = rendered.composite.width;
    image.height = rendered.composite.height;
    image.pixel_size = rendered.composite.pixel_size;
    image.weight.assign(rendered.composite.weight_sum.begin(), rendered.composite.weight_sum.end());
    image.value_sum.assign(image.weight.size(), 0.0);
  }
  for (int c = 0; c < 3; ++c) rendered.background[c] = std::clamp(s.background[c], 0.0, 1.0);
  return rendered;
}

double peak_weight(const XrayImage& image) {
  double peak = 0.0;
  for (double w : image.weight) peak = std::max(peak, w);
  return peak;
}

void copy_rgba8(const RenderedImage& rendered, unsigned char* out, std::size_t stride) {
  const XrayImage& image = rendered.image;
  const double peak = peak_weight(image);
  double lo = HUGE_VAL, hi = -HUGE_VAL;
  if (!rendered.is_composite)
    for (std::size_t v = 0; v < image.weight.size(); ++v)
      if (image.weight[v] > kNormalisedWeightFloor * peak) {
        const double n = normalised_at(image, v, peak);
        lo = std::min(lo, n), hi = std::max(hi, n);
      }
  for (int j = 0; j < image.height; ++j)
    for (int i = 0; i < image.width; ++i) {
      const std::size_t v = std::size_t(j) * std::size_t(image.width) + std::size_t(i);
      unsigned char* p = out + std::size_t(j) * stride + 4 * std::size_t(i);
      if (rendered.is_composite) {
        const float* c = &rendered.composite.rgba[4 * v];
        for (int k = 0; k < 3; ++k) p[k] = to_byte(c[k] + (1.0 - c[3]) * rendered.background[k]);
        p[3] = to_byte(c[3]);
      } else {
        const double w = image.weight[v];
        double t = 0.0;
        if (w > kNormalisedWeightFloor * peak && hi > lo)
          t = (normalised_at(image, v, peak) - lo) / (hi - lo);
        double rgb[3];
        viridis(t, rgb);
        for (int k = 0; k < 3; ++k)
          p[k] = w > kNormalisedWeightFloor * peak ? to_byte(rgb[k]) : to_byte(rendered.background[k]);
        p[3] = 255;
      }
    }
}

}  // namespace egk
