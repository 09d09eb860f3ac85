// The whole fit of paper section 3: points -> tetrahedra -> guide points -> PCA -> minimisation.
#pragma once
#include <functional>
#include <vector>

#include "guides.hpp"
#include "triangulation.hpp"

namespace egk {

enum class Method { Lm, Praxis, Pca, Isotropic };
enum class EnergyKind { Default, Paper };
enum class Topology { Auto, Delaunay, Cells };
enum class Phase { Triangulate, Guides, Fit };
// The kernels' first-order terms (reconstruct.hpp, R1).
enum class Terms {
  Plain,          // coefficient = value, gradient 0: the paper's normalised sum
  FirstOrder,     // gradients by least squares over the mesh neighbours, coefficient = value
  Interpolating,  // gradients, and coefficients solved so that (R1) meets the data at the points
};

struct FitInput {
  std::vector<Vec3> points;
  std::vector<double> values;          // empty or one per point
  std::vector<Tet> cells;              // caller's tetrahedra (may be empty)
  std::size_t nx = 0, ny = 0, nz = 0;  // structured grid dimensions (0 = none)
  std::vector<char> ghost_points;      // empty or one per point: 1 = ghost (halo) point, no kernel
  bool has_cells() const { return !cells.empty() || nx > 0; }
};

struct FitSettings {
  Method method = Method::Pca;  // PCA shapes reconstruct as well as fitted ones (docs/evaluation.md)
  EnergyKind energy = EnergyKind::Default;
  Topology topology = Topology::Auto;
  unsigned threads = 0;  // 0 = hardware threads
  double far_factor = 2.0;
  double axis_bound = 3.0;
  double penalty = 0.05;
  double tolerance = 1e-6;
  int max_iterations = 100;
  int restarts = 4;     // extra LM runs from rotated starts where the fit stays poor (LM only)
  bool ghosts = true;   // mirror tetrahedra across the boundary to close boundary cells (ghosts.hpp)
  bool refine = true;   // partition-of-unity amplitudes (refine.hpp) after the fit, RefineSettings' defaults
  bool compact = true;  // Delaunay topology: kernels bounded by the neighbour distances and the hull
                        // (kCompactReach, kCompactAxisCap; hull.hpp)
  Terms terms = Terms::Interpolating;  // the kernels' first-order terms, computed last
  // Warm start: one kernel per input point (a previous fit of the same points, maybe moved); the
  // minimiser starts from its axes and rotation instead of the PCA guess. The energy is unchanged.
  const std::vector<Kernel>* warm_start = nullptr;
  // Returns false to cancel. Called on the calling thread.
  std::function<bool(Phase, double)> progress;
};

// Compact kernels on the Delaunay topology (FitSettings.compact), in units of the point's distance d8
// to its 8th nearest neighbour: guides farther than kCompactReach are moved in to it, and no semi-axis
// exceeds kCompactAxisCap (the PCA axes of guides within r stay below sqrt(3) r = 2.6 d8 already).
constexpr int kCompactNeighbour = 8;
constexpr double kCompactReach = 1.5;
constexpr double kCompactAxisCap = 3.0;
// The fitted axes (but a DEGENERATE sphere's) are then grown by kCompactGrowth, within the cap: a random
// cloud's kernels overlap less than a grid's. On 5,000 uniform points eq. 10 S falls from 0.15 to 0.085
// and the wave field's RMS error by 11 %; the refinement's work grows about as kCompactGrowth^3 (1 M
// points: 55 s and 2.6 GB without, 68 s and 3.9 GB at 1.3, 94 s and 5.2 GB at 1.5, where S is 0.069).
constexpr double kCompactGrowth = 1.3;

// Lower bound of the semi-axes, relative to the largest guide distance.
constexpr double kAxisLowerBound = 1e-3;
// Largest accepted |coordinate| and |value|, and the smallest extent of the points: the fit itself
// works at any scale (it rescales by a power of two), but the ensemble is used in the caller's units,
// where Q = R diag(1/a^2) R^T and squared values must stay finite (docs/errors.md).
constexpr double kMagnitudeLimit = 1e100;
constexpr double kExtentLimit = 1e-100;

// The checks of each part of an input, made once here wherever the part arrives (egk_context_set_*,
// egk_ensemble_set_values, fit()): each throws Error with the message the caller sees.
void check(const FitSettings& settings);  // the settings alone (fit() checks them with the input)
void check_point(std::size_t index, const Vec3& point);
void check_value(std::size_t index, double value);
void check_cell_vertex(std::size_t tet, long long vertex, std::size_t point_count);
void check_structured(std::size_t nx, std::size_t ny, std::size_t nz, std::size_t point_count);

struct FitStats {
  std::size_t points = 0, unique_points = 0, tetrahedra = 0;
  Topology topology = Topology::Delaunay;
  unsigned threads = 1;
  double seconds_triangulate = 0, seconds_guides = 0, seconds_fit = 0, seconds_total = 0;
  double seconds_terms = 0;  // refinement and the kernels' terms, after the fit
  double energy_mean = 0, energy_median = 0;
  double paper_energy_mean = 0, initial_energy_mean = 0;  // eq. 6 at the result; objective at the PCA guess
  std::size_t fallbacks = 0, degenerate = 0, bounded = 0, boundary = 0, far_guides = 0, ghosts = 0;
  std::size_t ghost_points = 0;  // input points flagged ghost (no kernel fitted)
  std::size_t iterations = 0;    // minimiser iterations summed over the fitted points
  std::size_t pulled_in = 0;     // compact: guides moved in to the reach
  std::size_t flattened = 0;     // compact: kernels flattened against the convex hull
  std::size_t oversized = 0;     // fitted kernels whose largest semi-axis exceeds 3 d8
  double median_spacing = 0.0;   // median distance of the distinct points to their nearest neighbour
};

// What computing the kernels' terms did (reconstruct.hpp).
struct ReconstructStats {
  std::size_t kernels = 0;            // kernels that take part (not twins, not ghost points)
  std::size_t flat_gradients = 0;     // kernels whose neighbours left a direction undetermined (set to 0)
  std::size_t limited = 0;            // kernels whose gradient the limiter scaled down
  std::size_t clamped = 0;            // coefficients held at their bounds
  int sweeps = 0;                     // sweeps or Krylov iterations done
  double residual_before = 0.0;       // RMS of f - R at the points with c = f (gradients included)
  double residual_after = 0.0;        // the same with the final coefficients
  double seconds_gradients = 0.0;     // neighbours and gradients
  double seconds_weights = 0.0;       // terms and their tree
  double seconds_coefficients = 0.0;  // the solve (Phi at the points with it) and the limiter
};

struct FitResult {
  std::vector<Kernel> kernels;        // one per input point, input order
  std::vector<Tet> tets;              // the mesh of the data points (representative indices), no ghosts
  std::vector<Index> representative;  // first occurrence of each point's position
  FitStats stats;
  bool refined = false;        // amplitudes set by refine_ensemble
  Terms terms = Terms::Plain;  // what the kernels' coefficients and gradients hold
  ReconstructStats terms_stats;
};

// For each point, the kernel drawn at its position: the position's first point that is not a ghost point
// (the one not flagged a twin), whose terms and amplitude its twins share; -1 for a ghost point.
std::vector<Index> drawn_kernels(const FitResult& result);

// Validates the input (throws Error) and fits. Deterministic: the result does not depend on threads.
FitResult fit(const FitInput& input, const FitSettings& settings);

// Takes given kernels (one per input point, e.g. read back from a kernel CSV) and builds only the
// mesh, for evaluation. Throws Error if a kernel is invalid or not centred on its point.
FitResult with_kernels(const FitInput& input, const FitSettings& settings, std::vector<Kernel> kernels);

// Fits the kernel of one point from its guide set (fit() calls it per point; tests call it directly).
// warm: the kernel to start from instead of the PCA guess (may be null). axis_cap > 0: no semi-axis
// longer than that (the point cloud's neighbour-based bound).
Kernel fit_kernel(const GuideSet& guides, const FitSettings& settings, double fallback_radius,
                  unsigned long seed, const Kernel* warm = nullptr, double axis_cap = 0.0);

}  // namespace egk
