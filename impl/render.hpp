// Software splatting (paper section 5): X-ray rendering with exact footprints of elliptical kernels.
#pragma once
#include <vector>

#include "large_array.hpp"
#include "triangulation.hpp"
#include "types.hpp"

namespace egk {

// Orbit camera. View coordinates (X, Y, Z) = view * (x - origin), rows r (right), u (up), d (away from
// the viewer); origin = target (orthographic) or the eye (perspective). Pixel coordinates (column, row),
// row 0 at the top, pixel (i, j) centred on (i + 0.5, j + 0.5):
//   orthographic: (W/2 + X/pixel_size, H/2 - Y/pixel_size), depth Z;
//   perspective:  (W/2 + focal X/Z, H/2 - focal Y/Z), depth Z (sheets are planes of constant Z).
struct Camera {
  Vec3 target = Vec3::Zero();
  Mat3 view = Mat3::Identity();  // rows r, u, d
  int width = 512, height = 512;
  double pixel_size = 1.0;  // orthographic: world length of a pixel; perspective: at the target's depth
  bool perspective = false;
  Vec3 eye = Vec3::Zero();  // perspective only
  double focal = 1.0;       // perspective: focal length in pixels
};

// A camera at azimuth/elevation (degrees; azimuth around +z from +x, elevation towards +z) looking at
// the centre of the points' bounding box, with the box's bounding sphere filling the shorter image side
// at zoom 1 (zoom 2 = twice as close). fov > 0 (degrees, vertical... of the shorter side) makes it a
// perspective camera at the distance where the sphere fills that field of view.
Camera orbit_camera(const std::vector<Vec3>& points, double azimuth, double elevation, int width, int height,
                    double zoom, double fov = 0.0);

// A kernel in ray space (see render_xray): pixel position, inverse 2x2 pixel covariance, footprint peak,
// extents, and the conditional depth distribution along each pixel's ray (mean depth + drift * offset,
// deviation depth_sigma). The kernel's first-order term (reconstruction contract, reconstruct.hpp R1)
// c + grad . (x - center) in ray space (offsets dc, dr from the kernel's pixel, dz from its depth) is
//   value + slope_column dc + slope_row dr + slope_depth (dz - drift . (dc, dr)),
// i.e. value + slope_column dc + slope_row dr at the pixel's conditional mean depth, and slope_depth per
// unit of depth along the ray from there (exact orthographic; perspective through the same local affine
// map as the footprint).
struct Projected {
  bool used = false;
  double column = 0, row = 0, i00 = 0, i01 = 0, i11 = 0, peak = 0, value = 0, half_column = 0, half_row = 0;
  double depth = 0, depth_sigma = 1, drift_column = 0, drift_row = 0, depth_lo = 0, depth_hi = 0;
  double slope_column = 0, slope_row = 0, slope_depth = 0;
  double column_step = 1;  // exp(-i00): the footprint's ratio between neighbouring columns changes by it
  double inverse_i00 = 1;  // 1 / i00
};
Projected project(const Kernel& kernel, const Camera& camera, double m2_max);

struct XrayImage {
  int width = 0, height = 0;
  double pixel_size = 1.0;
  LargeArray<double> weight;  // sum_k  integral along the ray of amp_k g_k
  // Unclipped: sum_k integral along the ray of amp_k g_k (c_k + grad_k . (x - x_k)). Clipped to a domain:
  // the reconstruction contract's field integrated over the ray's inside intervals, normalised in depth
  // bins (render_xray).
  LargeArray<double> value_sum;
  LargeArray<double> length;  // clipped to a domain: the length of the ray's inside intervals; else empty
};

// Each kernel's footprint is the line integral of amp * 0.25^q. With Sigma = R diag(a^2/(2 ln 4)) R^T, the
// map to "ray space" q = (column, row, Z) has Jacobian J at the kernel centre (exact for orthographic, the
// local affine approximation of EWA splatting for perspective), Sigma_ray = J V Sigma V^T J^T, A its 2x2
// pixel block, and F(p) = amp * obliquity * sqrt(2 pi det Sigma_ray / det A) exp(-p^T A^-1 p / 2), the
// obliquity |x - eye| / Z turning the integral over depth into one over ray length (1 orthographic).
// Evaluated at pixel centres, truncated where exp(...) < cutoff. The value channel integrates the kernel's
// first-order term too: along the ray the weight is a Gaussian in depth around the conditional mean m(p),
// so the integral of w_k (c_k + grad_k . (x - x_k)) is F(p) (c_k + grad_k . (m(p) - x_k)), exact for
// orthographic, with the footprint's local affine map for perspective (c = value, grad = 0: the paper's
// f_k F). Workers own stripes of rows; each pixel sums its kernels in index order (deterministic).
// Kernels flagged in skip, with amplitude 0, or (in perspective) not in front of the eye are left out.
//
// With a domain (ray_domain.hpp, made for this camera; ignored if not available) every integral is taken
// over the pixel's inside intervals only: along the ray the kernel's weight is F(p) times a normal
// density in depth (mean m(p), deviation depth_sigma), so over [t0, t1] it adds F [Phi(b) - Phi(a)] to
// the weight and F ([Phi(b) - Phi(a)] t(p) + slope_depth depth_sigma [phi(a) - phi(b)]) to the value,
// a, b = (t0, t1 - m(p)) / depth_sigma, t(p) the term at m(p) (render_composite's slab integrals). In
// depth the kernel ends with its truncation ellipsoid (m2(p) + ((z - m(p)) / depth_sigma)^2 <= m2_max):
// where the ray's chord through it lies inside one interval the kernel adds what it adds unclipped, where
// it meets none nothing, and the CDF is evaluated only at interval ends within the chord. Deterministic
// and independent of the thread count as unclipped. Without a domain (or with one not available) the
// result is the unclipped one, bit for bit; so is a domain that holds every kernel's chord.
struct RayDomain;
XrayImage render_xray(const std::vector<Kernel>& kernels, const std::vector<char>& skip, const Camera& camera,
                      double cutoff, unsigned threads, const RayDomain* domain = nullptr);

// Transfer function: piecewise-linear colour (rgb in [0,1]) and opacity (per unit length
// `opacity_length`) over absolute values, between control points sorted by value.
struct TransferFunction {
  struct Point {
    double value, r, g, b, a;
  };
  std::vector<Point> points;
  double opacity_length = 1.0;  // the length over which opacity a applies (slab correction)
  void lookup(double v, double rgba[4]) const;
};

struct CompositeSettings {
  int sheets = 128;      // image-aligned sheets between the nearest and farthest kernel extent
  double cutoff = 1e-4;  // footprint truncation, as for X-ray
  bool shading = true;   // Phong with a headlight on the per-pixel gradient
  unsigned threads = 1;
  // If set, receives every sheet's per-pixel value v (the one classified), sheet-major: sheet s, pixel
  // (i, j) at s * width * height + j * width + i. For tests and probes.
  std::vector<double>* sample_values = nullptr;
};

struct CompositeImage {
  int width = 0, height = 0;
  double pixel_size = 1.0;
  std::vector<float> rgba;         // premultiplied, front-to-back composited, row 0 at the top
  std::vector<double> weight_sum;  // sum over sheets of the slab weights (= the X-ray weight)
  double sheet_thickness = 0.0;
  // View depth of the first sheet's near side: sheet s spans [depth_near + s t, depth_near + (s + 1) t],
  // t = sheet_thickness.
  double depth_near = 0.0;
};

// Sheet-buffer splatting: kernel k adds to sheet [z0, z1] at pixel p its exact slab integral
//   W_k = F_k(p) [Phi(u1) - Phi(u0)],  u0 = (z0 - mu(p))/s, u1 = (z1 - mu(p))/s,
//   mu(p) = z_k + b^T A^-1 (p - p_k), s^2 = c - b^T A^-1 b
// (docs/rendering.md), so the sheets of one kernel add up to its X-ray footprint, and the slab integral of
// its first-order term w_k (c_k + grad_k . (x - x_k)),
//   V_k = W_k t_k(p) + F_k(p) slope_depth s [phi(u0) - phi(u1)],  t_k(p) the term at mu(p).
// Each sheet's value is the reconstruction contract's field over the slab, clamped as the contract says
// (reconstruct.hpp: [lo - 0.05 (hi - lo), hi + 0.05 (hi - lo)] over the kernels not flagged duplicate or
// ghost point), faded where the kernels sum to less than 1:
//   v = clamp(V / W) min(1, W / thickness)      (V, W the sums over the kernels; 0 where W = 0)
// — the paper's normalisation (section 5) where the kernels sum to 1 or more — then classified, shaded
// and composited front to back with opacity corrected for the thickness, alpha' = 1 - (1 -
// alpha)^(thickness/opacity_length).
CompositeImage render_composite(const std::vector<Kernel>& kernels, const std::vector<char>& skip,
                                const Camera& camera, const TransferFunction& transfer,
                                const CompositeSettings& settings);

// A rendered image as egk_render makes it: the camera of the settings (orbit around the kernel centres,
// then target and extent), the X-ray channels or the composite, and the background for RGBA output.
// A pixel's normalised value (the field's mean along the ray: value / weight, or with a domain value /
// inside length) is defined where its weight exceeds this fraction of the image's peak weight, 0
// elsewhere.
constexpr double kNormalisedWeightFloor = 1e-12;
// The image's peak weight, and the normalised value of pixel v given it.
double peak_weight(const XrayImage& image);
inline double normalised_at(const XrayImage& image, std::size_t v, double peak) {
  if (!(image.weight[v] > kNormalisedWeightFloor * peak)) return 0.0;
  if (!image.length.empty()) return image.length[v] > 0.0 ? image.value_sum[v] / image.length[v] : 0.0;
  return image.value_sum[v] / image.weight[v];
}

struct RenderedImage {
  XrayImage image;           // X-ray channels (composite: the weight only)
  CompositeImage composite;  // composite mode
  bool is_composite = false;
  Vec3 background = Vec3::Zero();
  Camera camera;
};

struct RenderSettings;
// Renders the kernels whose `skip` entry is false (settings checked here; throws Error).
RenderedImage render(const std::vector<Kernel>& kernels, const std::vector<char>& skip,
                     const RenderSettings& settings);
// The same, the X-ray clipped to the mesh `tets` over the kernels' centres (a fit's tetrahedra): its
// boundary (mesh_boundary) rasterized for the camera (ray_domain), the X-ray integrated inside only.
// Empty tets, the composite mode (not clipped), or a perspective camera whose eye plane meets the mesh
// (ray_domain: not available) render as without a mesh.
RenderedImage render(const std::vector<Kernel>& kernels, const std::vector<char>& skip,
                     const RenderSettings& settings, const std::vector<Tet>& tets);
// The same with that mesh's boundary already made (mesh_boundary of the kernels and tets; may be null).
struct Boundary;
RenderedImage render(const std::vector<Kernel>& kernels, const std::vector<char>& skip,
                     const RenderSettings& settings, const std::vector<Tet>& tets, const Boundary* boundary);

// 8-bit RGBA, row 0 at the top, rows `stride` bytes apart. Composite: the colour over the background,
// alpha the accumulated opacity. X-ray: the normalised value (normalised_at, where the weight exceeds
// 1e-12 of its peak) mapped over its range through viridis, the background elsewhere, alpha 255.
void copy_rgba8(const RenderedImage& rendered, unsigned char* out, std::size_t stride);

}  // namespace egk
