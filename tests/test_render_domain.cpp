// C++ unit tests of the X-ray clipped to the mesh (impl/ray_domain, render_xray with a RayDomain): the
// mesh's boundary, the per-pixel inside intervals against chords traced through every tetrahedron
// (watertight at shared edges and vertices, silhouettes, orthographic and perspective), the clipped
// channels against quadrature along the rays' inside segments, bit-identity without a domain and where
// the domain holds every kernel, thread-count independence, and rays that miss the mesh.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <random>
#include <vector>

#include "ray_domain.hpp"
#include "render.hpp"
#include "settings.hpp"
#include "triangulation.hpp"

// cmocka last: its macros clash with the C++ standard headers.
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
extern "C" {  // Debian's cmocka.h closes its own extern "C" block before the declarations
#include <cmocka.h>
}

using namespace egk;

namespace {

// A grid of n^3 cubes of side h from `corner`, each cube split into 6 tetrahedra around its main
// diagonal (conforming without alternation).
struct Mesh {
  std::vector<Vec3> points;
  std::vector<Tet> tets;
};
Mesh cube_mesh(int n, double h, const Vec3& corner) {
  Mesh m;
  const auto index = [n](int i, int j, int k) { return Index((k * (n + 1) + j) * (n + 1) + i); };
  for (int k = 0; k <= n; ++k)
    for (int j = 0; j <= n; ++j)
      for (int i = 0; i <= n; ++i) m.points.push_back(corner + h * Vec3(i, j, k));
  static const int kPermutations[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i)
        for (const auto& p : kPermutations) {
          int at[3] = {i, j, k};
          Tet t;
          t[0] = index(at[0], at[1], at[2]);
          for (int s = 0; s < 3; ++s) {
            ++at[p[s]];
            t[std::size_t(s + 1)] = index(at[0], at[1], at[2]);
          }
          m.tets.push_back(t);
        }
  return m;
}

// An L-shaped mesh (non-convex: rays enter and leave twice) from the library's 5-tetrahedra split of a
// 4 x 4 x 2 grid with one quadrant of cells removed, and a flat tetrahedron of twin indices added.
Mesh l_mesh() {
  Mesh m;
  const int nx = 5, ny = 5, nz = 3;
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) m.points.push_back(Vec3(0.5 * i, 0.5 * j, 0.5 * k));
  for (const Tet& t : structured_tetrahedra(nx, ny, nz)) {
    Vec3 c = Vec3::Zero();
    for (Index v : t) c += 0.25 * m.points[std::size_t(v)];
    if (c[0] > 1.0 && c[1] > 1.0) continue;  // the removed quadrant
    m.tets.push_back(t);
  }
  m.tets.push_back({0, 0, 1, 5});  // flat: ignored
  return m;
}

// The ray of pixel (i, j) in depth Z: x(Z) = a + Z b (b = the view axis for orthographic, the direction
// with unit view depth for perspective).
void pixel_ray(const Camera& camera, int i, int j, Vec3& a, Vec3& b) {
  const double dc = i + 0.5 - 0.5 * camera.width, dr = j + 0.5 - 0.5 * camera.height;
  if (camera.perspective) {
    a = camera.eye;
    b = camera.view.transpose() * Vec3(dc / camera.focal, -dr / camera.focal, 1.0);
  } else {
    a = camera.target + camera.view.transpose() * Vec3(dc * camera.pixel_size, -dr * camera.pixel_size, 0.0);
    b = camera.view.row(2).transpose();
  }
}

// The ray's segments [Z0, Z1] inside each tetrahedron, from the barycentric coordinates along it
// (independent of the rasterizer).
std::vector<std::pair<double, double>> traced_segments(const Mesh& m, const Vec3& a, const Vec3& b,
                                                       double z_min) {
  std::vector<std::pair<double, double>> out;
  for (const Tet& t : m.tets) {
    const Vec3 p0 = m.points[std::size_t(t[0])];
    Mat3 e;
    e << m.points[std::size_t(t[1])] - p0, m.points[std::size_t(t[2])] - p0, m.points[std::size_t(t[3])] - p0;
    if (!(std::abs(e.determinant()) > 1e-12)) continue;
    const Mat3 inverse = e.inverse();
    const Vec3 alpha = inverse * (a - p0), beta = inverse * b;
    double lo = z_min, hi = HUGE_VAL;
    bool empty = false;
    const auto clip = [&](double u, double w) {  // u + w Z >= 0
      if (w > 0.0)
        lo = std::max(lo, -u / w);
      else if (w < 0.0)
        hi = std::min(hi, -u / w);
      else if (u < 0.0)
        empty = true;
    };
    for (int k = 0; k < 3; ++k) clip(alpha[k], beta[k]);
    clip(1.0 - alpha.sum(), -beta.sum());
    if (!empty && hi > lo) out.push_back({lo, hi});
  }
  return out;
}

double interval_length(const RayDomain& d, std::size_t v) {
  double length = 0.0;
  for (std::size_t n = d.offsets[v]; n < d.offsets[v + 1]; ++n) {
    assert_true(d.bounds[2 * n + 1] > d.bounds[2 * n]);
    if (n > d.offsets[v]) assert_true(d.bounds[2 * n] > d.bounds[2 * n - 1]);  // sorted, disjoint
    length += d.bounds[2 * n + 1] - d.bounds[2 * n];
  }
  return length;
}

// The largest |L - traced chord| over the image, relative to `scale`.
double chord_error(const Mesh& m, const Camera& camera, unsigned threads, int* hits = nullptr) {
  const RayDomain d = ray_domain(mesh_boundary(m.points, m.tets), camera, threads);
  assert_true(d.available);
  double worst = 0.0;
  int inside = 0;
  for (int j = 0; j < camera.height; ++j)
    for (int i = 0; i < camera.width; ++i) {
      Vec3 a, b;
      pixel_ray(camera, i, j, a, b);
      double traced = 0.0;
      for (const auto& [z0, z1] : traced_segments(m, a, b, camera.perspective ? 0.0 : -HUGE_VAL))
        traced += z1 - z0;
      const double length = interval_length(d, std::size_t(j) * std::size_t(camera.width) + std::size_t(i));
      worst = std::max(worst, std::abs(length - traced));
      inside += traced > 0.0;
    }
  if (hits) *hits = inside;
  return worst;
}

Camera axis_camera(const Vec3& target, int size, double pixel_size, int axis) {
  Camera c;
  c.width = c.height = size;
  c.pixel_size = pixel_size;
  c.target = target;
  static const int kRight[3] = {1, 2, 0}, kUp[3] = {2, 0, 1};
  c.view = Mat3::Zero();
  c.view(0, kRight[axis]) = 1.0;
  c.view(1, kUp[axis]) = 1.0;
  c.view(2, axis) = 1.0;  // right-handed: r x u = d
  return c;
}

}  // namespace

// 1. The boundary of a 3^3 grid of cubes in 6 tetrahedra: 6 x 9 x 2 faces, closed and outward (the
// divergence theorem gives the volume), whatever the tetrahedra's orientation.
void test_boundary_cube(void**) {
  Mesh m = cube_mesh(3, 1.0, Vec3(0.5, -1.0, 2.0));
  for (std::size_t t = 0; t < m.tets.size(); t += 2) std::swap(m.tets[t][0], m.tets[t][1]);  // mixed
  m.tets.push_back({0, 1, 1, 2});  // a repeated index: ignored
  const Boundary b = mesh_boundary(m.points, m.tets);
  assert_int_equal(b.faces.size(), 108);
  double volume = 0.0;
  Vec3 area = Vec3::Zero();
  for (const auto& f : b.faces) {
    const Vec3 &p = b.points[std::size_t(f[0])], &q = b.points[std::size_t(f[1])],
               &r = b.points[std::size_t(f[2])];
    volume += p.dot(q.cross(r)) / 6.0;
    area += 0.5 * (q - p).cross(r - p);
  }
  assert_true(std::abs(volume - 27.0) < 1e-12);
  assert_true(area.norm() < 1e-12);
}

// 2. Watertight: axis-aligned views with the vertices on pixel centres (every centre of the cube's face
// lies on a face diagonal, an edge or a vertex shared by up to 6 triangles) and on pixel corners; the
// inside length is the cube's depth inside its outline, 0 outside, and on the outline (a silhouette of
// faces seen edge-on) either.
void test_watertight_on_edges(void**) {
  const Mesh m = cube_mesh(4, 1.0, Vec3(-2.0, -2.0, -2.0));
  for (int axis = 0; axis < 3; ++axis)
    for (double shift : {0.0, 0.25, 0.125}) {  // pixel 0.5: vertices on corners, centres, half-way
      const Camera camera = axis_camera(Vec3(shift, shift, shift), 24, 0.5, axis);
      const RayDomain d = ray_domain(mesh_boundary(m.points, m.tets), camera, 2);
      assert_true(d.available);
      int counted = 0;
      for (int j = 0; j < camera.height; ++j)
        for (int i = 0; i < camera.width; ++i) {
          const double x = (i + 0.5 - 12.0) * 0.5 + shift, y = -(j + 0.5 - 12.0) * 0.5 + shift;
          const double length = interval_length(d, std::size_t(j) * 24 + std::size_t(i));
          const bool in = std::abs(x) < 2.0 && std::abs(y) < 2.0;
          const bool on = std::abs(x) <= 2.0 && std::abs(y) <= 2.0 && !in;
          if (on) {
            assert_true(length == 0.0 || std::abs(length - 4.0) < 1e-12);
          } else {
            assert_true(std::abs(length - (in ? 4.0 : 0.0)) < 1e-12);
            counted += in;
          }
        }
      assert_true(counted >= 49);
    }
}

// 3. The inside length against the chords traced through every tetrahedron, random orthographic and
// perspective views of the cube grid and of the L-shaped mesh (silhouettes, two intervals per ray).
void test_chords_random_views(void**) {
  const Mesh cube = cube_mesh(3, 1.0, Vec3(0.5, -1.0, 2.0));
  const Mesh l = l_mesh();
  std::mt19937 random(7);
  std::uniform_real_distribution<double> angle(-180.0, 180.0), elevation(-80.0, 80.0);
  for (int view = 0; view < 12; ++view) {
    const Mesh& m = view % 2 ? l : cube;
    const double fov = view % 3 == 0 ? 0.0 : 10.0 + 15.0 * (view % 4);
    const Camera camera = orbit_camera(m.points, angle(random), elevation(random), 40, 32, 1.3, fov);
    int hits = 0;
    const double error = chord_error(m, camera, 2, &hits);
    std::printf("view %d (%s, fov %.0f): |L - chord| at most %.3g, %d rays inside\n", view,
                view % 2 ? "L" : "cube", fov, error, hits);
    assert_true(hits > 200);
    assert_true(error < 1e-6);
  }
}

namespace {

Kernel make_kernel(const Vec3& center, const Vec3& axes, const Eigen::Quaterniond& q, double amplitude,
                   double coefficient, const Vec3& gradient) {
  Kernel k;
  k.center = center;
  k.axes = axes;
  k.rotation = q.normalized().toRotationMatrix();
  k.amplitude = amplitude;
  k.value = k.coefficient = coefficient;
  k.gradient = gradient;
  return k;
}

// Kernels inside, across the boundary and outside the 2 x 2 x 2 cube [0, 2]^3 (and the L mesh).
std::vector<Kernel> test_kernels() {
  return {make_kernel(Vec3(1.0, 1.0, 1.0), Vec3(0.6, 0.4, 0.3), Eigen::Quaterniond(1, 0.2, 0.1, 0.3), 1.0,
                      2.0, Vec3(0.5, -1.0, 0.25)),
          make_kernel(Vec3(0.1, 1.2, 0.9), Vec3(0.5, 0.35, 0.25), Eigen::Quaterniond(0.7, -0.3, 0.5, 0.1),
                      0.8, -1.0, Vec3(1.5, 0.3, -0.7)),
          make_kernel(Vec3(1.9, 1.95, 0.2), Vec3(0.45, 0.45, 0.2), Eigen::Quaterniond(0.3, 0.9, 0.1, -0.2),
                      1.3, 0.5, Vec3(-0.4, 0.8, 1.1)),
          make_kernel(Vec3(2.4, 0.8, 1.5), Vec3(0.4, 0.3, 0.3), Eigen::Quaterniond(1, 0, 0, 0), 1.0, 3.0,
                      Vec3::Zero())};
}

// Composite Simpson of sum_k w_k (1, c_k + grad_k . (x - x_k)) |b| over [z0, z1] of the ray a + Z b.
void ray_quadrature(const std::vector<Kernel>& kernels, const Vec3& a, const Vec3& b, double z0, double z1,
                    double& weight, double& value) {
  const int n = 600;
  const double h = (z1 - z0) / n, speed = b.norm();
  weight = value = 0.0;
  for (int s = 0; s <= n; ++s) {
    const double factor = (s == 0 || s == n ? 1.0 : (s % 2 ? 4.0 : 2.0)) * h / 3.0 * speed;
    const Vec3 x = a + (z0 + s * h) * b;
    for (const Kernel& k : kernels) {
      const Vec3 d = x - k.center;
      const double w = k.amplitude * std::exp(-std::log(4.0) * d.dot(quadric_of(k) * d));
      weight += factor * w;
      value += factor * w * (k.coefficient + k.gradient.dot(d));
    }
  }
}

// Kernels carrying the linear field f(x) = 1.5 + slope . x exactly (coefficient f(center), gradient
// slope), or with slope 0 the constant 1.5: those of test_kernels(), or (dense) spheres of semi-axis 0.3
// on a lattice of spacing 0.25 over [-0.25, 2.25]^3, which covers the cube and the L mesh.
std::vector<Kernel> linear_field_kernels(const Vec3& slope, bool dense = false) {
  std::vector<Kernel> kernels = test_kernels();
  if (dense) {
    kernels.clear();
    for (int x = 0; x < 11; ++x)
      for (int y = 0; y < 11; ++y)
        for (int z = 0; z < 11; ++z)
          kernels.push_back(make_kernel(Vec3(x, y, z) * 0.25 - Vec3::Constant(0.25), Vec3::Constant(0.3),
                                        Eigen::Quaterniond(1, 0, 0, 0), 1.0, 0.0, Vec3::Zero()));
  }
  for (Kernel& k : kernels) {
    k.value = k.coefficient = 1.5 + slope.dot(k.center);
    k.gradient = slope;
  }
  return kernels;
}

struct ClippedErrors {
  double weight = 0.0;         // largest |weight - quadrature| / peak weight
  double constant = 0.0;       // constant field: largest |value - 1.5 L| / (1.5 max L), L the traced length
  double length = 0.0;         // largest |length channel - L| / max L
  double linear = 0.0;         // linear field, dense kernels: largest |value - integral of f| / its peak
  double sum_deviation = 0.0;  // dense kernels: largest |weight / L - 1| (their weights' sum against 1)
};

// The clipped channels against the traced inside segments: the weight against quadrature of sum_k w_k,
// the value of a constant field against its exact integral (the depth bins' normalisation makes it exact),
// and, for dense kernels, the value of a linear field against its exact integral, with how far their
// weights' sum is from 1 (what an unnormalised integral of the field would be off by).
ClippedErrors clipped_errors(const Mesh& m, const Camera& camera) {
  const Vec3 slope(0.4, -0.3, 0.5);
  const std::vector<Kernel> constant = linear_field_kernels(Vec3::Zero()),
                            linear = linear_field_kernels(slope), dense = linear_field_kernels(slope, true);
  const RayDomain d = ray_domain(mesh_boundary(m.points, m.tets), camera, 2);
  assert_true(d.available);
  const XrayImage flat = render_xray(constant, {}, camera, 1e-12, 2, &d);
  const XrayImage sloped = render_xray(linear, {}, camera, 1e-12, 2, &d);
  const XrayImage dense_image = render_xray(dense, {}, camera, 1e-4, 2, &d);
  assert_true(flat.weight == sloped.weight);
  const std::size_t pixels = flat.weight.size();
  std::vector<double> weight(pixels), length(pixels), exact(pixels);
  for (int j = 0; j < camera.height; ++j)
    for (int i = 0; i < camera.width; ++i) {
      Vec3 a, b;
      pixel_ray(camera, i, j, a, b);
      const std::size_t v = std::size_t(j) * std::size_t(camera.width) + std::size_t(i);
      for (const auto& [z0, z1] : traced_segments(m, a, b, camera.perspective ? 0.0 : -HUGE_VAL)) {
        double sw, sv;
        ray_quadrature(linear, a, b, z0, z1, sw, sv);
        weight[v] += sw;
        const double ray_length = (z1 - z0) * b.norm();
        length[v] += ray_length;
        exact[v] += ray_length * (1.5 + slope.dot(a + 0.5 * (z0 + z1) * b));
      }
    }
  const auto peak = [](const auto& x) {
    double p = 0.0;
    for (double e : x) p = std::max(p, std::abs(e));
    return p;
  };
  const double weight_peak = peak(flat.weight), length_peak = peak(length), exact_peak = peak(exact);
  assert_true(weight_peak > 0.0 && length_peak > 0.0);
  ClippedErrors e;
  for (std::size_t v = 0; v < pixels; ++v) {
    e.weight = std::max(e.weight, std::abs(flat.weight[v] - weight[v]) / weight_peak);
    e.length = std::max(e.length, std::abs(flat.length[v] - length[v]) / length_peak);
    if (!(flat.weight[v] > 1e-9 * weight_peak)) continue;  // no kernel reaches the ray
    e.constant = std::max(e.constant, std::abs(flat.value_sum[v] - 1.5 * length[v]) / (1.5 * length_peak));
    e.linear = std::max(e.linear, std::abs(dense_image.value_sum[v] - exact[v]) / exact_peak);
    if (length[v] > 0.1 * length_peak)
      e.sum_deviation = std::max(e.sum_deviation, std::abs(dense_image.weight[v] / length[v] - 1.0));
  }
  return e;
}

}  // namespace

// 4. Clipped X-ray against the rays' traced inside segments: the weight channel is the quadrature of
// sum_k w_k (exact for orthographic; perspective within the footprint's local affine approximation, whose
// error is first order in the field of view, as unclipped: tests/test_render_terms.cpp); the length
// channel is the traced length; the value channel of a constant field is that constant times the length
// (whatever the weights sum to); and that of a linear field carried by dense kernels is within 1.2e-3 of its
// exact integral (measured ≤ 7.5e-4 of its peak) although their weights sum to 5 or more along the rays.
void test_clipped_against_quadrature(void**) {
  const Mesh cube = cube_mesh(2, 1.0, Vec3::Zero());
  const Mesh l = l_mesh();
  std::mt19937 random(11);
  std::uniform_real_distribution<double> angle(-180.0, 180.0), elevation(-80.0, 80.0);
  for (int view = 0; view < 8; ++view) {
    const Mesh& m = view % 2 ? l : cube;
    const double fov = view < 4 ? 0.0 : 5.0 * (view - 3);
    std::vector<Vec3> frame = m.points;
    frame.push_back(Vec3(2.8, 0.8, 1.5));
    frame.push_back(Vec3(-0.5, 1.0, 1.0));
    const Camera camera = orbit_camera(frame, angle(random), elevation(random), 36, 30, 1.0, fov);
    const ClippedErrors e = clipped_errors(m, camera);
    std::printf(
        "clipped, view %d (%s, fov %.0f): of the peaks, weight error %.3g, length %.3g, constant field %.3g, "
        "linear field %.3g (weight / length off 1 by up to %.3g)\n",
        view, view % 2 ? "L" : "cube", fov, e.weight, e.length, e.constant, e.linear, e.sum_deviation);
    assert_true(e.length < 1e-12);
    assert_true(e.constant < 1e-12);
    assert_true(e.linear < 1.2e-3 && e.sum_deviation > 0.1);
    if (fov == 0.0)
      assert_true(e.weight < 1e-8);
    else
      assert_true(e.weight < 2e-3 * fov);
  }
}

// 5. Without a domain, or with one not available, the X-ray is the unclipped one bit for bit; with a mesh
// that holds every kernel's reach on every ray the weight is the unclipped weight (to rounding: it is
// summed over the depth nodes); render() without tets is render() with none.
void test_unclipped_bit_identical(void**) {
  const std::vector<Kernel> kernels = test_kernels();
  for (double fov : {0.0, 20.0}) {
    const Camera camera = orbit_camera({Vec3::Zero(), Vec3(2, 2, 2)}, 25.0, 35.0, 40, 40, 1.0, fov);
    const XrayImage plain = render_xray(kernels, {}, camera, 1e-4, 2);
    const XrayImage none = render_xray(kernels, {}, camera, 1e-4, 2, nullptr);
    RayDomain unavailable;
    const XrayImage off = render_xray(kernels, {}, camera, 1e-4, 2, &unavailable);
    const Mesh big = cube_mesh(1, 40.0, Vec3(-19.0, -19.0, -19.0));  // the eye at 14 units is inside: fov 0
    const RayDomain all = ray_domain(mesh_boundary(big.points, big.tets), camera, 2);
    assert_true(all.available == !camera.perspective);
    const XrayImage clipped = render_xray(kernels, {}, camera, 1e-4, 2, &all);
    assert_true(plain.weight == none.weight && plain.value_sum == none.value_sum);
    assert_true(plain.weight == off.weight && plain.value_sum == off.value_sum);
    assert_true(plain.length.empty() && off.length.empty());
    if (!all.available) continue;
    assert_true(clipped.length.size() == plain.weight.size());
    for (std::size_t v = 0; v < plain.weight.size(); ++v)
      assert_true(std::abs(clipped.weight[v] - plain.weight[v]) <= 1e-13 * plain.weight[v]);
  }
  RenderSettings settings;
  settings.width = settings.height = 48;
  const std::vector<char> keep(kernels.size(), 0);
  const RenderedImage a = render(kernels, keep, settings);
  const RenderedImage b = render(kernels, keep, settings, std::vector<Tet>());
  assert_true(a.image.weight == b.image.weight && a.image.value_sum == b.image.value_sum);
  // With the cube's tets, render() clips (the kernel outside loses its weight).
  const Mesh cube = cube_mesh(2, 1.0, Vec3::Zero());
  std::vector<Kernel> on_points(cube.points.size(), kernels[0]);
  for (std::size_t i = 0; i < on_points.size(); ++i) on_points[i].center = cube.points[i];
  on_points.push_back(kernels[3]);  // outside the cube
  const std::vector<char> none_skipped(on_points.size(), 0);
  const RenderedImage unclipped = render(on_points, none_skipped, settings);
  const RenderedImage clipped = render(on_points, none_skipped, settings, cube.tets);
  double all = 0.0, inside = 0.0;
  for (std::size_t v = 0; v < unclipped.image.weight.size(); ++v)
    all += unclipped.image.weight[v], inside += clipped.image.weight[v];
  assert_true(inside < 0.8 * all && inside > 0.2 * all);
}

// 5b. The clipped value's node means are clamped to the contract's band, [lo - 0.05 (hi - lo), hi + 0.05
// (hi - lo)] over the kernels' values: a kernel whose slope carries its term far beyond the values gives
// an unclipped mean (value / weight, not clamped) above the band, and a clipped one within it.
void test_value_clamp(void**) {
  const Mesh cube = cube_mesh(2, 1.0, Vec3::Zero());
  const std::vector<Kernel> kernels = {
      make_kernel(Vec3(1.2, 1.0, 1.0), Vec3(0.6, 0.6, 0.6), Eigen::Quaterniond(1, 0, 0, 0), 1.0, 1.0,
                  Vec3(4.0, 0.0, 0.0)),
      make_kernel(Vec3(0.5, 1.0, 1.0), Vec3(0.6, 0.6, 0.6), Eigen::Quaterniond(1, 0, 0, 0), 1.0, 0.0,
                  Vec3::Zero())};
  const Camera camera = orbit_camera(cube.points, 90.0, 10.0, 48, 48, 1.0);
  const RayDomain d = ray_domain(mesh_boundary(cube.points, cube.tets), camera, 2);
  const XrayImage clipped = render_xray(kernels, {}, camera, 1e-4, 2, &d);
  const XrayImage whole = render_xray(kernels, {}, camera, 1e-4, 2);
  const double peak = peak_weight(whole), peak_clipped = peak_weight(clipped);
  double highest_whole = -HUGE_VAL, highest = -HUGE_VAL, lowest = HUGE_VAL;
  for (std::size_t v = 0; v < clipped.weight.size(); ++v) {
    highest_whole = std::max(highest_whole, normalised_at(whole, v, peak));
    if (!(clipped.weight[v] > 1e-9 * peak_clipped)) continue;
    highest = std::max(highest, normalised_at(clipped, v, peak_clipped));
    lowest = std::min(lowest, normalised_at(clipped, v, peak_clipped));
  }
  std::printf("clamp: unclipped mean up to %.3g; clipped means in [%.3g, %.3g]\n", highest_whole, lowest,
              highest);
  assert_true(highest_whole > 1.5);
  assert_true(highest <= 1.05 + 1e-12 && lowest >= -0.05 - 1e-12);
  assert_true(highest > 1.0);  // the band's top is reached: the clamp acts
}

// 6. The clipped image and the domain do not depend on the thread count (an image of 29 bands, so that
// the workers take them in turn).
void test_threads(void**) {
  const Mesh l = l_mesh();
  const std::vector<Kernel> kernels = test_kernels();
  for (double fov : {0.0, 30.0}) {
    const Camera camera = orbit_camera(l.points, 40.0, 25.0, 190, 230, 1.0, fov);
    const Boundary boundary = mesh_boundary(l.points, l.tets);
    const RayDomain one = ray_domain(boundary, camera, 1);
    const XrayImage reference = render_xray(kernels, {}, camera, 1e-4, 1, &one);
    for (unsigned threads : {2u, 3u, 5u, 16u}) {
      const RayDomain d = ray_domain(boundary, camera, threads);
      assert_true(d.offsets == one.offsets && d.bounds == one.bounds);
      const XrayImage image = render_xray(kernels, {}, camera, 1e-4, threads, &d);
      assert_true(image.weight == reference.weight && image.value_sum == reference.value_sum &&
                  image.length == reference.length);
    }
  }
}

// 7. Rays that miss the mesh get nothing, though a kernel outside it covers them; a perspective eye
// inside the mesh leaves the domain unavailable.
void test_miss_and_eye_inside(void**) {
  const Mesh cube = cube_mesh(2, 1.0, Vec3::Zero());
  const std::vector<Kernel> kernels = test_kernels();
  Camera camera = axis_camera(Vec3(3.2, 1.0, 1.0), 32, 0.03, 0);  // looking along x beside the cube
  camera.view << 0, 0, 1, 1, 0, 0, 0, 1, 0;                       // right z, up x, along y
  const RayDomain d = ray_domain(mesh_boundary(cube.points, cube.tets), camera, 2);
  assert_true(d.available);
  assert_true(d.offsets.back() == 0);
  const XrayImage unclipped = render_xray(kernels, {}, camera, 1e-4, 2);
  const XrayImage clipped = render_xray(kernels, {}, camera, 1e-4, 2, &d);
  assert_true(peak_weight(unclipped) > 0.1);
  for (std::size_t v = 0; v < clipped.weight.size(); ++v)
    assert_true(clipped.weight[v] == 0.0 && clipped.value_sum[v] == 0.0);
  Camera inside = orbit_camera(cube.points, 30.0, 20.0, 16, 16, 1.0, 40.0);
  inside.eye = Vec3(1.0, 1.1, 0.9);
  assert_false(ray_domain(mesh_boundary(cube.points, cube.tets), inside, 2).available);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_boundary_cube),
      cmocka_unit_test(test_watertight_on_edges),
      cmocka_unit_test(test_chords_random_views),
      cmocka_unit_test(test_clipped_against_quadrature),
      cmocka_unit_test(test_unclipped_bit_identical),
      cmocka_unit_test(test_threads),
      cmocka_unit_test(test_value_clamp),
      cmocka_unit_test(test_miss_and_eye_inside),
  };
  return cmocka_run_group_tests(tests, nullptr, nullptr);
}
