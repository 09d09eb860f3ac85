// Step 5 of the data flow: minimisation of the kernel energy (paper section 3.4).
#pragma once
#include <vector>

#include "energy.hpp"
#include "triangulation.hpp"

namespace egk {

struct Minimum {
  Vec3 log_axes;
  Mat3 rotation;
  EnergyValue value;
  int iterations = 0;  // LM: trial steps evaluated (accepted or rejected); PRAXIS: objective evaluations
};

// Levenberg-Marquardt on the residuals of energy_normal_equations, with the log-axes projected onto
// [log_lower, log_upper] after each step and the rotation updated multiplicatively (always orthonormal).
// Never returns a worse energy than the start. Stops when an accepted step lowers E by at most
// tolerance * E or the Gauss-Newton model promises no more than that. initial_damping: the Marquardt
// factor to start with (smaller = trust the Gauss-Newton step more, for starts near the minimum).
constexpr double kLmDamping = 1e-3;      // from a PCA guess or a restart
constexpr double kLmWarmDamping = 1e-4;  // from a warm start (the previous time step's kernel)
Minimum minimize_lm(const Objective& objective, const Vec3& log_axes, const Mat3& rotation, double tolerance,
                    int max_iterations, double initial_damping = kLmDamping);

// minimize_lm in two parts, so that a run explored to a loose tolerance can be finished at a tight one
// where it stopped (its normal equations, secant term and damping kept) without evaluating the point
// again: start_lm evaluates the start, continue_lm iterates until `tolerance` or until the run has
// taken max_iterations trials in all. A run object may be started again (its buffers are reused).
struct LmRun {
  Minimum current;
  Mat6 jtj, second_order;
  Vec6 jtr;
  JacobianRows rows, trial_rows;
  double damping = kLmDamping;
};
void start_lm(const Objective& objective, const Vec3& log_axes, const Mat3& rotation, LmRun& run,
              double initial_damping = kLmDamping);
void continue_lm(const Objective& objective, LmRun& run, double tolerance, int max_iterations);

// NLopt LN_PRAXIS (Brent's modification of Powell's method) on (s, omega) with R = R0 exp([omega]x);
// s is clamped to the bounds inside the objective. seed fixes NLopt's (thread-local) random numbers so
// results do not depend on scheduling. Never returns a worse energy than the start.
Minimum minimize_praxis(const Objective& objective, const Vec3& log_axes, const Mat3& rotation,
                        double tolerance, int max_evaluations, unsigned long seed);

// PRAXIS (as minimize_praxis) on the reconstruction's shape objective of one kernel (energy.hpp).
Minimum minimize_defect(const DefectObjective& objective, const Vec3& log_axes, const Mat3& rotation,
                        double tolerance, int max_evaluations, unsigned long seed);

// One Jacobi pass of the shape objective of (R1) (energy.hpp, DefectObjective)
// over an ensemble whose kernels have their shapes and amplitudes (a refined PCA or LM fit): every kernel
// that takes part (not a twin, a ghost point or DEGENERATE) is refitted by minimize_defect against all the
// others held at their given shapes, on the tetrahedra incident to it. Replaces axes and rotation, sets
// amplitude = given amplitude * (given volume / new volume) and energy = the objective; twins get their
// representative's. The caller refines again afterwards. Deterministic for any thread count.
struct DefectSettings {
  double penalty = 1.0;     // weight of |log(T Sigma T)|^2 / 4, the distance from the given kernel's shape
  double cutoff = 1e-3;     // kernel truncation, as (R1)'s
  double axis_bound = 3.0;  // semi-axes within [kAxisLowerBound, axis_bound] x the largest guide distance
  double tolerance = 1e-4;  // PRAXIS relative tolerance
  int max_evaluations = 400;
  unsigned threads = 1;
};
struct DefectStats {
  std::size_t kernels = 0;      // refitted
  double mean_before = 0.0;     // mean defect term at the given shapes
  double mean_after = 0.0;      // and at the result
  std::size_t evaluations = 0;  // objective evaluations, summed
  double seconds = 0.0;
};
DefectStats refit_for_reconstruction(std::vector<Kernel>& kernels, const std::vector<Tet>& tets,
                                     const std::vector<Index>& representative,
                                     const DefectSettings& settings);

}  // namespace egk
