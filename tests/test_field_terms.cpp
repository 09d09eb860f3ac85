// The reconstruction contract (egk.h, "The reconstruction contract"; impl/reconstruct.hpp, R1) in the grid
// resampler (impl/evaluate, egk_evaluate): weight = sum w_k, value_sum = sum w_k (c_k + grad_k . (v - x_k)),
// density = value_sum / weight clamped to the band of the values of the kernels that take part.
//  - a linear field with c = f, grad = its slope is reproduced exactly, whatever the kernels' shapes;
//  - one kernel (and a far second one, a skipped twin and ghost point) against the closed form;
//  - the density equals reconstruct_at (stored_reconstruction) at every grid point, on a synthetic fit
//    and, through the C API, on the Blunt Fin (when /work/shared/data or EGK_DATA_DIR has it).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>

#include "egk/egk.h"
#include "evaluate.hpp"
#include "pipeline.hpp"
#include "reconstruct.hpp"

// cmocka last: its macros clash with the C++ standard headers.
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
extern "C" {  // Debian's cmocka.h closes its own extern "C" block before the declarations
#include <cmocka.h>
}

using namespace egk;

namespace {

// Points of an nx*ny*nz grid on [0,1]^3, interior ones moved by up to `jitter` spacings (the boundary
// stays on the unit box, so the grid over the points' box lies in their convex hull).
std::vector<Vec3> jittered_grid(std::size_t nx, std::size_t ny, std::size_t nz, double jitter,
                                unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> offset(-jitter, jitter);
  std::vector<Vec3> points;
  for (std::size_t k = 0; k < nz; ++k)
    for (std::size_t j = 0; j < ny; ++j)
      for (std::size_t i = 0; i < nx; ++i) {
        Vec3 p(double(i) / double(nx - 1), double(j) / double(ny - 1), double(k) / double(nz - 1));
        if (i > 0 && j > 0 && k > 0 && i + 1 < nx && j + 1 < ny && k + 1 < nz)
          p += Vec3(offset(rng) / double(nx - 1), offset(rng) / double(ny - 1), offset(rng) / double(nz - 1));
        points.push_back(p);
      }
  return points;
}

Mat3 random_rotation(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  return Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized().toRotationMatrix();
}

// One kernel per point, of random orientation, amplitude and semi-axes h * [lo, hi] (h = grid spacing).
std::vector<Kernel> random_kernels(const std::vector<Vec3>& points, double h, double lo, double hi,
                                   unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> axis(lo * h, hi * h), amplitude(0.3, 2.0);
  std::vector<Kernel> kernels(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    kernels[i].center = points[i];
    kernels[i].rotation = random_rotation(rng);
    kernels[i].axes = Vec3(axis(rng), axis(rng), axis(rng));
    kernels[i].amplitude = amplitude(rng);
  }
  return kernels;
}

std::vector<char> skip_mask(const std::vector<Kernel>& kernels) {
  std::vector<char> mask(kernels.size());
  for (std::size_t i = 0; i < kernels.size(); ++i)
    mask[i] = (kernels[i].flags & (kFlagDuplicate | kFlagGhostPoint)) != 0;
  return mask;
}

Volume evaluate(const std::vector<Kernel>& kernels, const EvalSettings& settings) {
  FitResult result;
  result.kernels = kernels;
  return evaluate_ensemble(result, skip_mask(kernels), settings);
}

// A linear field f = a + b . x with c_k = f(x_k) and grad_k = b is reproduced to rounding wherever a
// kernel reaches, for isotropic, random anisotropic and needle-like kernels of random amplitudes (the
// normalised weights sum to 1); the clamp never binds inside the points' hull. With the plain terms
// (grad_k = 0) the same ensembles miss the field: the test has teeth.
void test_linear_field_exact(void**) {
  const Vec3 slope(0.9, -1.7, 2.3);
  const double offset = 0.35;
  auto field = [&](const Vec3& x) { return offset + slope.dot(x); };
  const std::vector<Vec3> points = jittered_grid(8, 7, 6, 0.35, 1);
  const double h = 1.0 / 5.0;
  struct Shape {
    const char* name;
    double lo, hi;
  };
  for (const Shape& shape :
       {Shape{"spheres", 1.5, 1.5}, Shape{"ellipsoids", 0.7, 2.5}, Shape{"needles", 0.2, 4.0}}) {
    std::vector<Kernel> kernels = random_kernels(points, h, shape.lo, shape.hi, 2);
    if (shape.lo == shape.hi)
      for (Kernel& k : kernels) k.rotation = Mat3::Identity(), k.amplitude = 1.0;
    for (Kernel& k : kernels) {
      k.value = k.coefficient = field(k.center);
      k.gradient = slope;
    }
    EvalSettings settings;
    settings.grid = 23;
    settings.threads = 2;
    settings.density_only = true;
    const Volume volume = evaluate(kernels, settings);
    std::size_t reached = 0;
    double worst = 0.0;
    for (std::size_t z = 0; z < volume.grid.dims[2]; ++z)
      for (std::size_t y = 0; y < volume.grid.dims[1]; ++y)
        for (std::size_t x = 0; x < volume.grid.dims[0]; ++x) {
          const std::size_t v = volume.grid.index(x, y, z);
          if (!(volume.weight[v] > kDensityWeightFloor)) continue;
          ++reached;
          worst = std::max(worst, std::abs(density_at(volume, v) - field(volume.grid.point(x, y, z))));
        }
    std::vector<Kernel> plain = kernels;
    set_plain_terms(plain);
    const Volume plain_volume = evaluate(plain, settings);
    double plain_worst = 0.0;
    for (std::size_t z = 0; z < volume.grid.dims[2]; ++z)
      for (std::size_t y = 0; y < volume.grid.dims[1]; ++y)
        for (std::size_t x = 0; x < volume.grid.dims[0]; ++x) {
          const std::size_t v = volume.grid.index(x, y, z);
          if (plain_volume.weight[v] > kDensityWeightFloor)
            plain_worst = std::max(plain_worst,
                                   std::abs(density_at(plain_volume, v) - field(volume.grid.point(x, y, z))));
        }
    print_message("linear field, %s: %zu of %zu grid points reached, largest error %.3g (plain terms %.3g)\n",
                  shape.name, reached, volume.grid.size(), worst, plain_worst);
    assert_true(reached > volume.grid.size() * 9 / 10);
    assert_true(worst <= 1e-10);
    assert_true(plain_worst > 1e-2);
  }
}

// One kernel against the closed form on an explicit grid with unequal spacings: weight amp 0.25^q (0
// beyond the truncation), value_sum weight (c + grad . d), density c + grad . d clamped to the band of
// the two kernels that take part (a far second kernel sets the band; a twin and a ghost point at the same
// centre, skipped, neither add weight nor widen the band with their out-of-range values).
void test_one_kernel_closed_form(void**) {
  std::mt19937_64 rng(3);
  Kernel a;
  a.center = Vec3(0.31, -0.22, 0.13);
  a.rotation = random_rotation(rng);
  a.axes = Vec3(0.5, 0.3, 0.18);
  a.amplitude = 1.7;
  a.value = 2.0;
  a.coefficient = 2.4;
  a.gradient = Vec3(3.0, -1.5, 2.0);
  Kernel far = a;
  far.center = Vec3(20.0, 20.0, 20.0);
  far.value = far.coefficient = 0.0;
  far.gradient = Vec3::Zero();
  Kernel twin = a, ghost = a;
  twin.flags = kFlagDuplicate, twin.value = -100.0;
  ghost.flags = kFlagGhostPoint, ghost.value = 100.0;
  const std::vector<Kernel> kernels = {a, twin, far, ghost};
  const double lo = 0.0 - 0.05 * 2.0, hi = 2.0 + 0.05 * 2.0;

  EvalSettings settings;
  settings.dims[0] = 29, settings.dims[1] = 33, settings.dims[2] = 41;
  settings.spacing = Vec3(0.05, 0.04, 0.03);
  settings.origin = a.center - Vec3(0.7, 0.65, 0.62);
  settings.threads = 3;
  settings.density_only = true;
  const Volume volume = evaluate(kernels, settings);
  assert_true(volume.lo == lo && volume.hi == hi);
  const Mat3 Q = quadric_of(a);
  const double q_max = truncation_level(settings.cutoff);
  std::size_t reached = 0, above = 0, below = 0, unclamped = 0;
  double worst_weight = 0.0, worst_value = 0.0, worst_density = 0.0;
  for (std::size_t z = 0; z < volume.grid.dims[2]; ++z)
    for (std::size_t y = 0; y < volume.grid.dims[1]; ++y)
      for (std::size_t x = 0; x < volume.grid.dims[0]; ++x) {
        const std::size_t v = volume.grid.index(x, y, z);
        const Vec3 d = volume.grid.point(x, y, z) - a.center;
        const double q = d.dot(Q * d);
        if (std::abs(q - q_max) < 1e-9) continue;  // on the truncation surface: either side is right
        if (q > q_max) {
          assert_true(volume.weight[v] == 0.0 && volume.value_sum[v] == 0.0 && density_at(volume, v) == 0.0);
          continue;
        }
        ++reached;
        const double w = a.amplitude * std::pow(0.25, q), term = a.coefficient + a.gradient.dot(d);
        const double f = std::clamp(term, lo, hi);
        above += term > hi, below += term < lo, unclamped += f == term;
        worst_weight = std::max(worst_weight, std::abs(volume.weight[v] - w) / w);
        worst_value = std::max(worst_value, std::abs(volume.value_sum[v] - w * term) / w);
        worst_density = std::max(worst_density, std::abs(density_at(volume, v) - f));
      }
  print_message(
      "one kernel: %zu grid points reached (%zu clamped above, %zu below, %zu not); largest "
      "relative error of the weight %.3g, value_sum %.3g, density %.3g\n",
      reached, above, below, unclamped, worst_weight, worst_value, worst_density);
  assert_true(reached > 2000 && above > 100 && below > 100 && unclamped > 100);
  assert_true(worst_weight <= 1e-12 && worst_value <= 1e-12 && worst_density <= 1e-12);
}

// Density (and weight) of a volume against reconstruct_at of the stored reconstruction at every grid
// point: |difference| <= 1e-12 of max(|f|, hi - lo of the data). Counts the clamped and empty points.
struct Agreement {
  std::size_t points = 0, clamped = 0, empty = 0;
  double density = 0.0, weight = 0.0;
};

Agreement compare_with_reconstruction(const std::vector<Kernel>& kernels, const std::vector<char>& mask,
                                      double cutoff, const Grid& grid, const std::vector<double>& weight,
                                      const std::vector<double>& density) {
  const Reconstruction r = stored_reconstruction(kernels, mask, cutoff);
  double v_lo = HUGE_VAL, v_hi = -HUGE_VAL;
  for (const Kernel& k : kernels)
    if (!(k.flags & (kFlagDuplicate | kFlagGhostPoint)))
      v_lo = std::min(v_lo, k.value), v_hi = std::max(v_hi, k.value);
  const double range = v_hi - v_lo;
  std::vector<Vec3> points(grid.size());
  for (std::size_t z = 0; z < grid.dims[2]; ++z)
    for (std::size_t y = 0; y < grid.dims[1]; ++y)
      for (std::size_t x = 0; x < grid.dims[0]; ++x) points[grid.index(x, y, z)] = grid.point(x, y, z);
  std::vector<double> f, w;
  reconstruct_points(r, points, f, &w, 2);
  Agreement a;
  a.points = points.size();
  for (std::size_t v = 0; v < points.size(); ++v) {
    a.density = std::max(a.density, std::abs(density[v] - f[v]) / std::max(std::abs(f[v]), range));
    a.weight = std::max(a.weight, std::abs(weight[v] - w[v]) / std::max(w[v], 1e-300));
    a.empty += w[v] == 0.0;
    a.clamped += w[v] > 0.0 && (f[v] == r.lo || f[v] == r.hi);
  }
  return a;
}

// A fit of the pipeline (cells, interpolating terms, refined amplitudes) of a step field, with a twin
// and two ghost points of out-of-range values; the grid reaches past the data so that empty points are
// compared too. The splat is also the same bit for bit on 1 and 3 threads.
void test_density_equals_reconstruction(void**) {
  FitInput input;
  input.points = jittered_grid(11, 10, 9, 0.3, 4);
  input.nx = 11, input.ny = 10, input.nz = 9;
  for (const Vec3& p : input.points) input.values.push_back(p[0] + 0.4 * p[1] - 0.2 * p[2] > 0.5 ? 1.0 : 0.0);
  input.points[124] = input.points[123];  // 124 is 123's twin
  input.values[124] = 7.0;
  input.ghost_points.assign(input.points.size(), 0);
  input.ghost_points[5] = input.ghost_points[400] = 1;
  input.values[5] = -6.0;
  input.values[400] = 9.0;
  FitSettings fit_settings;
  fit_settings.topology = Topology::Cells;
  fit_settings.threads = 2;
  const FitResult result = fit(input, fit_settings);
  assert_true(result.terms == Terms::Interpolating);
  assert_true(result.kernels[124].flags & kFlagDuplicate);
  assert_true((result.kernels[5].flags & kFlagGhostPoint) && (result.kernels[400].flags & kFlagGhostPoint));
  const std::vector<char> mask = skip_mask(result.kernels);

  EvalSettings settings;
  settings.dims[0] = 37, settings.dims[1] = 35, settings.dims[2] = 33;
  settings.origin = Vec3(-0.3, -0.3, -0.3);
  settings.spacing = Vec3(1.6 / 36, 1.6 / 34, 1.6 / 32);
  settings.threads = 2;
  const Volume volume = evaluate_ensemble(result, mask, settings);
  std::vector<double> density(volume.grid.size());
  for (std::size_t v = 0; v < density.size(); ++v) density[v] = density_at(volume, v);
  const Agreement a =
      compare_with_reconstruction(result.kernels, mask, settings.cutoff, volume.grid, volume.weight, density);
  print_message(
      "synthetic fit: %zu grid points, %zu clamped, %zu empty; largest difference from "
      "reconstruct_at: density %.3g, weight %.3g (relative)\n",
      a.points, a.clamped, a.empty, a.density, a.weight);
  assert_true(a.density <= 1e-12 && a.weight <= 1e-12);
  assert_true(a.clamped >= 10 && a.empty >= 1000);

  for (unsigned threads : {1u, 3u}) {
    settings.threads = threads;
    const Volume other = evaluate_ensemble(result, mask, settings);
    assert_true(other.weight == volume.weight && other.value_sum == volume.value_sum);
  }
}

#define CHECK_OK(call)                                                                       \
  do {                                                                                       \
    const egk_status status_ = (call);                                                       \
    if (status_ != EGK_OK)                                                                   \
      fail_msg("%s -> %s: %s", #call, egk_status_string(status_), egk_last_error_message()); \
  } while (0)

// The Blunt Fin through the C API (egk_read_file, egk_fit's defaults, egk_evaluate on 64^3): the
// DENSITY field equals reconstruct_at of the kernels egk_ensemble_get_kernel hands out. Skipped where
// the data is absent and under valgrind (the fit alone would take minutes).
void test_density_equals_reconstruction_blunt_fin(void**) {
  // Plain buffers: skip() jumps out of the function, past any destructor.
  const char* dir = std::getenv("EGK_DATA_DIR");
  char xyz[4096], q[4096];
  std::snprintf(xyz, sizeof xyz, "%s/bluntfinxyz.bin", dir && *dir ? dir : "/work/shared/data");
  std::snprintf(q, sizeof q, "%s/bluntfinq.bin", dir && *dir ? dir : "/work/shared/data");
  std::FILE* probe = std::fopen(xyz, "rb");
  const bool present = probe != nullptr;
  if (probe) std::fclose(probe);
  if (!present || std::getenv("EGK_UNDER_VALGRIND")) {
    print_message("SKIPPED: %s\n", present ? "under valgrind" : "no Blunt Fin data (set EGK_DATA_DIR)");
    skip();
  }
  egk_context context = nullptr;
  CHECK_OK(egk_context_create(&context));
  egk_read_options read;
  CHECK_OK(egk_read_options_default(&read));
  read.aux_path = q;
  CHECK_OK(egk_read_file(context, xyz, &read));
  egk_fit_options fit_options;
  CHECK_OK(egk_fit_options_default_v2(&fit_options));
  fit_options.threads = 2;
  egk_ensemble ensemble = nullptr;
  CHECK_OK(egk_fit(context, &fit_options, &ensemble));
  egk_eval_options eval;
  CHECK_OK(egk_eval_options_default(&eval));
  eval.threads = 2;
  egk_volume volume = nullptr;
  CHECK_OK(egk_evaluate(ensemble, &eval, &volume));
  egk_eval_stats stats;
  stats.struct_size = sizeof stats;
  CHECK_OK(egk_volume_get_stats(volume, &stats));
  Grid grid;
  for (int a = 0; a < 3; ++a)
    grid.dims[a] = stats.dims[a], grid.origin[a] = stats.origin[a], grid.spacing[a] = stats.spacing[a];
  std::vector<double> weight(grid.size()), density(grid.size());
  CHECK_OK(egk_volume_copy_field(volume, EGK_FIELD_WEIGHT, weight.data(), weight.size()));
  CHECK_OK(egk_volume_copy_field(volume, EGK_FIELD_DENSITY, density.data(), density.size()));
  egk_volume_release(volume);

  std::size_t count = 0;
  CHECK_OK(egk_ensemble_count(ensemble, &count));
  std::vector<Kernel> kernels(count);
  std::size_t sloped = 0;
  for (std::size_t i = 0; i < count; ++i) {
    egk_kernel k;
    k.struct_size = sizeof k;
    CHECK_OK(egk_ensemble_get_kernel(ensemble, i, &k));
    Kernel& out = kernels[i];
    for (int r = 0; r < 3; ++r) {
      out.center[r] = k.center[r], out.axes[r] = k.axes[r], out.gradient[r] = k.gradient[r];
      for (int c = 0; c < 3; ++c) out.rotation(r, c) = k.rotation[3 * r + c];
    }
    out.value = k.value, out.coefficient = k.coefficient, out.amplitude = k.amplitude, out.flags = k.flags;
    sloped += out.gradient != Vec3::Zero();
  }
  egk_ensemble_release(ensemble);
  egk_context_release(context);
  assert_true(sloped > count / 2);
  const Agreement a =
      compare_with_reconstruction(kernels, skip_mask(kernels), eval.cutoff, grid, weight, density);
  print_message(
      "Blunt Fin: %zu kernels (%zu with a gradient), %zu grid points, %zu clamped, %zu empty; largest "
      "difference from reconstruct_at: density %.3g, weight %.3g (relative)\n",
      count, sloped, a.points, a.clamped, a.empty, a.density, a.weight);
  assert_true(a.density <= 1e-12 && a.weight <= 1e-12);
}

}  // namespace

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_linear_field_exact),
      cmocka_unit_test(test_one_kernel_closed_form),
      cmocka_unit_test(test_density_equals_reconstruction),
      cmocka_unit_test(test_density_equals_reconstruction_blunt_fin),
  };
  return cmocka_run_group_tests(tests, nullptr, nullptr);
}
