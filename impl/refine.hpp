// Partition-of-unity refinement: per-kernel amplitudes so that sum_k amp_k g_k ~ 1 inside the mesh.
#pragma once
#include <vector>

#include "pipeline.hpp"
#include "settings.hpp"
#include "triangulation.hpp"

namespace egk {

struct RefineStats {
  std::size_t samples = 0;  // quadrature points used (tetrahedron centroids, inside and outside)
  int iterations = 0;       // updates made
  double rms_before = 0.0;  // volume-weighted RMS of (C - t) at the samples, amplitudes 1
  double rms_after = 0.0;   // the same after the last update (rms_before if none was made)
  double min_amplitude = 1.0, max_amplitude = 1.0;
};

// Non-negative weighted least squares, min sum_s w_s (C_s - t_s)^2 over amp >= 0, solved by the
// multiplicative update
//   C_s = sum_k amp_k G_ks,   amp_k <- amp_k * (sum_s w_s G_ks t_s) / (sum_s w_s G_ks C_s),
// with G_ks = 0.25^q_k(s) truncated at `cutoff` (every sample with q_k(s) <= log_4(1 / cutoff)), on
// samples taken from the mesh itself, never from an evaluation grid: the centroid of every non-flat
// tetrahedron (target t = 1, weight = volume) and, with outside_weight > 0, the centroid of each
// tetrahedron mirrored across a boundary face (t = 0, weight = outside_weight x volume), which pulls down
// the boundary kernels' mass outside the mesh (leakage). With outside_weight = 0 this is iterative
// proportional scaling: every kernel sees a mean weight of 1 over its support. Kernels flagged in `skip`
// (twins) are left out and keep amplitude 1.
//
// No amplitude exceeds kMaxAmplitude: where few samples fall in a kernel's support (a thin kernel at the
// hull of a point cloud) the update could raise it a hundredfold, and the sum between the samples with
// it (on 5,000 uniform points eq. 10 S fell from 0.23 to 0.085 with the bound; Blunt Fin's and
// Combustion's amplitudes stay below 1, where it does not act).
//
// The update stops after max_iterations, once every factor is within 1e-6 of 1, or once an update
// lowers the sample RMS by less than 0.5 % of itself. The last rule cuts the update's slow tail, which
// fits the centroids ever closer without helping between them: on Blunt Fin and Combustion it stops
// after 10 and 22 updates instead of 100, and egk eval's eq. 10 S goes from 0.031 to 0.027 and from
// 0.032 to 0.036, the max weight from 1.19 to 1.19 and from 1.34 to 1.25 (N = 64).
//
// G is sparse, found through a k-d tree over the samples, and the update runs on it in parallel on
// `threads` threads; the result does not depend on the thread count. G's rows are stored up to
// `stored_budget` bytes (about 400 entries of 6 bytes per kernel on uniform random points: 2.4 GB at a
// million) and computed again on every update beyond it, which gives the same numbers in about 8 times
// the time per update.
constexpr double kMaxAmplitude = 3.0;
RefineStats refine_amplitudes(std::vector<Kernel>& kernels, const std::vector<char>& skip,
                              const std::vector<Tet>& tets, double cutoff, int max_iterations,
                              unsigned threads, double outside_weight, std::size_t stored_budget);

// egk_ensemble_refine: checks the settings, resets every amplitude to 1, refines the data kernels on the
// fit's mesh (G stored within stored_matrix_budget()) (`skip`: the twins and ghost points) and gives every
// point of a position the amplitude of the position's kernel, its first point that is not a ghost point;
// ghost points keep 1.
RefineStats refine_ensemble(FitResult& result, const std::vector<char>& skip, const RefineSettings& settings);

}  // namespace egk
