// Reconstruction of a scalar field from an ensemble: first-order kernel terms, interpolating coefficients
// and an overshoot limiter. With w_k(x) = amp_k 0.25^((x-x_k)^T Q_k (x-x_k)) truncated where
// 0.25^q < cutoff (as the resampler),
//
//   f(x) = sum_k w_k(x) (c_k + grad_k . (x - x_k)) / sum_k w_k(x),                          (R1)
//
// which is the paper's normalised sum (section 4) for c_k = f_k, grad_k = 0, and is exact for linear
// fields when grad_k is the field's gradient and c_k = f_k (the weights sum to 1).
#pragma once
#include <cmath>
#include <cstdint>
#include <vector>

#include "parallel.hpp"
#include "pipeline.hpp"
#include "settings.hpp"
#include "triangulation.hpp"

namespace egk {

// Coefficients so that (R1) meets the data at the points x_j: R(c)_j = (Phi c)_j + G_j with the
// row-stochastic Phi_jk = w_k(x_j) / sum_i w_i(x_j) and the gradient terms G_j = sum_k Phi_jk grad_k . (x_j -
// x_k); every solver projects c onto the bounds of coefficient_margin (P) and never returns a worse residual
// than c = f.
enum class CoefficientSolver {
  None,      // c_k = f_k
  Sweeps,    // residual correction c <- P(c + (f - R(c))), at most max_sweeps times (default)
  BiCgStab,  // Eigen's BiCGSTAB on Phi c = f - G, then projected onto the bounds
  Tikhonov,  // min |Phi c - (f - G)|^2 + lambda |c - f|^2 (Eigen's LSCG), then projected
};

enum class Limiter {
  None,
  Clamp,    // f(x) clamped to the data's range +- limiter_margin (default)
  Vertex,   // Clamp, and each gradient scaled so that c_k + grad_k . d stays within the point's and its
            // neighbours' range (+- vertex_margin of it) at the mesh neighbours (Barth & Jespersen 1989)
  Support,  // each gradient scaled so that c_k + grad_k . d stays within the data's range +- limiter_margin
            // over the whole truncated support (no clamp needed: (R1) is a convex combination)
};

struct ReconstructSettings {
  double cutoff = 1e-3;  // kernel truncation, as the resampler's
  bool gradients = true;
  CoefficientSolver solver = CoefficientSolver::Sweeps;
  int max_sweeps = 20;
  // Sweeps stop early once a sweep lowers the RMS residual at the points by less than this factor
  // (|r_new| > sweep_stall |r_old|): the rest lies in Phi's ill-conditioned modes.
  double sweep_stall = 0.9;
  double tikhonov = 1e-2;  // lambda of CoefficientSolver::Tikhonov
  int max_krylov_iterations = 200;
  double krylov_tolerance = 1e-8;
  // c_k is kept within [lo_k - m r_k, hi_k + m r_k], lo_k/hi_k/r_k the min/max/range of the values of
  // the point and its mesh neighbours, m = coefficient_margin.
  double coefficient_margin = 0.5;
  Limiter limiter = Limiter::Clamp;
  double limiter_margin = 0.05;  // fraction of the data's range allowed outside it
  double vertex_margin = 0.0;    // Vertex: fraction of the local range allowed outside it
  unsigned threads = 1;          // >= 1
  // Bytes of Phi the sweeps keep stored (about 55 entries of 12 bytes per point on uniform random
  // points); the rows beyond are computed again at each sweep, with the same numbers.
  std::size_t stored_budget = stored_matrix_budget();
};

// Stabbing queries over the kernels' truncated bounding boxes: a bounding-volume hierarchy (median
// splits of the box centres along the longest axis, 4 kernels a leaf), built in a fixed order so that
// every query visits the kernels in the same order whatever the thread count.
struct KernelTree {
  struct Node {
    Vec3 lo, hi;
    std::uint32_t begin = 0, end = 0;   // leaf: slots [begin, end) of `order`
    std::uint32_t left = 0, right = 0;  // inner node: children (0 = leaf)
  };
  std::vector<Node> nodes;
  std::vector<std::uint32_t> order;  // slot -> term

  void build(const std::vector<Vec3>& lo, const std::vector<Vec3>& hi);
  // Calls visit(term) for every term whose box contains x.
  template <class Visit>
  void for_each_containing(const Vec3& x, Visit&& visit) const;
};

// One kernel's part of (R1).
struct KernelTerm {
  Vec3 center = Vec3::Zero();
  Mat3 quadric = Mat3::Identity();
  double amplitude = 1.0;
  double coefficient = 0.0;
  Vec3 gradient = Vec3::Zero();
  Index kernel = 0;  // index in the ensemble
};

struct Reconstruction {
  std::vector<KernelTerm> terms;  // the kernels that take part, in ensemble order
  KernelTree tree;
  double q_max = 0.0;                    // truncation: q > q_max contributes nothing
  double lo = -HUGE_VAL, hi = HUGE_VAL;  // f(x) is clamped to [lo, hi]
  ReconstructStats stats;
};

// Per kernel of the ensemble (twins get their representative's, ghost points 0): the gradient of the
// weighted least-squares plane through the point's value and its mesh neighbours' values,
//   grad = argmin sum_j |d_j|^-2 (f_j - f_k - grad . d_j)^2,   d_j = x_j - x_k,
// solved by the pseudo-inverse of the 3x3 normal matrix (eigenvalues below 1e-6 of the largest are
// dropped: a direction the neighbours do not span gets no slope). Neighbours are the points sharing a
// tetrahedron (representative indices); ghost points count as neighbours with their own values.
// `flat` (may be null) counts the kernels with a dropped direction.
std::vector<Vec3> estimate_gradients(const std::vector<Kernel>& kernels, const std::vector<Tet>& tets,
                                     const std::vector<Index>& representative, unsigned threads,
                                     std::size_t* flat = nullptr);

// Gradients, coefficients and limiter for the kernels (values = kernels[i].value) on their mesh.
// Deterministic: the result does not depend on settings.threads.
Reconstruction prepare_reconstruction(const std::vector<Kernel>& kernels, const std::vector<Tet>& tets,
                                      const std::vector<Index>& representative,
                                      const ReconstructSettings& settings);

// (R1) at x; `weight` (may be null) receives sum_k w_k(x). Where that sum is 0 (x outside every
// truncated kernel) f is 0, as the resampler's normalised density.
double reconstruct_at(const Reconstruction& reconstruction, const Vec3& x, double* weight = nullptr);

// (R1) at every point, in parallel; weights may be null.
void reconstruct_points(const Reconstruction& reconstruction, const std::vector<Vec3>& points,
                        std::vector<double>& values, std::vector<double>* weights, unsigned threads);

// The clamp of (R1) that every consumer applies (the contract, docs/evaluation.md): f(x) is kept within
// [lo - m (hi - lo), hi + m (hi - lo)], lo and hi the smallest and largest value of the kernels that take
// part, m = kClampMargin. The plain normalised sum never reaches it (a convex combination of values).
constexpr double kClampMargin = 0.05;

// That band over the kernels (those neither twins nor ghost points); +-HUGE_VAL where there are none.
void clamp_band(const std::vector<Kernel>& kernels, double& lo, double& hi);

// Terms, tree and clamp of (R1) from the kernels' stored coefficients and gradients: what the resampler,
// the renderers and the exporters use. Kernels with skip[i] (twins, ghost points) take no part.
Reconstruction stored_reconstruction(const std::vector<Kernel>& kernels, const std::vector<char>& skip,
                                     double cutoff);

// The settings that a FitSettings::terms mode stands for.
ReconstructSettings settings_of(Terms terms, unsigned threads);

// Computes and stores every kernel's coefficient and gradient (twins their representative's, ghost
// points plain) for `terms` on the result's mesh. Plain stores c = value, gradient 0.
ReconstructStats store_terms(FitResult& result, Terms terms, unsigned threads);

// egk_ensemble_sample: (R1) of the stored terms at the points (the settings' cutoff and threads).
void sample_ensemble(const FitResult& result, const std::vector<char>& skip, const EvalSettings& settings,
                     const std::vector<Vec3>& points, std::vector<double>& values,
                     std::vector<double>* weights);

// The in-situ update: every kernel's value replaced (checked as check_value does), and the terms
// computed again as result.terms says, on the fit's mesh and threads. No refit.
void set_values(FitResult& result, const std::vector<double>& values);

template <class Visit>
void KernelTree::for_each_containing(const Vec3& x, Visit&& visit) const {
  if (nodes.empty()) return;
  std::uint32_t stack[64];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& node = nodes[stack[--top]];
    if ((x.array() < node.lo.array()).any() || (x.array() > node.hi.array()).any()) continue;
    if (node.left == 0) {
      for (std::uint32_t s = node.begin; s < node.end; ++s) visit(order[s]);
    } else {
      stack[top++] = node.right;
      stack[top++] = node.left;
    }
  }
}

}  // namespace egk
