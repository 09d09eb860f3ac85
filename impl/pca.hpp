// Step 3 of the data flow: the PCA initial guess of a kernel (paper section 3.2).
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

}  // namespace egk
