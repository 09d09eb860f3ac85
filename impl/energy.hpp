// Step 4 of the data flow: the fitting energy of one kernel (paper eq. 6) and its derivatives.
#pragma once
#include <Eigen/Core>

#include <cstdint>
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

// A shape objective for the reconstruction (reconstruct.hpp, R1), used by refit_for_reconstruction
// (minimize.hpp); a study, not an EnergyKind of fit() (examples/bench/reconstruct_probe.cpp measures it).
// For a quadratic field with Hessian H, (R1) with exact gradients and c = f errs by -1/2 tr(H M(x)),
//   M(x) = sum_j phi_j(x) (x - x_j)(x - x_j)^T,   phi_j = w_j / sum_i w_i,
// and the interpolating coefficients remove the part of that term which they can interpolate from its
// values at the data points. What is left is the part of M that oscillates inside the cells: the defect
//   D(x) = M(x) - sum_v lambda_v(x) M(x_v)
// at points x of a tetrahedron (x_v its vertices, lambda_v the barycentric coordinates), which vanishes at
// the vertices. The objective of one kernel k, all other kernels held fixed, is the quadrature over the
// tetrahedra incident to k (samples: centroid and edge midpoints) of |T D T|_F^2, T = Sigma_ref^(-1/2) the
// reference (PCA) kernel's inverse square-root covariance (D measured in the cell's own metric, so for all
// Hessians at once), normalised by the quadrature weight, plus penalty_weight * |log(T Sigma T)|_F^2 / 4
// (Sigma the kernel's covariance R diag(a^2) R^T: = |s - s_ref|^2 when only the axes change). The kernel's
// amplitude scales as 1 / (a b c) (its mass stays the reference's, as the refinement would keep it).
struct DefectPoint {
  Vec3 offset = Vec3::Zero();  // x - x_k
  Mat3 moment = Mat3::Zero();  // sum over the other kernels j of w_j(x) (x - x_j)(x - x_j)^T
  double weight = 0.0;         // sum over the other kernels of w_j(x)
};
struct DefectSample {
  std::uint32_t point = 0;       // the sample's DefectPoint
  std::uint32_t vertex[4] = {};  // the DefectPoints of its tetrahedron's vertices
  double lambda[4] = {};         // its barycentric coordinates
  double weight = 0.0;           // quadrature weight
};
struct DefectObjective {
  std::vector<DefectPoint> points;
  std::vector<DefectSample> samples;
  Mat3 normaliser = Mat3::Identity();      // T
  double mass = 1.0;                       // amplitude * a * b * c
  double q_max = 0.0;                      // truncation of the kernels, as (R1)'s
  Vec3 reference_log_axes = Vec3::Zero();  // the given (reference) kernel's log semi-axes: the start
  double penalty_weight = 0.0;
  double log_lower = -1e300, log_upper = 1e300;
};

// total: the objective; paper: the defect term alone.
EnergyValue defect_energy(const DefectObjective& objective, const Vec3& log_axes, const Mat3& rotation);

}  // namespace egk
