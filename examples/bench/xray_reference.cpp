// Rendering fidelity of the kernel X-ray (impl/render.cpp) against exact X-rays of the same data.
//
//   egk_xray_reference DATA_DIR [--size N] [--threads N] [--dataset bluntfin|comb] [--study]
//   egk_xray_reference DATA_DIR --timing [--repeats N] [--mode xray|composite]
//
// For each dataset (Blunt Fin, Combustion: read through the C API, fitted with egk's defaults: cells,
// ghosts, refined amplitudes, interpolating first-order terms) and each analytic field of
// examples/bench/reconstruct_probe.cpp (wave, blob; values at the points set with egk_ensemble_set_values,
// which computes the terms again), one orthographic camera (the egk render default: azimuth 30,
// elevation 20, zoom 1, N x N pixels) and, per pixel ray through the pixel centre:
//   (a) linear:    the exact X-ray of the piecewise-linear interpolant in the fit's tetrahedra (the grid's
//                  hexahedra split into 5): per tetrahedron the ray's entry and exit from its barycentric
//                  coordinates, the integral of the linear function over the segment in closed form;
//   (b) reference: the X-ray of the analytic field over the same segments (Gauss-Legendre, 4 nodes per
//                  piece of at most 1/100 of the box's shortest side);
//   (c) kernels:   render_xray of the ensemble clipped to the mesh (value and weight channels, cutoff
//                  1e-3 as egk render): the library's ray domain (impl/ray_domain.hpp: the mesh's boundary
//                  rasterized per pixel into inside intervals), what egk::render gives an ensemble with
//                  a mesh.
// Two X-ray quantities are compared, each with PSNR = 10 log10(peak^2 / MSE), peak = max |reference|:
//   integral: I(p) = the line integral of f through the mesh (zero outside). Kernels: the value channel,
//             clipped: the contract's field integrated over the ray's inside intervals, normalised in
//             depth bins (render.cpp); unclipped: sum_k int w_k (c_k + grad_k . (x - x_k)). Over all pixels.
//   average:  A(p) = I(p) / L(p), L the length of the ray inside the mesh: the mean of f along the ray, the
//             paper's normalised X-ray. Kernels: the normalised channel (clipped: value / the inside
//             length; unclipped: value / weight). Over the pixels whose ray meets the mesh.
// Both estimate the same physical quantity from each representation's own data (values at the points);
// the integral also charges the kernels for a weight sum differing from 1 inside the mesh, the average
// cancels the weights' scale. The table also gives the kernel weight against L (the domain alone), and
// rows that locate the loss:
//   kernels, unclipped:         the whole rays (render_xray without a domain: an ensemble without a mesh);
//                               its weight outside the mesh adds the field where the truth has none;
//   kernels, clipped, plain terms: c = value, grad = 0 (the paper's normalised sum);
//   --study, unclipped kernel average x length: the unclipped average times the exact length L;
//   --study, unclipped, cutoff 1e-4: the footprints truncated at 1e-4 instead of 1e-3;
//   --study, contract field:    the contract's (normalised, clamped) f itself, reconstruct_at at 2
//                               Gauss-Legendre nodes per piece of the segments: a ray caster of f inside the
//                               mesh, no splatting;
//   --study, depth bins:        the contract's weight W and numerator V = f W at the same nodes, summed
//                               in N equal bins of depth, and sum_b V_b / W_b L_b: what the clipped X-ray's
//                               normalisation in depth bins can reach with exact slab integrals;
//   --study, unclipped, outside weight 1: the amplitudes refined with target-0 samples outside the boundary.
// --timing also times egk::render of the same camera in the core, with and without the mesh, and the ray
// domain alone (boundary extraction, rasterization).
// After the table: the kernels' weight over the image against the mesh's volume, and the part inside it.
#include <egk/egk.h>

#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include "ray_domain.hpp"
#include "reconstruct.hpp"
#include "render.hpp"
#include "settings.hpp"
#include "triangulation.hpp"

using namespace egk;

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}
double cpu_seconds() {  // of the whole process (every thread)
  timespec t;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
}

struct Options {
  std::string data_dir, only;
  unsigned threads = 2;
  int size = 256;
  bool study = false, timing = false;
  int repeats = 3;
  std::string mode;  // --timing: xray, composite or both (empty)
};

bool check(egk_status status, const char* what) {
  if (status == EGK_OK) return true;
  std::fprintf(stderr, "xray_reference: %s: %s\n", what, egk_last_error_message());
  return false;
}

// The analytic fields of reconstruct_probe, of the position normalised to the kernel centres' box.
struct Box {
  Vec3 lo, hi;
  Vec3 normalised(const Vec3& x) const { return (x - lo).cwiseQuotient((hi - lo).cwiseMax(1e-300)); }
};
using Field = std::function<double(const Vec3&)>;
Field wave_field(const Box& box) {
  return [box](const Vec3& x) {
    const Vec3 u = box.normalised(x);
    return std::sin(2.0 * M_PI * (u[0] + 0.5 * u[1])) * std::cos(M_PI * u[2]);
  };
}
Field blob_field(const Box& box, const Vec3& centre, double sigma) {
  return [box, centre, sigma](const Vec3& x) {
    return std::exp(-(box.normalised(x) - centre).squaredNorm() / (2.0 * sigma * sigma));
  };
}

// The grid dimensions of a PLOT3D xyz file (big-endian int32 nx, ny, nz).
bool plot3d_dims(const std::string& path, std::size_t dims[3]) {
  std::ifstream in(path, std::ios::binary);
  unsigned char bytes[12];
  if (!in.read(reinterpret_cast<char*>(bytes), 12)) return false;
  for (int a = 0; a < 3; ++a)
    dims[a] = (std::size_t(bytes[4 * a]) << 24) | (std::size_t(bytes[4 * a + 1]) << 16) |
              (std::size_t(bytes[4 * a + 2]) << 8) | std::size_t(bytes[4 * a + 3]);
  return true;
}

Kernel core_kernel(const egk_kernel& k) {
  Kernel kernel;
  for (int r = 0; r < 3; ++r) {
    kernel.center[r] = k.center[r];
    kernel.axes[r] = k.axes[r];
    kernel.gradient[r] = k.gradient[r];
    for (int c = 0; c < 3; ++c) kernel.rotation(r, c) = k.rotation[3 * r + c];
  }
  kernel.value = k.value;
  kernel.coefficient = k.coefficient;
  kernel.amplitude = k.amplitude;
  kernel.flags = k.flags;
  return kernel;
}

// A dataset read and fitted through the C API with the default options, and its mesh rebuilt in the core
// (the grid's hexahedra split into 5 tetrahedra over the representative indices, as the fit's cells).
struct Dataset {
  std::string name;
  egk_context context = nullptr;
  egk_ensemble ensemble = nullptr;
  std::vector<Vec3> points;
  std::vector<Tet> tets;
  double seconds_fit = 0.0;
  ~Dataset() {
    egk_ensemble_release(ensemble);
    egk_context_release(context);
  }
};

bool load(const std::string& xyz, const std::string& q, unsigned threads, Dataset& d) {
  if (!check(egk_context_create(&d.context), "context")) return false;
  egk_read_options read;
  egk_read_options_default(&read);
  read.aux_path = q.c_str();
  if (!check(egk_read_file(d.context, xyz.c_str(), &read), "read")) return false;
  egk_fit_options fit;
  egk_fit_options_default_v2(&fit);  // cells, ghosts, refine, interpolating terms
  fit.threads = threads;
  const auto start = Clock::now();
  if (!check(egk_fit(d.context, &fit, &d.ensemble), "fit")) return false;
  d.seconds_fit = seconds_since(start);
  egk_fit_stats stats;
  stats.struct_size = sizeof stats;
  std::size_t count = 0;
  if (!check(egk_ensemble_get_stats(d.ensemble, &stats), "stats") ||
      !check(egk_ensemble_count(d.ensemble, &count), "count"))
    return false;
  d.points.resize(count);
  for (std::size_t i = 0; i < count; ++i) {
    egk_kernel k;
    k.struct_size = sizeof k;
    if (!check(egk_ensemble_get_kernel(d.ensemble, i, &k), "kernel")) return false;
    d.points[i] = Vec3(k.center[0], k.center[1], k.center[2]);
  }
  std::size_t dims[3];
  if (!plot3d_dims(xyz, dims) || dims[0] * dims[1] * dims[2] != count) {
    std::fprintf(stderr, "xray_reference: %s: grid dimensions do not match the points\n", xyz.c_str());
    return false;
  }
  const UniquePoints unique = find_unique_points(d.points);
  d.tets = structured_tetrahedra(dims[0], dims[1], dims[2]);
  map_to_representatives(unique, d.tets);
  if (d.tets.size() != stats.tetrahedra || stats.topology != EGK_TOPOLOGY_CELLS || stats.refined != 1 ||
      stats.terms != EGK_TERMS_INTERPOLATING) {
    std::fprintf(stderr, "xray_reference: the fit is not the default one on the grid's cells\n");
    return false;
  }
  return true;
}

// The ensemble's kernels with the field's values at the points (egk_ensemble_set_values: the terms
// computed again, no refit).
bool kernels_with(Dataset& d, const Field& field, std::vector<Kernel>& kernels) {
  std::vector<double> values(d.points.size());
  for (std::size_t i = 0; i < values.size(); ++i) values[i] = field(d.points[i]);
  if (!check(egk_ensemble_set_values(d.ensemble, values.data(), values.size(), 0), "set values"))
    return false;
  kernels.resize(d.points.size());
  for (std::size_t i = 0; i < kernels.size(); ++i) {
    egk_kernel k;
    k.struct_size = sizeof k;
    if (!check(egk_ensemble_get_kernel(d.ensemble, i, &k), "kernel")) return false;
    kernels[i] = core_kernel(k);
  }
  return true;
}

std::vector<char> skip_of(const std::vector<Kernel>& kernels) {
  std::vector<char> skip(kernels.size());
  for (std::size_t i = 0; i < kernels.size(); ++i)
    skip[i] = (kernels[i].flags & (kFlagDuplicate | kFlagGhostPoint)) != 0;
  return skip;
}

// Rows dealt to workers in stripes (each pixel belongs to one worker: deterministic sums).
template <class Work>
void parallel_rows(int height, unsigned threads, Work&& work) {
  std::vector<std::thread> pool;
  for (unsigned t = 0; t < threads; ++t)
    pool.emplace_back([&, t] {
      for (int j = 0; j < height; ++j)
        if (unsigned(j / 4) % threads == t) work(j);
    });
  for (auto& thread : pool) thread.join();
}

// The ray of pixel (i, j) of an orthographic camera, in view coordinates: (X, Y, t), t the view depth
// (relative to the target). A segment: the ray's part [t0, t1] inside one tetrahedron.
struct Segment {
  double t0, t1;
  std::uint32_t tet;
};

// Per pixel, the segments of its ray inside the tetrahedra (in tetrahedron order).
struct RaySegments {
  int width = 0, height = 0;
  std::vector<std::vector<Segment>> pixels;
};

RaySegments trace_mesh(const std::vector<Vec3>& points, const std::vector<Tet>& tets, const Camera& camera,
                       unsigned threads) {
  RaySegments r;
  r.width = camera.width, r.height = camera.height;
  r.pixels.assign(std::size_t(camera.width) * std::size_t(camera.height), {});
  // Per tetrahedron in view space: q = view (x - target); barycentric lambda_{1..3} = M^-1 ((X, Y, t) - q0).
  struct Prepared {
    Mat3 inverse;
    Vec3 q0;
    double column_lo, column_hi, row_lo, row_hi;
    bool used = false;
  };
  std::vector<Prepared> prepared(tets.size());
  const double s = 1.0 / camera.pixel_size;
  for (std::size_t t = 0; t < tets.size(); ++t) {
    Vec3 q[4];
    for (int v = 0; v < 4; ++v) q[v] = camera.view * (points[tets[t][v]] - camera.target);
    Mat3 m;
    m << q[1] - q[0], q[2] - q[0], q[3] - q[0];
    const double det = m.determinant();
    const double scale = (q[1] - q[0]).norm() * (q[2] - q[0]).norm() * (q[3] - q[0]).norm();
    if (!(std::abs(det) > 1e-12 * scale)) continue;  // degenerate (twins): no volume
    Prepared& p = prepared[t];
    p.inverse = m.inverse();
    p.q0 = q[0];
    p.column_lo = HUGE_VAL, p.column_hi = -HUGE_VAL, p.row_lo = HUGE_VAL, p.row_hi = -HUGE_VAL;
    for (int v = 0; v < 4; ++v) {
      const double column = 0.5 * camera.width + s * q[v][0], row = 0.5 * camera.height - s * q[v][1];
      p.column_lo = std::min(p.column_lo, column), p.column_hi = std::max(p.column_hi, column);
      p.row_lo = std::min(p.row_lo, row), p.row_hi = std::max(p.row_hi, row);
    }
    p.used = true;
  }
  parallel_rows(camera.height, threads, [&](int j) {
    const double y = -((j + 0.5) - 0.5 * camera.height) * camera.pixel_size;
    for (std::size_t t = 0; t < tets.size(); ++t) {
      const Prepared& p = prepared[t];
      if (!p.used || p.row_lo > j + 0.5 || p.row_hi < j + 0.5) continue;
      const int i0 = std::max(0, int(std::ceil(p.column_lo - 0.5)));
      const int i1 = std::min(camera.width - 1, int(std::floor(p.column_hi - 0.5)));
      const Vec3 beta = p.inverse.col(2);  // d lambda / dt
      for (int i = i0; i <= i1; ++i) {
        const double x = ((i + 0.5) - 0.5 * camera.width) * camera.pixel_size;
        const Vec3 alpha = p.inverse * (Vec3(x, y, 0.0) - p.q0);
        // lambda_k(t) = alpha_k + beta_k t >= 0 for k = 1..3, and 1 - sum >= 0.
        double t_in = -HUGE_VAL, t_out = HUGE_VAL;
        bool empty = false;
        const auto clip = [&](double a, double b) {
          if (b > 0.0)
            t_in = std::max(t_in, -a / b);
          else if (b < 0.0)
            t_out = std::min(t_out, -a / b);
          else if (a < 0.0)
            empty = true;
        };
        for (int k = 0; k < 3; ++k) clip(alpha[k], beta[k]);
        clip(1.0 - alpha.sum(), -beta.sum());
        if (empty || !(t_out > t_in)) continue;
        r.pixels[std::size_t(j) * std::size_t(camera.width) + std::size_t(i)].push_back(
            {t_in, t_out, std::uint32_t(t)});
      }
    }
  });
  return r;
}

Vec3 world_at(const Camera& camera, int i, int j, double t) {
  const double x = ((i + 0.5) - 0.5 * camera.width) * camera.pixel_size;
  const double y = -((j + 0.5) - 0.5 * camera.height) * camera.pixel_size;
  return camera.target + camera.view.transpose() * Vec3(x, y, t);
}

struct Images {
  std::vector<double> length, linear, reference;  // L, I_linear, I_reference per pixel
};

// (a) and (b) over the traced segments; `study` (may be null) integrates that field too (2-node
// Gauss-Legendre per piece).
Images mesh_xrays(const RaySegments& segments, const Camera& camera, const std::vector<Vec3>& points,
                  const std::vector<Tet>& tets, const Field& field, double piece, unsigned threads,
                  const Field* study, std::vector<double>* study_integral,
                  const Reconstruction* binned_contract = nullptr,
                  std::vector<std::vector<double>>* binned = nullptr) {
  Images out;
  static const int kBinCounts[] = {4, 8, 16, 32, 64, 128};
  double t_min = HUGE_VAL, t_max = -HUGE_VAL;
  for (const auto& p : segments.pixels)
    for (const Segment& s : p) t_min = std::min(t_min, s.t0), t_max = std::max(t_max, s.t1);
  if (binned) binned->assign(6, std::vector<double>(segments.pixels.size(), 0.0));
  const std::size_t pixels = segments.pixels.size();
  out.length.assign(pixels, 0.0), out.linear.assign(pixels, 0.0), out.reference.assign(pixels, 0.0);
  if (study_integral) study_integral->assign(pixels, 0.0);
  std::vector<double> vertex_value(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) vertex_value[i] = field(points[i]);
  static const double node4[4] = {-0.8611363115940526, -0.3399810435848563, 0.3399810435848563,
                                  0.8611363115940526};
  static const double weight4[4] = {0.3478548451374538, 0.6521451548625461, 0.6521451548625461,
                                    0.3478548451374538};
  const double node2 = 1.0 / std::sqrt(3.0);
  parallel_rows(camera.height, threads, [&](int j) {
    for (int i = 0; i < camera.width; ++i) {
      const std::size_t v = std::size_t(j) * std::size_t(camera.width) + std::size_t(i);
      std::vector<std::vector<double>> bin_n(6), bin_w(6), bin_l(6);
      if (binned)
        for (int b = 0; b < 6; ++b)
          bin_n[b].assign(kBinCounts[b], 0.0), bin_w[b].assign(kBinCounts[b], 0.0),
              bin_l[b].assign(kBinCounts[b], 0.0);
      for (const Segment& s : segments.pixels[v]) {
        const double len = s.t1 - s.t0;
        out.length[v] += len;
        // Linear: the barycentric interpolant at the segment's midpoint times its length (exact).
        const Vec3 mid = world_at(camera, i, j, 0.5 * (s.t0 + s.t1));
        const Tet& tet = tets[s.tet];
        Mat3 m;
        m << points[tet[1]] - points[tet[0]], points[tet[2]] - points[tet[0]],
            points[tet[3]] - points[tet[0]];
        const Vec3 lambda = m.inverse() * (mid - points[tet[0]]);
        const double f_mid = (1.0 - lambda.sum()) * vertex_value[tet[0]] + lambda[0] * vertex_value[tet[1]] +
                             lambda[1] * vertex_value[tet[2]] + lambda[2] * vertex_value[tet[3]];
        out.linear[v] += len * f_mid;
        const int n = std::max(1, int(std::ceil(len / piece)));
        const double h = len / n;
        for (int k = 0; k < n; ++k) {
          const double c = s.t0 + (k + 0.5) * h;
          for (int g = 0; g < 4; ++g)
            out.reference[v] += 0.5 * h * weight4[g] * field(world_at(camera, i, j, c + 0.5 * h * node4[g]));
          if (study)
            for (double sign : {-1.0, 1.0})
              (*study_integral)[v] += 0.5 * h * (*study)(world_at(camera, i, j, c + 0.5 * h * sign * node2));
          if (binned)
            for (double sign : {-1.0, 1.0}) {
              const double t = c + 0.5 * h * sign * node2;
              double w = 0.0;
              const double f = reconstruct_at(*binned_contract, world_at(camera, i, j, t), &w);
              for (int b = 0; b < 6; ++b) {
                const int n = kBinCounts[b];
                const int bin = std::min(n - 1, std::max(0, int((t - t_min) / (t_max - t_min) * n)));
                bin_n[b][bin] += 0.5 * h * f * w, bin_w[b][bin] += 0.5 * h * w, bin_l[b][bin] += 0.5 * h;
              }
            }
        }
      }
      if (binned)
        for (int b = 0; b < 6; ++b)
          for (int k = 0; k < kBinCounts[b]; ++k)
            if (bin_w[b][k] > 0.0) (*binned)[b][v] += bin_n[b][k] / bin_w[b][k] * bin_l[b][k];
    }
  });
  return out;
}

// The kernel X-ray's two quantities: the value channel, and value / weight where the weight exceeds
// kNormalisedWeightFloor of its peak (as egk_render's normalised channel).
struct KernelXray {
  std::vector<double> integral, average, weight;
};

// PSNR of `got` against `reference` over the pixels with mask (all if empty), peak max |reference|.
double psnr(const std::vector<double>& got, const std::vector<double>& reference,
            const std::vector<char>& mask) {
  double peak = 0.0, sum = 0.0;
  std::size_t count = 0;
  for (std::size_t v = 0; v < reference.size(); ++v) {
    if (!mask.empty() && !mask[v]) continue;
    peak = std::max(peak, std::abs(reference[v]));
    sum += (got[v] - reference[v]) * (got[v] - reference[v]);
    ++count;
  }
  const double mse = sum / double(std::max<std::size_t>(count, 1));
  return mse > 0.0 ? 10.0 * std::log10(peak * peak / mse) : HUGE_VAL;
}

std::vector<double> ratio(const std::vector<double>& a, const std::vector<double>& b) {
  std::vector<double> r(a.size(), 0.0);
  for (std::size_t v = 0; v < a.size(); ++v) r[v] = b[v] > 0.0 ? a[v] / b[v] : 0.0;
  return r;
}

KernelXray kernel_xray(const std::vector<Kernel>& kernels, const Camera& camera, unsigned threads,
                       const RayDomain* domain, double cutoff = RenderSettings().cutoff) {
  const XrayImage image = render_xray(kernels, skip_of(kernels), camera, cutoff, threads, domain);
  KernelXray k;
  k.integral.assign(image.value_sum.begin(), image.value_sum.end());
  k.weight.assign(image.weight.begin(), image.weight.end());
  const double peak = peak_weight(image);
  k.average.resize(image.weight.size());
  for (std::size_t v = 0; v < image.weight.size(); ++v) k.average[v] = normalised_at(image, v, peak);
  return k;
}

void row(const std::string& dataset, const std::string& field, const std::string& method, double integral,
         double average, const std::string& weight) {
  std::printf("| %s | %s | %s | %.2f | %.2f | %s |\n", dataset.c_str(), field.c_str(), method.c_str(),
              integral, average, weight.c_str());
  std::fflush(stdout);
}

int reference(const Options& options) {
  struct Source {
    std::string name, xyz, q;
  };
  const std::vector<Source> sources = {{"Blunt Fin", "bluntfinxyz.bin", "bluntfinq.bin"},
                                       {"Combustion", "combxyz.bin", "combq.bin"}};
  std::printf(
      "Orthographic, azimuth 30, elevation 20, zoom 1, %d x %d pixels; PSNR in dB against the "
      "analytic field's X-ray through the mesh (peak = max |reference|).\n\n",
      options.size, options.size);
  std::printf(
      "| dataset | field | X-ray | PSNR integral | PSNR average | PSNR weight vs length |\n"
      "|---|---|---|---|---|---|\n");
  std::vector<std::string> notes;
  for (const Source& source : sources) {
    if (!options.only.empty() && source.name.find(options.only) == std::string::npos &&
        !(options.only == "bluntfin" && source.name == "Blunt Fin") &&
        !(options.only == "comb" && source.name == "Combustion"))
      continue;
    Dataset d;
    d.name = source.name;
    if (!load(options.data_dir + "/" + source.xyz, options.data_dir + "/" + source.q, options.threads, d))
      return 1;
    std::fprintf(stderr, "%s: %zu points, %zu tetrahedra, fit %.2f s\n", d.name.c_str(), d.points.size(),
                 d.tets.size(), d.seconds_fit);
    Box box{d.points[0], d.points[0]};
    for (const Vec3& p : d.points) box.lo = box.lo.cwiseMin(p), box.hi = box.hi.cwiseMax(p);
    // The blob on the data point nearest the box centre, as reconstruct_probe's.
    Vec3 nearest = d.points[0];
    for (const Vec3& p : d.points)
      if ((box.normalised(p) - Vec3::Constant(0.5)).norm() <
          (box.normalised(nearest) - Vec3::Constant(0.5)).norm())
        nearest = p;
    const std::vector<std::pair<std::string, Field>> fields = {
        {"wave", wave_field(box)}, {"blob", blob_field(box, box.normalised(nearest), 0.08)}};
    const Camera camera = orbit_camera(d.points, 30.0, 20.0, options.size, options.size, 1.0);
    const auto trace_start = Clock::now();
    const RaySegments segments = trace_mesh(d.points, d.tets, camera, options.threads);
    std::size_t crossings = 0;
    for (const auto& p : segments.pixels) crossings += p.size();
    std::fprintf(stderr, "%s: %zu ray segments traced in %.2f s\n", d.name.c_str(), crossings,
                 seconds_since(trace_start));
    const auto domain_start = Clock::now();
    const RayDomain domain = ray_domain(mesh_boundary(d.points, d.tets), camera, options.threads);
    std::fprintf(stderr, "%s: ray domain (boundary and rasterization) in %.3f s, %zu crossings\n",
                 d.name.c_str(), seconds_since(domain_start), domain.crossings);
    const double piece = 0.01 * (box.hi - box.lo).minCoeff();
    for (const auto& [field_name, field] : fields) {
      std::vector<Kernel> kernels;
      if (!kernels_with(d, field, kernels)) return 1;
      const auto start = Clock::now();
      std::vector<double> contract_integral;
      Reconstruction contract;
      Field contract_field;
      if (options.study) {
        contract = stored_reconstruction(kernels, skip_of(kernels), 1e-3);
        contract_field = [&contract](const Vec3& x) { return reconstruct_at(contract, x); };
      }
      std::vector<std::vector<double>> binned;
      const Images mesh = mesh_xrays(segments, camera, d.points, d.tets, field, piece, options.threads,
                                     options.study ? &contract_field : nullptr, &contract_integral,
                                     options.study ? &contract : nullptr, options.study ? &binned : nullptr);
      std::fprintf(stderr, "%s %s: mesh X-rays in %.2f s\n", d.name.c_str(), field_name.c_str(),
                   seconds_since(start));
      std::vector<char> inside(mesh.length.size());
      for (std::size_t v = 0; v < inside.size(); ++v) inside[v] = mesh.length[v] > 0.0;
      const std::vector<double> reference_average = ratio(mesh.reference, mesh.length);
      const auto report = [&](const std::string& method, const KernelXray& k) {
        char weight[64];
        std::snprintf(weight, sizeof weight, "%.2f", psnr(k.weight, mesh.length, {}));
        row(d.name, field_name, method, psnr(k.integral, mesh.reference, {}),
            psnr(k.average, reference_average, inside), weight);
        return k;
      };
      row(d.name, field_name, "(a) linear tetrahedra, exact", psnr(mesh.linear, mesh.reference, {}),
          psnr(ratio(mesh.linear, mesh.length), reference_average, inside), "(exact)");
      const KernelXray clipped = report("(c) kernels, default (clipped to the mesh)",
                                        kernel_xray(kernels, camera, options.threads, &domain));
      const KernelXray terms =
          report("kernels, unclipped", kernel_xray(kernels, camera, options.threads, nullptr));
      std::vector<Kernel> plain = kernels;
      set_plain_terms(plain);
      report("kernels, clipped, plain terms (normalised sum)",
             kernel_xray(plain, camera, options.threads, &domain));
      if (field_name == fields.front().first) {  // the weights do not depend on the field
        double all = 0.0, inside_mesh = 0.0, volume = 0.0;
        for (std::size_t v = 0; v < mesh.length.size(); ++v)
          all += terms.weight[v], inside_mesh += clipped.weight[v], volume += mesh.length[v];
        char line[256];
        std::snprintf(line, sizeof line,
                      "%s: kernel weight over the image %.4g x the mesh's volume, of it inside the mesh %.4g "
                      "(leakage %.1f %% of the weight)",
                      d.name.c_str(), all / volume, inside_mesh / volume, 100.0 * (1.0 - inside_mesh / all));
        notes.push_back(line);
      }
      if (!options.study) continue;
      // Where the kernel X-ray loses: its average along the ray times the exact length (the mesh's domain,
      // the kernels' field), and the contract's field itself integrated over the mesh's segments (no
      // splatting: what a ray caster of f would give).
      std::vector<double> with_length(terms.average.size());
      for (std::size_t v = 0; v < with_length.size(); ++v) with_length[v] = terms.average[v] * mesh.length[v];
      row(d.name, field_name, "study: unclipped kernel average x exact length",
          psnr(with_length, mesh.reference, {}), psnr(terms.average, reference_average, inside), "(exact)");
      report("study: kernels unclipped, footprint cutoff 1e-4",
             kernel_xray(kernels, camera, options.threads, nullptr, 1e-4));
      row(d.name, field_name, "study: contract field f through the mesh",
          psnr(contract_integral, mesh.reference, {}),
          psnr(ratio(contract_integral, mesh.length), reference_average, inside), "(exact)");
      for (std::size_t b = 0; b < binned.size(); ++b)
        row(d.name, field_name,
            "study: contract's W and V in " + std::to_string(4 << b) + " depth bins, sum V_b / W_b L_b",
            psnr(binned[b], mesh.reference, {}),
            psnr(ratio(binned[b], mesh.length), reference_average, inside), "(exact)");
      // Refined against leakage (outside samples with target 0, weight 1).
      egk_refine_options refine;
      egk_refine_options_default(&refine);
      refine.threads = options.threads;
      refine.outside_weight = 1.0;
      std::vector<Kernel> tight;
      if (!check(egk_ensemble_refine(d.ensemble, &refine, nullptr), "refine") ||
          !kernels_with(d, field, tight))
        return 1;
      report("study: kernels unclipped, refine outside weight 1",
             kernel_xray(tight, camera, options.threads, nullptr));
      egk_refine_options_default(&refine);
      refine.threads = options.threads;
      if (!check(egk_ensemble_refine(d.ensemble, &refine, nullptr), "refine")) return 1;
    }
  }
  std::printf("\n");
  for (const std::string& note : notes) std::printf("- %s\n", note.c_str());
  return 0;
}

// egk_render through the C API (what `egk render` times), Blunt Fin's default ensemble with its density:
// X-ray 1024^2 and composite 512^2 (128 sheets), 2 threads, medians of the wall and process CPU seconds.
// Then (unless --mode composite) the core's X-ray at 1024^2: egk::render without and with the mesh, and
// mesh_boundary, ray_domain and render_xray with the domain alone.
int timing(const Options& options) {
  Dataset d;
  if (!load(options.data_dir + "/bluntfinxyz.bin", options.data_dir + "/bluntfinq.bin", options.threads, d))
    return 1;
  for (int composite = 0; composite < 2; ++composite) {
    if (options.mode == (composite ? "xray" : "composite")) continue;
    egk_render_options render;
    render.struct_size = sizeof render;
    if (!check(egk_render_options_default_v2(&render), "render options")) return 1;
    render.mode = composite ? EGK_RENDER_COMPOSITE : EGK_RENDER_XRAY;
    render.width = render.height = composite ? 512 : 1024;
    render.threads = 2;
    std::vector<double> wall, cpu, reported;
    for (int r = 0; r < options.repeats; ++r) {
      egk_image image = nullptr;
      const auto start = Clock::now();
      const double cpu_start = cpu_seconds();
      if (!check(egk_render(d.ensemble, &render, &image), "render")) return 1;
      cpu.push_back(cpu_seconds() - cpu_start);
      wall.push_back(seconds_since(start));
      egk_image_info info;
      info.struct_size = sizeof info;
      egk_image_get_info(image, &info);
      reported.push_back(info.seconds);
      egk_image_release(image);
    }
    const auto median = [](std::vector<double> x) {
      std::sort(x.begin(), x.end());
      return x[x.size() / 2];
    };
    // The first render also finds the mesh's boundary (the ensemble keeps it) and meets fresh memory.
    std::printf("%s %u^2, 2 threads: median of %d: %.3f s wall (egk_image_info %.3f s), %.3f s CPU; the "
                "first %.3f s\n",
                composite ? "composite" : "X-ray", render.width, options.repeats, median(wall),
                median(reported), median(cpu), wall.front());
  }
  if (options.mode == "composite") return 0;
  // The core's X-ray of the same ensemble and camera, unclipped and clipped to the mesh (egk::render with
  // the fit's tetrahedra: boundary, ray domain and clipped splatting), and the clipping's parts alone.
  std::vector<Kernel> kernels(d.points.size());
  for (std::size_t i = 0; i < kernels.size(); ++i) {
    egk_kernel k;
    k.struct_size = sizeof k;
    if (!check(egk_ensemble_get_kernel(d.ensemble, i, &k), "kernel")) return 1;
    kernels[i] = core_kernel(k);
  }
  const std::vector<char> skip = skip_of(kernels);
  RenderSettings settings;
  settings.width = settings.height = 1024;
  settings.threads = 2;
  const Camera camera = render(kernels, skip, settings).camera;
  const auto time = [&](const char* what, const std::function<void()>& work) {
    work();  // warm-up
    std::vector<double> wall, cpu;
    for (int r = 0; r < options.repeats; ++r) {
      const auto start = Clock::now();
      const double cpu_start = cpu_seconds();
      work();
      cpu.push_back(cpu_seconds() - cpu_start);
      wall.push_back(seconds_since(start));
    }
    std::sort(wall.begin(), wall.end());
    std::sort(cpu.begin(), cpu.end());
    std::printf("core %s, 1024^2, 2 threads: median of %d after a warm-up: %.3f s wall, %.3f s CPU\n", what,
                options.repeats, wall[wall.size() / 2], cpu[cpu.size() / 2]);
  };
  time("X-ray unclipped (render)", [&] { render(kernels, skip, settings); });
  time("X-ray clipped to the mesh (render with tets)", [&] { render(kernels, skip, settings, d.tets); });
  time("mesh_boundary", [&] { mesh_boundary(kernels, d.tets); });
  const Boundary boundary = mesh_boundary(kernels, d.tets);
  time("ray_domain", [&] { ray_domain(boundary, camera, 2); });
  const RayDomain domain = ray_domain(boundary, camera, 2);
  time("render_xray with the domain",
       [&] { render_xray(kernels, skip, camera, settings.cutoff, 2, &domain); });
  std::printf("%zu boundary faces, %zu crossings, %zu inside intervals over %d x %d pixels\n",
              boundary.faces.size(), domain.crossings, domain.offsets.back(), camera.width, camera.height);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Options options;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--threads" && i + 1 < argc)
      options.threads = unsigned(std::atoi(argv[++i]));
    else if (arg == "--size" && i + 1 < argc)
      options.size = std::atoi(argv[++i]);
    else if (arg == "--repeats" && i + 1 < argc)
      options.repeats = std::atoi(argv[++i]);
    else if (arg == "--mode" && i + 1 < argc)
      options.mode = argv[++i];
    else if (arg == "--dataset" && i + 1 < argc)
      options.only = argv[++i];
    else if (arg == "--study")
      options.study = true;
    else if (arg == "--timing")
      options.timing = true;
    else if (options.data_dir.empty() && !arg.empty() && arg[0] != '-')
      options.data_dir = arg;
    else
      options.data_dir.clear(), i = argc;
  }
  if (options.data_dir.empty() || options.threads < 1 || options.size < 8 || options.size > 4096 ||
      options.repeats < 1) {
    std::fprintf(
        stderr,
        "usage: egk_xray_reference DATA_DIR [--size N] [--threads N] [--dataset bluntfin|comb] [--study]\n"
        "       egk_xray_reference DATA_DIR --timing [--repeats N] [--mode xray|composite]\n");
    return 2;
  }
  return options.timing ? timing(options) : reference(options);
}
