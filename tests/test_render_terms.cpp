// C++ unit tests of impl/render with the kernels' first-order terms (the reconstruction contract,
// impl/reconstruct.hpp R1): the X-ray value channel against brute-force quadrature along the pixels'
// rays (orthographic exact, perspective through the footprint's local affine approximation), the
// composite's per-sheet values against quadrature of the slab integrals, a linear field rendered as the
// linear field, the contract's clamp, and the composite against reconstruct_at at the sheets.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <vector>

#include "reconstruct.hpp"
#include "render.hpp"

// cmocka last: its macros clash with the C++ standard headers.
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
extern "C" {  // Debian's cmocka.h closes its own extern "C" block before the declarations
#include <cmocka.h>
}

using namespace egk;

namespace {

Mat3 rotation_of(double w, double x, double y, double z) {
  return Eigen::Quaterniond(w, x, y, z).normalized().toRotationMatrix();
}

Kernel make_kernel(const Vec3& center, const Vec3& axes, const Mat3& rotation, double amplitude,
                   double coefficient, const Vec3& gradient) {
  Kernel k;
  k.center = center;
  k.axes = axes;
  k.rotation = rotation;
  k.amplitude = amplitude;
  k.value = coefficient;
  k.coefficient = coefficient;
  k.gradient = gradient;
  return k;
}

// w_k(x) untruncated, and its first-order term.
double weight_at(const Kernel& k, const Vec3& x) {
  const Vec3 d = x - k.center;
  return k.amplitude * std::exp(-std::log(4.0) * d.dot(quadric_of(k) * d));
}
double term_at(const Kernel& k, const Vec3& x) {
  return k.coefficient + k.gradient.dot(x - k.center);
}

// The ray of pixel (i, j): origin and unit direction, so that x(t) = origin + t direction, t the length
// along the ray; for orthographic t = view depth Z relative to the target, for perspective t is the
// distance from the eye.
struct Ray {
  Vec3 origin, direction;
};
Ray pixel_ray(const Camera& camera, int i, int j) {
  const double column = i + 0.5 - 0.5 * camera.width, row = j + 0.5 - 0.5 * camera.height;
  Ray ray;
  if (camera.perspective) {
    ray.origin = camera.eye;
    ray.direction =
        (camera.view.transpose() * Vec3(column / camera.focal, -row / camera.focal, 1.0)).normalized();
  } else {
    ray.origin = camera.target +
                 camera.view.transpose() * Vec3(column * camera.pixel_size, -row * camera.pixel_size, 0.0);
    ray.direction = camera.view.row(2).transpose();
  }
  return ray;
}

// Composite Simpson over [t0, t1] with n (even) intervals of f(t) returning two numbers.
void simpson2(const std::function<void(double, double&, double&)>& f, double t0, double t1, int n, double& a,
              double& b) {
  a = b = 0.0;
  const double h = (t1 - t0) / n;
  for (int s = 0; s <= n; ++s) {
    double fa, fb;
    f(t0 + s * h, fa, fb);
    const double w = (s == 0 || s == n) ? 1.0 : (s % 2 ? 4.0 : 2.0);
    a += w * fa, b += w * fb;
  }
  a *= h / 3.0, b *= h / 3.0;
}

// Quadrature of sum_k w_k and sum_k w_k (c_k + grad_k . (x - x_k)) along the pixel's ray, kernel by kernel:
// along the ray w_k is a Gaussian in t (q_k(t) = A t^2 + B t + C), integrated by the trapezoidal rule with
// steps of a quarter of its deviation over +-12 deviations, which is exact to rounding for a Gaussian
// times a polynomial (the rule's error falls as exp(-2 pi^2 (deviation / step)^2)).
void ray_integrals(const std::vector<Kernel>& kernels, const Ray& ray, double& weight, double& value) {
  weight = value = 0.0;
  for (const Kernel& k : kernels) {
    const Mat3 q = quadric_of(k);
    const Vec3 o = ray.origin - k.center;
    const double a = ray.direction.dot(q * ray.direction), b = 2.0 * ray.direction.dot(q * o);
    const double deviation = 1.0 / std::sqrt(2.0 * std::log(4.0) * a), middle = -b / (2.0 * a);
    const double h = 0.25 * deviation;
    for (int n = -48; n <= 48; ++n) {
      const Vec3 x = ray.origin + (middle + n * h) * ray.direction;
      const double g = weight_at(k, x);
      weight += h * g, value += h * g * term_at(k, x);
    }
  }
}

// An orbit camera framing the box [lo, hi]^3.
Camera box_camera(double azimuth, double elevation, int size, double fov, double lo = -1.0, double hi = 1.0) {
  const std::vector<Vec3> corners = {Vec3::Constant(lo), Vec3::Constant(hi)};
  return orbit_camera(corners, azimuth, elevation, size, size, 1.0, fov);
}

std::vector<Kernel> three_kernels() {
  return {make_kernel(Vec3(0.1, -0.2, 0.05), Vec3(0.45, 0.25, 0.12), rotation_of(0.9, 0.3, -0.2, 0.4), 1.7,
                      0.3, Vec3(0.8, -1.1, 0.5)),
          make_kernel(Vec3(-0.3, 0.25, -0.1), Vec3(0.3, 0.3, 0.2), rotation_of(0.5, -0.6, 0.1, 0.2), 0.6,
                      -0.7, Vec3(-0.4, 0.2, 1.6)),
          make_kernel(Vec3(0.35, 0.3, 0.3), Vec3(0.5, 0.15, 0.1), rotation_of(0.2, 0.1, 0.9, -0.3), 1.0, 1.2,
                      Vec3(0.0, 0.0, 0.0))};
}

// The X-ray channels of the kernels against quadrature along the rays, at every pixel whose weight is
// at least 1e-3 of the peak (the footprints are truncated at 1e-12 here). Returns the largest errors
// relative to the peak weight and to the peak |value|, and the peak |value - coefficient-only value|
// (what the first-order terms add); plain_only renders the kernels with plain terms instead; single >= 0
// takes that kernel alone.
void xray_against_quadrature(const Camera& camera, double& weight_error, double& value_error,
                             double& first_order, bool plain_only = false, int single = -1) {
  std::vector<Kernel> kernels = three_kernels();
  if (single >= 0) kernels = {kernels[std::size_t(single)]};
  if (plain_only) set_plain_terms(kernels);
  const XrayImage image = render_xray(kernels, {}, camera, 1e-12, 2);
  std::vector<Kernel> plain = kernels;
  set_plain_terms(plain);
  const XrayImage flat = render_xray(plain, {}, camera, 1e-12, 2);
  const double peak = peak_weight(image);
  double value_peak = 0.0;
  first_order = 0.0;
  for (std::size_t v = 0; v < image.value_sum.size(); ++v) {
    value_peak = std::max(value_peak, std::abs(image.value_sum[v]));
    first_order = std::max(first_order, std::abs(image.value_sum[v] - flat.value_sum[v]));
  }
  weight_error = value_error = 0.0;
  int checked = 0;
  const int stride = single >= 0 ? 1 : 3;
  for (int j = 0; j < camera.height; j += stride)
    for (int i = 0; i < camera.width; i += stride) {
      const std::size_t v = std::size_t(j) * std::size_t(camera.width) + std::size_t(i);
      if (image.weight[v] < 1e-3 * peak) continue;
      double w, value;
      ray_integrals(kernels, pixel_ray(camera, i, j), w, value);
      weight_error = std::max(weight_error, std::abs(image.weight[v] - w) / peak);
      value_error = std::max(value_error, std::abs(image.value_sum[v] - value) / value_peak);
      ++checked;
    }
  first_order /= value_peak;
  assert_true(checked > 50);
}

// 1. Orthographic X-ray: F(p) (c + grad . (m(p) - x_k)) is the exact line integral.
void test_xray_orthographic_exact(void**) {
  for (int single = -1; single < 3; ++single) {  // the three kernels, then each alone
    double weight_error, value_error, first_order;
    xray_against_quadrature(box_camera(37.0, 23.0, 96, 0.0), weight_error, value_error, first_order, false,
                            single);
    std::printf(
        "orthographic, kernel %d: weight error %.3g, value error %.3g of the peak; first-order part "
        "%.3g\n",
        single, weight_error, value_error, first_order);
    if (single != 2) assert_true(first_order > 0.1);  // the gradients matter (kernel 2 has none)
    assert_true(weight_error < 1e-9);
    assert_true(value_error < 1e-9);
  }
}

// 2. Perspective X-ray: the same local affine approximation as the footprint. Its error is first order in
// the kernels' angular size (so in the field of view at a fixed framing) and the first-order terms add
// little to it: the value channel's error stays within 1.6x that of the same kernels with plain terms
// (measured 1.40x at every field of view for the three kernels, 1.0-1.4x for each alone), while the terms
// change the image by a quarter of its peak.
void test_xray_perspective_affine(void**) {
  for (double fov : {40.0, 20.0, 10.0, 5.0, 2.5}) {
    double weight_error, value_error, first_order, plain_weight_error, plain_value_error, unused;
    const Camera camera = box_camera(37.0, 23.0, 96, fov);
    xray_against_quadrature(camera, weight_error, value_error, first_order);
    xray_against_quadrature(camera, plain_weight_error, plain_value_error, unused, true);
    std::printf(
        "perspective %4.1f deg: weight error %.3g, value error %.3g (plain terms %.3g) of the peak; "
        "first-order part %.3g\n",
        fov, weight_error, value_error, plain_value_error, first_order);
    assert_true(first_order > 0.2);
    assert_true(weight_error < 1e-3 * fov);  // measured 7.4e-4 per degree
    assert_true(value_error < 2e-3 * fov);   // measured 1.3e-3 per degree
    assert_true(value_error < 1.6 * plain_value_error);
    for (int single = 0; single < 2; ++single) {  // each kernel with a gradient alone
      xray_against_quadrature(camera, weight_error, value_error, first_order, false, single);
      xray_against_quadrature(camera, plain_weight_error, plain_value_error, unused, true, single);
      std::printf(
          "  kernel %d alone: weight error %.3g, value error %.3g (plain terms %.3g); first-order part "
          "%.3g\n",
          single, weight_error, value_error, plain_value_error, first_order);
      assert_true(first_order > 0.2);
      assert_true(weight_error < 1e-3 * fov);
      assert_true(value_error < 1.6 * plain_value_error);  // measured 1.0-1.4x
    }
  }
}

// 3. Plain terms (c = value, grad = 0) give value_sum = value * weight bit for bit, as before the terms.
void test_xray_plain_terms(void**) {
  std::vector<Kernel> kernels = three_kernels();
  set_plain_terms(kernels);
  const Camera camera = box_camera(10.0, 50.0, 64, 0.0);
  const std::vector<Kernel> one = {kernels[1]};
  const XrayImage image = render_xray(one, {}, camera, 1e-4, 1);
  for (std::size_t v = 0; v < image.weight.size(); ++v)
    assert_true(image.value_sum[v] == image.weight[v] * one[0].value);
}

// A lattice of isotropic kernels over [0, 1]^3 (n^3, radius 1.2 spacings) carrying the field's value and
// gradient at each centre.
std::vector<Kernel> lattice(int n, const std::function<double(const Vec3&)>& field,
                            const std::function<Vec3(const Vec3&)>& gradient) {
  std::vector<Kernel> kernels;
  const double h = 1.0 / (n - 1);
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const Vec3 x(i * h, j * h, k * h);
        kernels.push_back(
            make_kernel(x, Vec3::Constant(1.2 * h), Mat3::Identity(), 1.0, field(x), gradient(x)));
      }
  return kernels;
}

TransferFunction grey() {
  TransferFunction tf;
  tf.points = {{-10.0, 0, 0, 0, 0.0}, {10.0, 1, 1, 1, 0.5}};
  tf.opacity_length = 1.0;
  return tf;
}

// The composite's per-sheet values, and the point on pixel (i, j)'s ray at view depth z (orthographic).
struct Sheets {
  CompositeImage image;
  std::vector<double> values;
  int sheets = 0;
  double at(int sheet, int i, int j) const {
    return values[std::size_t(sheet) * std::size_t(image.width) * std::size_t(image.height) +
                  std::size_t(j) * std::size_t(image.width) + std::size_t(i)];
  }
};
Sheets composite_sheets(const std::vector<Kernel>& kernels, const Camera& camera, int sheets, double cutoff) {
  Sheets s;
  s.sheets = sheets;
  CompositeSettings settings;
  settings.sheets = sheets;
  settings.cutoff = cutoff;
  settings.threads = 2;
  settings.sample_values = &s.values;
  s.image = render_composite(kernels, {}, camera, grey(), settings);
  assert_int_equal(s.values.size(),
                   std::size_t(sheets) * std::size_t(camera.width) * std::size_t(camera.height));
  return s;
}
Vec3 point_at(const Camera& camera, int i, int j, double depth) {
  const Ray ray = pixel_ray(camera, i, j);  // orthographic: the origin is at view depth 0
  return ray.origin + depth * ray.direction;
}

// 4. The composite's sheets against quadrature of the slab integrals W = int sum w, V = int sum w (c + grad
// . (x - x_k)) over each sheet's depth range: v = clamp(V / W) min(1, W / thickness).
void test_composite_slabs_exact(void**) {
  const std::vector<Kernel> kernels = three_kernels();
  const Camera camera = box_camera(37.0, 23.0, 48, 0.0);
  const int sheets = 24;
  const Sheets s = composite_sheets(kernels, camera, sheets, 1e-12);
  const double thickness = s.image.sheet_thickness;
  double lo = HUGE_VAL, hi = -HUGE_VAL;
  for (const Kernel& k : kernels) lo = std::min(lo, k.value), hi = std::max(hi, k.value);
  const double band_lo = lo - kClampMargin * (hi - lo), band_hi = hi + kClampMargin * (hi - lo);
  double worst = 0.0, first_order = 0.0;
  int checked = 0, clamped = 0;
  std::vector<Kernel> plain = kernels;
  set_plain_terms(plain);
  for (int j = 1; j < camera.height; j += 2)
    for (int i = 1; i < camera.width; i += 2) {
      const Ray ray = pixel_ray(camera, i, j);
      for (int sheet = 0; sheet < sheets; ++sheet) {
        const double z0 = s.image.depth_near + sheet * thickness, z1 = z0 + thickness;
        const auto integrand = [&](const std::vector<Kernel>& ks) {
          return [&](double t, double& w, double& v) {
            const Vec3 x = ray.origin + t * ray.direction;
            w = v = 0.0;
            for (const Kernel& k : ks) {
              const double g = weight_at(k, x);
              w += g, v += g * term_at(k, x);
            }
          };
        };
        double w, v, w_plain, v_plain;
        simpson2(integrand(kernels), z0, z1, 200, w, v);
        if (w < 1e-3 * thickness) continue;  // the tails, where the footprints' depth reach cuts
        simpson2(integrand(plain), z0, z1, 200, w_plain, v_plain);
        const double ratio = v / w;
        clamped += ratio < band_lo || ratio > band_hi;
        const double expected = std::clamp(ratio, band_lo, band_hi) * std::min(1.0, w / thickness);
        worst = std::max(worst, std::abs(s.at(sheet, i, j) - expected));
        first_order = std::max(first_order, std::abs(expected - v_plain / std::max(w_plain, thickness)));
        ++checked;
      }
    }
  std::printf(
      "composite slabs: %d pixel-sheets, %d clamped, worst error %.3g (range %.3g), first-order part %.3g\n",
      checked, clamped, worst, hi - lo, first_order);
  assert_true(checked > 200);
  assert_true(first_order > 0.03 * (hi - lo));
  assert_true(worst < 1e-7 * (hi - lo));
}

// 5. A linear field with exact gradients renders as the linear field: each sheet's value is the field at
// the weighted mean point of the pixel's slab, so it lies between the field at the slab's two ends (exact
// where the gradient is perpendicular to the view); and it agrees with reconstruct_at at the slab centre to
// within the field's change over half a sheet.
void test_composite_linear_field(void**) {
  const Camera camera = box_camera(30.0, 20.0, 64, 0.0, 0.0, 1.0);
  for (int perpendicular = 0; perpendicular < 2; ++perpendicular) {
    Vec3 g(0.7, -0.4, 1.1);
    const Vec3 d = camera.view.row(2).transpose();
    if (perpendicular) g -= g.dot(d) * d;
    const auto field = [&](const Vec3& x) { return 0.2 + g.dot(x); };
    const std::vector<Kernel> kernels = lattice(9, field, [&](const Vec3&) { return g; });
    const int sheets = 64;
    const Sheets s = composite_sheets(kernels, camera, sheets, 1e-4);
    const Reconstruction r = stored_reconstruction(kernels, {}, 1e-3);
    const double thickness = s.image.sheet_thickness;
    double worst_bracket = 0.0, worst_point = 0.0;
    int checked = 0;
    for (int j = 0; j < camera.height; j += 2)
      for (int i = 0; i < camera.width; i += 2)
        for (int sheet = 0; sheet < sheets; ++sheet) {
          const double z0 = s.image.depth_near + sheet * thickness, z1 = z0 + thickness;
          const Vec3 x0 = point_at(camera, i, j, z0), x1 = point_at(camera, i, j, z1);
          const Vec3 mid = 0.5 * (x0 + x1);
          // Inside the lattice, away from its boundary (where the weights sum to less than the thickness
          // the value fades by design).
          if ((mid.array() < 0.25).any() || (mid.array() > 0.75).any()) continue;
          const double v = s.at(sheet, i, j);
          const double f0 = field(x0), f1 = field(x1);
          worst_bracket = std::max(worst_bracket, std::max(std::min(f0, f1) - v, v - std::max(f0, f1)));
          worst_point = std::max(worst_point, std::abs(v - reconstruct_at(r, mid)));
          ++checked;
        }
    const double half_sheet = 0.5 * std::abs(g.dot(d)) * thickness;
    std::printf(
        "linear field (%s): %d pixel-sheets, outside the slab's range by %.3g, from reconstruct_at "
        "%.3g (half a sheet: %.3g)\n",
        perpendicular ? "perpendicular to the view" : "general", checked, worst_bracket, worst_point,
        half_sheet);
    assert_true(checked > 1000);
    assert_true(worst_bracket < 1e-9);
    assert_true(worst_point <= half_sheet + 1e-9);
  }
}

// 6. A smooth non-linear field (first-order terms from its exact gradients): the sheets agree with
// reconstruct_at at the slab centres up to the slab averaging (second order in the thickness) and the
// different truncations (render 1e-4 footprint, contract 1e-3).
void test_composite_against_reconstruct_at(void**) {
  const Camera camera = box_camera(50.0, 35.0, 64, 0.0, 0.0, 1.0);
  const auto field = [](const Vec3& x) {
    return std::sin(3.0 * x[0] + 1.0) * std::cos(2.0 * x[1]) + x[2] * x[2];
  };
  const auto gradient = [](const Vec3& x) {
    return Vec3(3.0 * std::cos(3.0 * x[0] + 1.0) * std::cos(2.0 * x[1]),
                -2.0 * std::sin(3.0 * x[0] + 1.0) * std::sin(2.0 * x[1]), 2.0 * x[2]);
  };
  const std::vector<Kernel> kernels = lattice(11, field, gradient);
  const int sheets = 256;
  const Sheets s = composite_sheets(kernels, camera, sheets, 1e-4);
  const Reconstruction r = stored_reconstruction(kernels, {}, 1e-3);
  double lo = HUGE_VAL, hi = -HUGE_VAL;
  for (const Kernel& k : kernels) lo = std::min(lo, k.value), hi = std::max(hi, k.value);
  const double thickness = s.image.sheet_thickness;
  double sum = 0.0, worst = 0.0, plain_sum = 0.0;
  int checked = 0;
  std::vector<Kernel> plain = kernels;
  set_plain_terms(plain);
  const Sheets p = composite_sheets(plain, camera, sheets, 1e-4);
  for (int j = 0; j < camera.height; j += 2)
    for (int i = 0; i < camera.width; i += 2)
      for (int sheet = 0; sheet < sheets; sheet += 3) {
        const Vec3 mid = point_at(camera, i, j, s.image.depth_near + (sheet + 0.5) * thickness);
        if ((mid.array() < 0.2).any() || (mid.array() > 0.8).any()) continue;
        const double expected = reconstruct_at(r, mid);
        const double e = std::abs(s.at(sheet, i, j) - expected);
        sum += e * e, worst = std::max(worst, e);
        const double ep = p.at(sheet, i, j) - expected;
        plain_sum += ep * ep;
        ++checked;
      }
  const double rms = std::sqrt(sum / checked), plain_rms = std::sqrt(plain_sum / checked);
  std::printf(
      "non-linear field: %d pixel-sheets, RMS %.3g, max %.3g from reconstruct_at (range %.3g); "
      "the plain sum's RMS %.3g\n",
      checked, rms, worst, hi - lo, plain_rms);
  assert_true(checked > 1000);
  assert_true(worst < 2e-3 * (hi - lo));
  assert_true(rms < 0.1 * plain_rms);
}

// 7. The contract's clamp: two kernels with values 0 and 1 and steep gradients; every sheet value lies
// within [-0.05, 1.05] (the fade only shrinks it towards 0), and the first-order terms reach the bounds.
void test_composite_clamp(void**) {
  const std::vector<Kernel> kernels = {
      make_kernel(Vec3(-0.5, 0, 0), Vec3(0.5, 0.4, 0.4), Mat3::Identity(), 2.0, 0.0, Vec3(-6.0, 3.0, 0.0)),
      make_kernel(Vec3(0.5, 0, 0), Vec3(0.5, 0.4, 0.4), Mat3::Identity(), 2.0, 1.0, Vec3(5.0, 0.0, -4.0))};
  const Camera camera = box_camera(20.0, 10.0, 48, 0.0);
  const Sheets s = composite_sheets(kernels, camera, 32, 1e-4);
  double lo = HUGE_VAL, hi = -HUGE_VAL;
  for (double v : s.values) lo = std::min(lo, v), hi = std::max(hi, v);
  std::printf("clamp: sheet values within [%.6g, %.6g]\n", lo, hi);
  assert_true(lo >= -kClampMargin - 1e-15 && hi <= 1.0 + kClampMargin + 1e-15);
  assert_true(lo < -kClampMargin + 1e-12 && hi > 1.0 + kClampMargin - 1e-12);
}

// 8. The normalised X-ray of a linear field perpendicular to the view direction (a lattice with exact
// gradients, orthographic) is the field along each ray, wherever the weight is non-negligible.
void test_xray_linear_field(void**) {
  const Camera camera = box_camera(30.0, 20.0, 64, 0.0, 0.0, 1.0);
  const Vec3 d = camera.view.row(2).transpose();
  Vec3 g(0.7, -0.4, 1.1);
  g -= g.dot(d) * d;
  const auto field = [&](const Vec3& x) { return 0.2 + g.dot(x); };
  const XrayImage image = render_xray(lattice(7, field, [&](const Vec3&) { return g; }), {}, camera, 1e-4, 2);
  const double peak = peak_weight(image);
  double worst = 0.0;
  int checked = 0;
  for (int j = 0; j < camera.height; ++j)
    for (int i = 0; i < camera.width; ++i) {
      const std::size_t v = std::size_t(j) * std::size_t(camera.width) + std::size_t(i);
      if (image.weight[v] < 1e-6 * peak) continue;
      worst =
          std::max(worst, std::abs(normalised_at(image, v, peak) - field(pixel_ray(camera, i, j).origin)));
      ++checked;
    }
  std::printf("linear X-ray: %d pixels, worst %.3g\n", checked, worst);
  assert_true(checked > 500);
  assert_true(worst < 1e-10);
}

}  // namespace

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_xray_orthographic_exact),
      cmocka_unit_test(test_xray_perspective_affine),
      cmocka_unit_test(test_xray_plain_terms),
      cmocka_unit_test(test_xray_linear_field),
      cmocka_unit_test(test_composite_slabs_exact),
      cmocka_unit_test(test_composite_linear_field),
      cmocka_unit_test(test_composite_against_reconstruct_at),
      cmocka_unit_test(test_composite_clamp),
  };
  return cmocka_run_group_tests(tests, nullptr, nullptr);
}
