#include "minimize.hpp"

#include <nlopt.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>

#include "geometry.hpp"
#include "guides.hpp"
#include "parallel.hpp"
#include "reconstruct.hpp"

namespace egk {
namespace {

Vec3 clamp_log_axes(const Objective& objective, const Vec3& s) {
  return s.cwiseMax(objective.log_lower).cwiseMin(objective.log_upper);
}

// NL2SOL's symmetric secant update (Dennis, Gay & Welsch 1981) of S, the estimate of sum_i r_i Hess(r_i)
// that Gauss-Newton leaves out: S+ dx = y# with y# = (J+ - J)^T r+ and y = J+^T r+ - J^T r (the gradient
// change), after S is shrunk by min(1, |dx.y#| / |dx.S dx|).
void secant_update(Mat6& second_order, const Vec6& dx, const Vec6& y, const Vec6& y_sharp) {
  const double y_dx = y.dot(dx);
  if (!(y_dx > 0.0)) return;
  const double curvature = dx.dot(second_order * dx);
  if (curvature != 0.0) second_order *= std::min(1.0, std::abs(dx.dot(y_sharp)) / std::abs(curvature));
  const Vec6 z = y_sharp - second_order * dx;
  second_order +=
      (z * y.transpose() + y * z.transpose()) / y_dx - (z.dot(dx) / (y_dx * y_dx)) * y * y.transpose();
  if (!second_order.allFinite()) second_order.setZero();
}

}  // namespace

void start_lm(const Objective& objective, const Vec3& log_axes, const Mat3& rotation, LmRun& run,
              double initial_damping) {
  run.current = Minimum{clamp_log_axes(objective, log_axes), rotation, {}, 0};
  run.current.value = energy_normal_equations(objective, run.current.log_axes, run.current.rotation, run.jtj,
                                              run.jtr, run.rows, nullptr, nullptr);
  run.second_order.setZero();
  run.damping = initial_damping;
}

void continue_lm(const Objective& objective, LmRun& run, double tolerance, int max_iterations) {
  Minimum& current = run.current;
  Mat6 trial_jtj;
  Vec6 trial_jtr, earlier_jtr;
  // The model Hessian of E/2 is J^T J + S. The guide points do not lie on any ellipsoid (large residuals),
  // where Gauss-Newton alone converges only linearly: S recovers the missing curvature from the gradients.
  Mat6& second_order = run.second_order;
  double& damping = run.damping;
  const double scale =
      objective.guides->weight_sum * objective.guides->max_radius * objective.guides->max_radius;
  while (current.iterations < max_iterations && current.value.total > 1e-28 * scale) {
    const Mat6 model = run.jtj + second_order;
    Mat6 system = model;
    for (int j = 0; j < 6; ++j) system(j, j) += damping * run.jtj(j, j) + 1e-15 * scale;
    const Vec6 step = system.ldlt().solve(-run.jtr);
    if (!step.allFinite()) break;
    // The model of the energy: E(s) ~ E + 2 s.J^T r + s.(J^T J + S) s. When the step it proposes promises
    // less than the tolerance (or S made it no descent direction), retry once with the Gauss-Newton
    // model alone, which then decides convergence: stop rather than let rounding-level failed trials
    // raise the damping to its limit (which took ~20 extra iterations per point).
    const double predicted = -2.0 * step.dot(run.jtr) - step.dot(model * step);
    if (predicted <= tolerance * current.value.total || !(step.dot(run.jtr) < 0.0)) {
      if (!second_order.isZero(0.0)) {
        second_order.setZero();
        continue;
      }
      break;
    }
    ++current.iterations;  // counts the trials: one energy and normal-equations evaluation each
    const Vec3 trial_axes = clamp_log_axes(objective, current.log_axes + step.head<3>());
    const Mat3 trial_rotation = current.rotation * rotation_exp(step.tail<3>());
    const EnergyValue trial = energy_normal_equations(objective, trial_axes, trial_rotation, trial_jtj,
                                                      trial_jtr, run.trial_rows, &run.rows, &earlier_jtr);
    if (trial.total < current.value.total) {
      const double decrease = current.value.total - trial.total;
      const bool converged = decrease <= tolerance * current.value.total;
      Vec6 dx;
      dx << trial_axes - current.log_axes, step.tail<3>();
      secant_update(second_order, dx, trial_jtr - run.jtr, trial_jtr - earlier_jtr);
      current.log_axes = trial_axes;
      current.rotation = trial_rotation;
      current.value = trial;
      run.jtj = trial_jtj;
      run.jtr = trial_jtr;
      run.rows.swap(run.trial_rows);
      damping = std::max(damping * 0.3, 1e-12);
      if (converged) break;
    } else {
      damping *= 10.0;
      if (damping > 1e12) break;
    }
  }
}

Minimum minimize_lm(const Objective& objective, const Vec3& log_axes, const Mat3& rotation, double tolerance,
                    int max_iterations, double initial_damping) {
  LmRun run;
  start_lm(objective, log_axes, rotation, run, initial_damping);
  continue_lm(objective, run, tolerance, max_iterations);
  return run.current;
}

namespace {

// PRAXIS on (s, omega) with R = R0 exp([omega]x) for any objective of a kernel's shape; `evaluate` returns
// the EnergyValue at clamped log-axes and a rotation.
using ShapeEnergy = std::function<EnergyValue(const Vec3& log_axes, const Mat3& rotation)>;

struct PraxisData {
  const ShapeEnergy* evaluate;
  Vec3 log_lower, log_upper;
  Mat3 base_rotation;
  int evaluations = 0;
};

Vec3 clamp_to(const PraxisData& data, const Vec3& s) {
  return s.cwiseMax(data.log_lower).cwiseMin(data.log_upper);
}

double praxis_objective(unsigned n, const double* x, double* gradient, void* data) {
  (void)n;
  (void)gradient;  // derivative free
  auto* praxis = static_cast<PraxisData*>(data);
  ++praxis->evaluations;
  const Vec3 s = clamp_to(*praxis, Vec3(x[0], x[1], x[2]));
  const Mat3 rotation = praxis->base_rotation * rotation_exp(Vec3(x[3], x[4], x[5]));
  const double value = (*praxis->evaluate)(s, rotation).total;
  return std::isfinite(value) ? value : HUGE_VAL;
}

Minimum praxis_shape(const ShapeEnergy& evaluate, double log_lower, double log_upper, const Vec3& log_axes,
                     const Mat3& rotation, double tolerance, int max_evaluations, unsigned long seed) {
  PraxisData data{&evaluate, Vec3::Constant(log_lower), Vec3::Constant(log_upper), rotation};
  Minimum start{clamp_to(data, log_axes), rotation, {}, 0};
  start.value = evaluate(start.log_axes, start.rotation);
  nlopt_opt optimizer = nlopt_create(NLOPT_LN_PRAXIS, 6);
  if (!optimizer) return start;
  nlopt_srand(seed);
  nlopt_set_min_objective(optimizer, praxis_objective, &data);
  nlopt_set_ftol_rel(optimizer, tolerance);
  nlopt_set_xtol_abs1(optimizer, 1e-9);
  nlopt_set_maxeval(optimizer, max_evaluations);
  const double initial_step[6] = {0.1, 0.1, 0.1, 0.1, 0.1, 0.1};
  nlopt_set_initial_step(optimizer, initial_step);
  double x[6] = {start.log_axes[0], start.log_axes[1], start.log_axes[2], 0.0, 0.0, 0.0};
  double best = HUGE_VAL;
  const nlopt_result status = nlopt_optimize(optimizer, x, &best);
  nlopt_destroy(optimizer);
  Minimum result{clamp_to(data, Vec3(x[0], x[1], x[2])),
                 rotation * rotation_exp(Vec3(x[3], x[4], x[5])),
                 {},
                 data.evaluations};
  start.iterations = data.evaluations;
  if (status < 0 || !std::isfinite(best)) return start;
  result.value = evaluate(result.log_axes, result.rotation);
  return result.value.total <= start.value.total ? result : start;
}

}  // namespace

Minimum minimize_praxis(const Objective& objective, const Vec3& log_axes, const Mat3& rotation,
                        double tolerance, int max_evaluations, unsigned long seed) {
  const ShapeEnergy evaluate = [&](const Vec3& s, const Mat3& r) { return energy(objective, s, r); };
  return praxis_shape(evaluate, objective.log_lower, objective.log_upper, log_axes, rotation, tolerance,
                      max_evaluations, seed);
}

Minimum minimize_defect(const DefectObjective& objective, const Vec3& log_axes, const Mat3& rotation,
                        double tolerance, int max_evaluations, unsigned long seed) {
  const ShapeEnergy evaluate = [&](const Vec3& s, const Mat3& r) { return defect_energy(objective, s, r); };
  return praxis_shape(evaluate, objective.log_lower, objective.log_upper, log_axes, rotation, tolerance,
                      max_evaluations, seed);
}

namespace {

bool takes_part(const Kernel& kernel) {
  return (kernel.flags & (kFlagDuplicate | kFlagGhostPoint)) == 0;
}

// Sum over the ensemble's kernels of w(x) and w(x) (x - x_j)(x - x_j)^T.
DefectPoint sums_at(const Reconstruction& r, const Vec3& x) {
  DefectPoint point;
  const double ln4 = std::log(4.0);
  r.tree.for_each_containing(x, [&](std::uint32_t t) {
    const KernelTerm& term = r.terms[t];
    const Vec3 d = x - term.center;
    const double q = d.dot(term.quadric * d);
    if (q > r.q_max) return;
    const double w = term.amplitude * std::exp(-ln4 * q);
    point.weight += w;
    point.moment.noalias() += w * d * d.transpose();
  });
  return point;
}

constexpr int kSamplesPerTet = 7;  // centroid, 6 edge midpoints
constexpr int kEdges[6][2] = {{0, 1}, {0, 2}, {0, 3}, {1, 2}, {1, 3}, {2, 3}};

Vec3 sample_point(const std::vector<Kernel>& kernels, const Tet& t, int sample, double lambda[4]) {
  for (int v = 0; v < 4; ++v) lambda[v] = 0.0;
  if (sample == 0) {
    for (int v = 0; v < 4; ++v) lambda[v] = 0.25;
  } else {
    lambda[kEdges[sample - 1][0]] = lambda[kEdges[sample - 1][1]] = 0.5;
  }
  Vec3 x = Vec3::Zero();
  for (int v = 0; v < 4; ++v) x += lambda[v] * kernels[t[v]].center;
  return x;
}

double tet_volume(const std::vector<Kernel>& kernels, const Tet& t) {
  const Vec3& p0 = kernels[t[0]].center;
  const Vec3 a = kernels[t[1]].center - p0, b = kernels[t[2]].center - p0, c = kernels[t[3]].center - p0;
  const double volume = std::abs(a.dot(b.cross(c))) / 6.0;
  return volume > 1e-12 * a.norm() * b.norm() * c.norm() ? volume : 0.0;
}

}  // namespace

DefectStats refit_for_reconstruction(std::vector<Kernel>& kernels, const std::vector<Tet>& tets,
                                     const std::vector<Index>& representative,
                                     const DefectSettings& settings) {
  const auto start = std::chrono::steady_clock::now();
  DefectStats stats;
  const std::size_t n = kernels.size();
  std::vector<char> skip(n);
  for (std::size_t i = 0; i < n; ++i) skip[i] = !takes_part(kernels[i]);
  const Reconstruction reference = stored_reconstruction(kernels, skip, settings.cutoff);
  const unsigned threads = std::max(1u, settings.threads);
  // 1. The reference ensemble's sums at every point and at every tetrahedron's samples.
  std::vector<DefectPoint> at_point(n), at_sample(tets.size() * kSamplesPerTet);
  std::vector<double> volume(tets.size());
  parallel_for(
      n, threads, 256,
      [&](std::size_t begin, std::size_t end) {
        for (std::size_t i = begin; i < end; ++i)
          if (representative[i] == Index(i)) at_point[i] = sums_at(reference, kernels[i].center);
      },
      ProgressPoll());
  parallel_for(
      tets.size(), threads, 256,
      [&](std::size_t begin, std::size_t end) {
        double lambda[4];
        for (std::size_t t = begin; t < end; ++t) {
          volume[t] = tet_volume(kernels, tets[t]);
          if (volume[t] == 0.0) continue;
          for (int s = 0; s < kSamplesPerTet; ++s)
            at_sample[t * kSamplesPerTet + s] = sums_at(reference, sample_point(kernels, tets[t], s, lambda));
        }
      },
      ProgressPoll());
  const Incidence incidence = build_incidence(n, tets);
  // 2. Each kernel against the others held fixed.
  std::vector<Index> work;
  for (std::size_t i = 0; i < n; ++i)
    if (representative[i] == Index(i) && takes_part(kernels[i]) && !(kernels[i].flags & kFlagDegenerate))
      work.push_back(Index(i));
  std::vector<Kernel> result = kernels;
  std::vector<double> before(work.size(), 0.0), after(work.size(), 0.0);
  std::vector<int> evaluations(work.size(), 0);
  const double ln4 = std::log(4.0);
  parallel_for(
      work.size(), threads, 64,
      [&](std::size_t begin, std::size_t end) {
        DefectObjective objective;
        std::vector<std::pair<Index, std::uint32_t>> local;  // global point -> local point
        for (std::size_t w = begin; w < end; ++w) {
          const Index k = work[w];
          const Kernel& kernel = kernels[k];
          const Mat3 quadric = quadric_of(kernel);
          objective.points.clear();
          objective.samples.clear();
          local.clear();
          // The point's own term (reference shape) comes out of the sums: the objective adds it back.
          auto add_point = [&](const Vec3& x, const DefectPoint& sums) {
            DefectPoint p = sums;
            p.offset = x - kernel.center;
            const double q = p.offset.dot(quadric * p.offset);
            if (q <= reference.q_max) {
              const double wk = kernel.amplitude * std::exp(-ln4 * q);
              p.weight = std::max(0.0, p.weight - wk);
              p.moment -= wk * p.offset * p.offset.transpose();
            }
            objective.points.push_back(p);
            return std::uint32_t(objective.points.size() - 1);
          };
          auto vertex_point = [&](Index v) {
            for (const auto& [global, index] : local)
              if (global == v) return index;
            const std::uint32_t index = add_point(kernels[v].center, at_point[v]);
            local.emplace_back(v, index);
            return index;
          };
          for (Index e = incidence.start[k]; e < incidence.start[k + 1]; ++e) {
            const std::size_t t = std::size_t(incidence.tets[e]);
            if (volume[t] == 0.0) continue;
            std::uint32_t vertex[4];
            for (int v = 0; v < 4; ++v) vertex[v] = vertex_point(tets[t][v]);
            double lambda[4];
            for (int s = 0; s < kSamplesPerTet; ++s) {
              DefectSample sample;
              const Vec3 x = sample_point(kernels, tets[t], s, lambda);
              sample.point = add_point(x, at_sample[t * kSamplesPerTet + s]);
              for (int v = 0; v < 4; ++v) sample.vertex[v] = vertex[v], sample.lambda[v] = lambda[v];
              sample.weight = volume[t] / kSamplesPerTet;
              objective.samples.push_back(sample);
            }
          }
          if (objective.samples.empty()) continue;
          objective.normaliser =
              kernel.rotation * kernel.axes.cwiseInverse().asDiagonal() * kernel.rotation.transpose();
          objective.mass = kernel.amplitude * kernel.axes.prod();
          objective.q_max = reference.q_max;
          objective.reference_log_axes = kernel.axes.array().log();
          objective.penalty_weight = settings.penalty;
          const double radius = kernel.guide_radius > 0.0 ? kernel.guide_radius : kernel.axes.maxCoeff();
          objective.log_lower = std::log(kAxisLowerBound * radius);
          objective.log_upper = std::log(settings.axis_bound * radius);
          const Minimum minimum =
              minimize_defect(objective, objective.reference_log_axes, kernel.rotation, settings.tolerance,
                              settings.max_evaluations, 1000003ul + std::size_t(k));
          before[w] = defect_energy(objective, objective.reference_log_axes, kernel.rotation).paper;
          after[w] = minimum.value.paper;
          evaluations[w] = minimum.iterations;
          Kernel& out = result[k];
          out.axes = minimum.log_axes.array().exp();
          out.rotation = minimum.rotation;
          out.amplitude = objective.mass / out.axes.prod();
          out.energy = minimum.value.total;
        }
      },
      ProgressPoll());
  for (std::size_t i = 0; i < n; ++i)
    if (representative[i] != Index(i) && takes_part(kernels[i])) {
      const Kernel& rep = result[representative[i]];
      result[i].axes = rep.axes, result[i].rotation = rep.rotation, result[i].amplitude = rep.amplitude;
      result[i].energy = rep.energy;
    }
  for (std::size_t w = 0; w < work.size(); ++w) {
    stats.mean_before += before[w] / double(work.size());
    stats.mean_after += after[w] / double(work.size());
    stats.evaluations += std::size_t(evaluations[w]);
  }
  stats.kernels = work.size();
  kernels.swap(result);
  stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return stats;
}

}  // namespace egk
