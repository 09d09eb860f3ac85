// Step 5 of the data flow: minimisation of the kernel energy (paper section 3.4).
#pragma once
#include "energy.hpp"

namespace egk {

struct Minimum {
  Vec3 log_axes;
  Mat3 rotation;
  EnergyValue value;
  int iterations = 0;  // LM: accepted + rejected steps; PRAXIS: objective evaluations
};

// Levenberg-Marquardt on the residuals of energy_normal_equations, with the log-axes projected onto
// [log_lower, log_upper] after each step and the rotation updated multiplicatively (always orthonormal).
// Never returns a worse energy than the start.
Minimum minimize_lm(const Objective& objective, const Vec3& log_axes, const Mat3& rotation, double tolerance,
                    int max_iterations);

// NLopt LN_PRAXIS (Brent's modification of Powell's method) on (s, omega) with R = R0 exp([omega]x);
// s is clamped to the bounds inside the objective. seed fixes NLopt's (thread-local) random numbers so
// results do not depend on scheduling. Never returns a worse energy than the start.
Minimum minimize_praxis(const Objective& objective, const Vec3& log_axes, const Mat3& rotation,
                        double tolerance, int max_evaluations, unsigned long seed);

}  // namespace egk
