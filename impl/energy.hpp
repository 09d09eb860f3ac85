// Step 4 of the data flow: the fitting energy of one kernel (paper eq. 6) and its derivatives.
#pragma once
#include <Eigen/Core>

#include <vector>

#include "guides.hpp"

namespace egk {

using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;

// E(s, R) = sum_i w_i d_i^2 + P * sum_j (s_j - s_ref_j)^2, with s_j = ln(semi-axis j), d_i the signed
// orthogonal distance of guide i to the ellipsoid (R, exp(s)), and P = mu * W * rbar^2 (W = sum w_i,
// rbar^2 = sum w_i |u_i|^2 / W) for the default energy, P = 0 for the paper's energy. The penalty ties
// the kernel to the PCA shape and removes the flat valley of the paper's energy on grids (a box cell's
// eight guides lie on a whole family of ellipsoids, down to cylinders).
struct Objective {
  const GuideSet* guides = nullptr;
  Vec3 reference_log_axes = Vec3::Zero();
  double penalty_weight = 0.0;
  double log_lower = -1e300, log_upper = 1e300;  // bounds on every s_j
  // Optional, one per guide point: the distance solver's Lagrange parameter from the previous
  // evaluation, used as its next starting guess (closest_point_on_ellipsoid's t_hint). Results do not
  // depend on it beyond the root finder's 1e-15 tolerance; only the iteration count does.
  std::vector<double>* root_hints = nullptr;
};

struct EnergyValue {
  double total = 0.0;  // the objective
  double paper = 0.0;  // sum_i w_i d_i^2 alone
};

EnergyValue energy(const Objective& objective, const Vec3& log_axes, const Mat3& rotation);

// The unweighted derivative rows dd_i/d(s, omega) of one evaluation, one per guide point (zero where
// the closest point has no normal), which LM keeps for its secant term.
using JacobianRows = std::vector<Vec6>;

// energy(), plus the Gauss-Newton normal equations J^T J and J^T r of the residuals
// r_i = sqrt(w_i) d_i (and sqrt(P) (s_j - s_ref_j)) with respect to (s, omega), where the rotation is
// perturbed as R exp([omega]x) around omega = 0. The distance derivative follows from the implicit
// surface F(y) = y^T D y - 1, D = diag(exp(-2 s)), at the closest point y*: dd/dtheta = F_theta/|grad F|,
// i.e. dd/ds_j = -(y*_j^2 / e_j^2)/|D y*| and dd/domega = (D y* x y*)/|D y*|.
EnergyValue energy_normal_equations(const Objective& objective, const Vec3& log_axes, const Mat3& rotation,
                                    Mat6& jtj, Vec6& jtr);
// The same, also writing this evaluation's rows to `rows` (resized) and, given the rows of an earlier
// evaluation, `earlier_jtr` = J_earlier^T r of this evaluation's residuals (the y# of NL2SOL's secant
// update).
EnergyValue energy_normal_equations(const Objective& objective, const Vec3& log_axes, const Mat3& rotation,
                                    Mat6& jtj, Vec6& jtr, JacobianRows& rows,
                                    const JacobianRows* earlier_rows, Vec6* earlier_jtr);

}  // namespace egk
