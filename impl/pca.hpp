// Step 3 of the data flow: the initial guesses of a kernel: the paper's PCA guess (section 3.2) and an
// algebraic ellipsoid fit, the second start of the LM search (docs/fitting.md).
#pragma once
#include "guides.hpp"

namespace egk {

struct Ellipsoid {
  Mat3 rotation = Mat3::Identity();  // columns: axes, proper rotation (det = +1)
  Vec3 axes = Vec3::Ones();          // sorted descending
};

// Eigen-decomposition of M = sum w_i u_i u_i^T / sum w_i (u_i relative to the point); semi-axes
// a_j = sqrt(3 lambda_j), which makes the weighted mean of u^T Q u equal 1 (for a box Voronoi cell the
// ellipsoid passes through its corners). Returns false when the guides are flat (lambda_min <=
// 1e-9 lambda_max) or empty; `guess` is then untouched.
bool pca_guess(const GuideSet& guides, Ellipsoid& guess);

// The algebraic fit of an ellipsoid centred at the point: the symmetric M minimising
// sum_i w_i (u_i^T M u_i - 1)^2 (linear least squares in M's 6 entries), then M = R diag(a^-2) R^T.
// Exact when the guides lie on an ellipsoid; otherwise it weights the residuals differently from the
// orthogonal distances of eq. 6, and so often starts LM in another basin than the PCA guess does.
// Returns false (`guess` untouched) when M is not positive definite (about 1 random Delaunay point in 8)
// or the guides do not determine it.
bool algebraic_guess(const GuideSet& guides, Ellipsoid& guess);

}  // namespace egk
