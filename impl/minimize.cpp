#include "minimize.hpp"

#include <nlopt.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>

#include "geometry.hpp"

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

struct PraxisData {
  const Objective* objective;
  Mat3 base_rotation;
  int evaluations = 0;
};

double praxis_objective(unsigned n, const double* x, double* gradient, void* data) {
  (void)n;
  (void)gradient;  // derivative free
  auto* praxis = static_cast<PraxisData*>(data);
  ++praxis->evaluations;
  const Vec3 s = clamp_log_axes(*praxis->objective, Vec3(x[0], x[1], x[2]));
  const Mat3 rotation = praxis->base_rotation * rotation_exp(Vec3(x[3], x[4], x[5]));
  const double value = energy(*praxis->objective, s, rotation).total;
  return std::isfinite(value) ? value : HUGE_VAL;
}

}  // namespace

Minimum minimize_praxis(const Objective& objective, const Vec3& log_axes, const Mat3& rotation,
                        double tolerance, int max_evaluations, unsigned long seed) {
  Minimum start{clamp_log_axes(objective, log_axes), rotation, {}, 0};
  start.value = energy(objective, start.log_axes, start.rotation);
  PraxisData data{&objective, rotation};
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
  Minimum result{clamp_log_axes(objective, Vec3(x[0], x[1], x[2])),
                 rotation * rotation_exp(Vec3(x[3], x[4], x[5])),
                 {},
                 data.evaluations};
  start.iterations = data.evaluations;
  if (status < 0 || !std::isfinite(best)) return start;
  result.value = energy(objective, result.log_axes, result.rotation);
  return result.value.total <= start.value.total ? result : start;
}

}  // namespace egk
