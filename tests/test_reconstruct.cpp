// C++ unit tests of impl/reconstruct: least-squares gradients, the kernel tree, interpolating
// coefficients, the overshoot limiter and determinism, each against a closed form or a brute-force sum.
#include <algorithm>
#include <cmath>
#include <limits>
#include <cstdio>
#include <functional>
#include <random>
#include <vector>

#include "pipeline.hpp"
#include "reconstruct.hpp"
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

using Field = std::function<double(const Vec3&)>;

// A structured nx*ny*nz grid on [0,1]^3 whose interior points are moved by up to `jitter` spacings; z
// optionally stretched towards 0 like a boundary layer (z_k = ((1 + g)^k - 1) / ((1 + g)^(nz-1) - 1)).
FitInput grid_input(std::size_t nx, std::size_t ny, std::size_t nz, double jitter, double growth,
                    unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> offset(-jitter, jitter);
  FitInput input;
  input.nx = nx, input.ny = ny, input.nz = nz;
  auto z_of = [&](std::size_t k) {
    if (growth == 0.0) return double(k) / double(nz - 1);
    return (std::pow(1.0 + growth, double(k)) - 1.0) / (std::pow(1.0 + growth, double(nz - 1)) - 1.0);
  };
  for (std::size_t k = 0; k < nz; ++k)
    for (std::size_t j = 0; j < ny; ++j)
      for (std::size_t i = 0; i < nx; ++i) {
        Vec3 p(double(i) / double(nx - 1), double(j) / double(ny - 1), z_of(k));
        const bool inner = i > 0 && j > 0 && k > 0 && i + 1 < nx && j + 1 < ny && k + 1 < nz;
        if (inner) {
          p[0] += offset(rng) / double(nx - 1);
          p[1] += offset(rng) / double(ny - 1);
          p[2] += offset(rng) * (z_of(k + 1) - z_of(k - 1)) / 2.0;
        }
        input.points.push_back(p);
      }
  return input;
}

// The fit of the pipeline (cells, LM, ghosts), with the field's values.
FitResult fitted(FitInput input, const Field& field) {
  input.values.clear();
  for (const Vec3& p : input.points) input.values.push_back(field(p));
  FitSettings settings;
  settings.topology = Topology::Cells;
  settings.ghosts = true;
  settings.threads = 2;
  return fit(input, settings);
}

// Random points in [lo, hi]^3.
std::vector<Vec3> random_points(std::size_t count, double lo, double hi, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(lo, hi);
  std::vector<Vec3> points(count);
  for (Vec3& p : points) p = Vec3(u(rng), u(rng), u(rng));
  return points;
}

// (R1) summed over every kernel of the reconstruction, without the tree.
double brute_force(const Reconstruction& r, const Vec3& x, double* weight) {
  double total = 0.0, sum = 0.0;
  for (const KernelTerm& t : r.terms) {
    const Vec3 d = x - t.center;
    const double q = d.dot(t.quadric * d);
    if (q > r.q_max) continue;
    const double w = t.amplitude * std::pow(0.25, q);
    total += w;
    sum += w * (t.coefficient + t.gradient.dot(d));
  }
  *weight = total;
  return total > 0.0 ? std::clamp(sum / total, r.lo, r.hi) : 0.0;
}

ReconstructSettings plain(CoefficientSolver solver, Limiter limiter) {
  ReconstructSettings s;
  s.solver = solver;
  s.limiter = limiter;
  s.threads = 2;
  return s;
}

// Gradients of a linear field are exact (to rounding) on a jittered grid, boundary points included, and
// (R1) with them and c = f reproduces the field wherever a kernel reaches.
void test_linear_field_exact(void**) {
  const Vec3 slope(0.7, -1.3, 2.1);
  const Field linear = [&](const Vec3& x) { return 0.4 + slope.dot(x); };
  const FitResult fit_result = fitted(grid_input(9, 8, 7, 0.3, 0.0, 1), linear);
  std::size_t flat = 0;
  const std::vector<Vec3> gradients =
      estimate_gradients(fit_result.kernels, fit_result.tets, fit_result.representative, 2, &flat);
  assert_int_equal(flat, 0);
  for (const Vec3& g : gradients) assert_true((g - slope).norm() < 1e-11 * slope.norm());
  const Reconstruction r =
      prepare_reconstruction(fit_result.kernels, fit_result.tets, fit_result.representative,
                             plain(CoefficientSolver::None, Limiter::None));
  int reached = 0;
  for (const Vec3& x : random_points(2000, 0.0, 1.0, 2)) {
    double weight = 0.0;
    const double f = reconstruct_at(r, x, &weight);
    if (weight == 0.0) continue;
    ++reached;
    assert_true(std::abs(f - linear(x)) < 1e-11);
  }
  assert_int_equal(reached, 2000);  // the unit box is covered
  // The sweeps leave a linear field alone: its residual is zero from the start.
  const Reconstruction swept = prepare_reconstruction(fit_result.kernels, fit_result.tets,
                                                      fit_result.representative, ReconstructSettings{});
  for (const Vec3& x : random_points(200, 0.0, 1.0, 3))
    assert_true(std::abs(reconstruct_at(swept, x) - linear(x)) < 1e-10);
}

// The tree finds exactly the kernels a brute-force sum over all of them finds (also outside every kernel,
// where f is 0), and twins and ghost points take no part.
void test_tree_against_brute_force(void**) {
  FitInput input = grid_input(10, 9, 8, 0.35, 0.0, 4);
  input.points[124] = input.points[123];  // twins: 124 shares 123's kernel
  input.ghost_points.assign(input.points.size(), 0);
  input.ghost_points[5] = input.ghost_points[400] = 1;
  const Field wave = [](const Vec3& x) { return std::sin(6.0 * x[0] + 3.0 * x[1]) * std::cos(4.0 * x[2]); };
  const FitResult fit_result = fitted(input, wave);
  const Reconstruction r =
      prepare_reconstruction(fit_result.kernels, fit_result.tets, fit_result.representative,
                             plain(CoefficientSolver::Sweeps, Limiter::Clamp));
  assert_int_equal(r.terms.size(), input.points.size() - 3);  // the twin and the two ghost points
  for (const KernelTerm& t : r.terms) assert_true(t.kernel != 124 && t.kernel != 5 && t.kernel != 400);
  int outside = 0;
  for (const Vec3& x : random_points(3000, -0.6, 1.6, 5)) {
    double w_tree = 0.0, w_brute = 0.0;
    const double f_tree = reconstruct_at(r, x, &w_tree);
    const double f_brute = brute_force(r, x, &w_brute);
    assert_true(std::abs(w_tree - w_brute) <= 1e-12 * std::max(1.0, w_brute));
    assert_true(std::abs(f_tree - f_brute) <= 1e-12);
    outside += w_brute == 0.0;
    if (w_brute == 0.0) assert_true(f_tree == 0.0);
  }
  assert_true(outside > 100);
  // Batches give the single-point values.
  const std::vector<Vec3> points = random_points(500, 0.0, 1.0, 6);
  std::vector<double> values, weights;
  reconstruct_points(r, points, values, &weights, 3);
  for (std::size_t i = 0; i < points.size(); ++i) {
    double w = 0.0;
    assert_true(values[i] == reconstruct_at(r, points[i], &w) && weights[i] == w);
  }
}

// Converged sweeps and BiCGSTAB make (R1) interpolate the data at the points.
void test_coefficients_interpolate(void**) {
  const Field wave = [](const Vec3& x) { return std::sin(5.0 * x[0] + 2.0 * x[1]) * std::cos(3.0 * x[2]); };
  const FitResult fit_result = fitted(grid_input(11, 10, 9, 0.25, 0.0, 7), wave);
  for (CoefficientSolver solver : {CoefficientSolver::Sweeps, CoefficientSolver::BiCgStab}) {
    ReconstructSettings s = plain(solver, Limiter::None);
    s.max_sweeps = 500;
    s.sweep_stall = 1.0;
    s.krylov_tolerance = 1e-12;
    s.coefficient_margin = 1e9;  // bounds that never bind
    const Reconstruction r =
        prepare_reconstruction(fit_result.kernels, fit_result.tets, fit_result.representative, s);
    double worst = 0.0;
    for (std::size_t i = 0; i < fit_result.kernels.size(); ++i) {
      double w = 0.0;
      worst = std::max(
          worst, std::abs(brute_force(r, fit_result.kernels[i].center, &w) - fit_result.kernels[i].value));
    }
    assert_true(worst < 1e-8);
    assert_true(r.stats.residual_after < 1e-9 && r.stats.residual_before > 1e-4);
  }
}

// Blob and step fields: without a limiter (R1) with interpolating coefficients leaves the data's range by
// more than 5 %; Clamp and Vertex hold every value within 5 % of it, and Support without any clamp.
void test_limiter_bound(void**) {
  const Field step = [](const Vec3& x) { return x[0] + 0.3 * x[1] > 0.55 ? 1.0 : 0.0; };
  const Field blob = [](const Vec3& x) {
    return std::exp(-(x - Vec3(0.5, 0.5, 0.5)).squaredNorm() / (2 * 0.08 * 0.08));
  };
  const FitInput input = grid_input(14, 13, 12, 0.3, 0.0, 8);
  const std::vector<Vec3> points = random_points(20000, 0.0, 1.0, 9);
  for (int which = 0; which < 2; ++which) {
    const Field& field = which == 0 ? step : blob;
    const FitResult fit_result = fitted(input, field);
    double lo = HUGE_VAL, hi = -HUGE_VAL;
    for (const Kernel& k : fit_result.kernels) lo = std::min(lo, k.value), hi = std::max(hi, k.value);
    const double slack = 0.05 * (hi - lo);
    auto overshoot = [&](Limiter limiter) {
      ReconstructSettings s = plain(CoefficientSolver::Sweeps, limiter);
      s.max_sweeps = 10;
      const Reconstruction r =
          prepare_reconstruction(fit_result.kernels, fit_result.tets, fit_result.representative, s);
      double worst = 0.0;
      for (const Vec3& x : points) {
        double w = 0.0;
        const double f = reconstruct_at(r, x, &w);
        if (w > 0.0) worst = std::max({worst, f - hi, lo - f});
      }
      return worst;
    };
    if (which == 0) assert_true(overshoot(Limiter::None) > 5.0 * slack);  // the step rings
    assert_true(overshoot(Limiter::Clamp) <= slack * (1 + 1e-12));
    assert_true(overshoot(Limiter::Vertex) <= slack * (1 + 1e-12));
    assert_true(overshoot(Limiter::Support) <= slack * (1 + 1e-12));
  }
}

// On a boundary-layer grid (wall spacing 1e-4 of the height) every solver keeps every coefficient within
// its bounds, recomputed here from the mesh: the values of the point and its neighbours, widened by the
// margin.
void test_bounded_coefficients_boundary_layer(void**) {
  const Field layer = [](const Vec3& x) { return std::tanh(x[2] / 0.002) + 0.3 * std::sin(4.0 * x[0]); };
  const FitResult fit_result = fitted(grid_input(12, 10, 30, 0.2, 0.35, 10), layer);
  const std::vector<Kernel>& kernels = fit_result.kernels;
  std::vector<double> lo(kernels.size()), hi(kernels.size());
  for (std::size_t i = 0; i < kernels.size(); ++i) lo[i] = hi[i] = kernels[i].value;
  for (const Tet& t : fit_result.tets)
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b) {
        lo[t[a]] = std::min(lo[t[a]], kernels[t[b]].value);
        hi[t[a]] = std::max(hi[t[a]], kernels[t[b]].value);
      }
  for (CoefficientSolver solver :
       {CoefficientSolver::Sweeps, CoefficientSolver::BiCgStab, CoefficientSolver::Tikhonov}) {
    ReconstructSettings s = plain(solver, Limiter::None);
    s.max_sweeps = 100;
    s.sweep_stall = 1.0;
    const Reconstruction r = prepare_reconstruction(kernels, fit_result.tets, fit_result.representative, s);
    for (const KernelTerm& t : r.terms) {
      const std::size_t i = std::size_t(t.kernel);
      const double m = s.coefficient_margin * (hi[i] - lo[i]);
      assert_true(std::isfinite(t.coefficient) && std::isfinite(t.gradient.norm()));
      assert_true(t.coefficient >= lo[i] - m - 1e-15 && t.coefficient <= hi[i] + m + 1e-15);
    }
    assert_true(r.stats.residual_after <= r.stats.residual_before);
  }
}

// Gradients, coefficients and evaluation do not depend on the thread count.
void test_deterministic_across_threads(void**) {
  const Field wave = [](const Vec3& x) { return std::sin(7.0 * x[0]) * std::cos(5.0 * x[1] + x[2]); };
  const FitResult fit_result = fitted(grid_input(12, 11, 10, 0.3, 0.2, 11), wave);
  const std::vector<Vec3> points = random_points(3000, 0.0, 1.0, 12);
  std::vector<double> reference_values;
  Reconstruction reference;
  // Threads, and bytes of Phi the sweeps may keep: all of it, none (every row computed again at each
  // sweep), part of it.
  const std::pair<unsigned, std::size_t> runs[] = {{1u, std::numeric_limits<std::size_t>::max()},
                                                   {2u, std::numeric_limits<std::size_t>::max()},
                                                   {3u, std::numeric_limits<std::size_t>::max()},
                                                   {2u, 0},
                                                   {3u, 200000}};
  for (const auto& [threads, budget] : runs) {
    ReconstructSettings s;
    s.threads = threads;
    s.limiter = Limiter::Vertex;
    s.stored_budget = budget;
    Reconstruction r =
        prepare_reconstruction(fit_result.kernels, fit_result.tets, fit_result.representative, s);
    std::vector<double> values;
    reconstruct_points(r, points, values, nullptr, threads);
    if (reference.terms.empty()) {
      assert_true(r.stats.sweeps > 0);  // the sweeps use Phi more than once
      reference = std::move(r);
      reference_values = values;
      continue;
    }
    assert_int_equal(r.terms.size(), reference.terms.size());
    for (std::size_t s_index = 0; s_index < r.terms.size(); ++s_index) {
      assert_true(r.terms[s_index].coefficient == reference.terms[s_index].coefficient);
      assert_true(r.terms[s_index].gradient == reference.terms[s_index].gradient);
    }
    assert_true(values == reference_values);
  }
}

}  // namespace

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_linear_field_exact),
      cmocka_unit_test(test_tree_against_brute_force),
      cmocka_unit_test(test_coefficients_interpolate),
      cmocka_unit_test(test_limiter_bound),
      cmocka_unit_test(test_bounded_coefficients_boundary_layer),
      cmocka_unit_test(test_deterministic_across_threads),
  };
  return cmocka_run_group_tests(tests, nullptr, nullptr);
}
