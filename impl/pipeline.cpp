#include "pipeline.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>
#include <thread>
#include <utility>

#include "errors.hpp"
#include "geometry.hpp"
#include "ghosts.hpp"
#include "hull.hpp"
#include "neighbours.hpp"
#include "guides.hpp"
#include "minimize.hpp"
#include "parallel.hpp"
#include "pca.hpp"
#include "reconstruct.hpp"
#include "refine.hpp"
#include "settings.hpp"

namespace egk {
namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// The points' axis-aligned bounding box (points not empty).
std::pair<Vec3, Vec3> bounding_box(const std::vector<Vec3>& points) {
  Vec3 lo = points[0], hi = points[0];
  for (const Vec3& p : points) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  return {lo, hi};
}

void validate(const FitInput& input, const FitSettings& settings) {
  const std::size_t n = input.points.size();
  if (n < 4) throw Error(ErrorCode::TooFewPoints, "need at least 4 points, got " + std::to_string(n));
  for (std::size_t i = 0; i < n; ++i) check_point(i, input.points[i]);
  const auto [lo, hi] = bounding_box(input.points);
  const double extent = (hi - lo).maxCoeff();  // 0: one position only, refused below as too few points
  if (extent > 0.0 && extent < kExtentLimit)
    throw Error(ErrorCode::OutOfRange, "the points span less than 1e-100 in every direction");
  if (!input.values.empty() && input.values.size() != n)
    throw Error(ErrorCode::InvalidArgument,
                "values: expected " + std::to_string(n) + ", got " + std::to_string(input.values.size()));
  for (std::size_t i = 0; i < input.values.size(); ++i) check_value(i, input.values[i]);
  for (std::size_t t = 0; t < input.cells.size(); ++t)
    for (Index v : input.cells[t]) check_cell_vertex(t, v, n);
  if (input.nx > 0) check_structured(input.nx, input.ny, input.nz, n);
  if (settings.topology == Topology::Cells && !input.has_cells())
    throw Error(ErrorCode::InvalidArgument, "topology 'cells' needs tetrahedra or structured dimensions");
  check(settings);
  if (!input.ghost_points.empty() && input.ghost_points.size() != n)
    throw Error(ErrorCode::InvalidArgument, "ghost flags: expected " + std::to_string(n) + ", got " +
                                                std::to_string(input.ghost_points.size()));
  if (settings.warm_start && settings.warm_start->size() != n)
    throw Error(ErrorCode::InvalidArgument, "warm start: its ensemble has " +
                                                std::to_string(settings.warm_start->size()) +
                                                " kernels, the input " + std::to_string(n) + " points");
}

}  // namespace

void check(const FitSettings& settings) {
  if (!(settings.far_factor > 0.0) || !std::isfinite(settings.far_factor))
    throw Error(ErrorCode::InvalidArgument, "far_factor must be a finite number > 0");
  if (!(settings.axis_bound >= 1.0) || !std::isfinite(settings.axis_bound))
    throw Error(ErrorCode::InvalidArgument, "axis_bound must be a finite number >= 1");
  if (!(settings.penalty >= 0.0) || !std::isfinite(settings.penalty))
    throw Error(ErrorCode::InvalidArgument, "penalty must be a finite number >= 0");
  if (!(settings.tolerance >= 0.0) || !std::isfinite(settings.tolerance))
    throw Error(ErrorCode::InvalidArgument, "tolerance must be a finite number >= 0");
  if (settings.max_iterations < 1) throw Error(ErrorCode::InvalidArgument, "max_iterations must be >= 1");
  if (settings.threads > kMaxThreads)
    throw Error(ErrorCode::InvalidArgument, "threads is above " + std::to_string(kMaxThreads));
  if (settings.restarts < 0 || settings.restarts > 6)
    throw Error(ErrorCode::InvalidArgument, "restarts must be in [0, 6]");
}

void check_point(std::size_t index, const Vec3& point) {
  if (!point.allFinite())
    throw Error(ErrorCode::NonFinite, "point " + std::to_string(index) + " has a NaN or infinite coordinate");
  if (point.cwiseAbs().maxCoeff() > kMagnitudeLimit)
    throw Error(ErrorCode::OutOfRange, "point " + std::to_string(index) + " has a coordinate beyond +-1e100");
}

void check_value(std::size_t index, double value) {
  if (!std::isfinite(value))
    throw Error(ErrorCode::NonFinite, "value " + std::to_string(index) + " is NaN or infinite");
  if (std::abs(value) > kMagnitudeLimit)
    throw Error(ErrorCode::OutOfRange, "value " + std::to_string(index) + " is beyond +-1e100");
}

void check_cell_vertex(std::size_t tet, long long vertex, std::size_t point_count) {
  if (vertex < 0 || static_cast<unsigned long long>(vertex) >= point_count)
    throw Error(ErrorCode::OutOfRange, "tetrahedron " + std::to_string(tet) + " has vertex index " +
                                           std::to_string(vertex) + " outside [0, " +
                                           std::to_string(point_count) + ")");
}

void check_structured(std::size_t nx, std::size_t ny, std::size_t nz, std::size_t point_count) {
  if (nx < 2 || ny < 2 || nz < 2)
    throw Error(ErrorCode::InvalidArgument, "structured dimensions must each be >= 2");
  if ((unsigned __int128)nx * ny * nz != point_count)  // 128 bits: the product cannot wrap
    throw Error(ErrorCode::InvalidArgument,
                "structured dimensions " + std::to_string(nx) + "x" + std::to_string(ny) + "x" +
                    std::to_string(nz) + " do not match the point count " + std::to_string(point_count));
}

namespace {

// W rbar^2 = sum_i w_i |u_i|^2: the scale of the energy.
double mean_square_radius(const GuideSet& guides) {
  double sum = 0.0;
  for (std::size_t i = 0; i < guides.offsets.size(); ++i)
    sum += guides.weights[i] * guides.offsets[i].squaredNorm();
  return sum;
}

// Typical spacing (bounding-box volume per point)^(1/3): the radius of a kernel without guides.
double typical_spacing(const std::vector<Vec3>& points, std::size_t unique_count) {
  const auto [lo, hi] = bounding_box(points);
  const Vec3 extent = hi - lo;
  const double volume = extent.prod();
  if (volume > 0.0) return std::cbrt(volume / double(unique_count));
  return extent.norm() / std::cbrt(double(unique_count));
}

// Sort the semi-axes descending, permuting the columns of R and keeping det R = +1.
void sort_axes(Kernel& kernel) {
  int order[3] = {0, 1, 2};
  std::sort(order, order + 3, [&](int i, int j) { return kernel.axes[i] > kernel.axes[j]; });
  Mat3 rotation;
  Vec3 axes;
  for (int j = 0; j < 3; ++j) {
    rotation.col(j) = kernel.rotation.col(order[j]);
    axes[j] = kernel.axes[order[j]];
  }
  if (rotation.determinant() < 0.0) rotation.col(2) = -rotation.col(2);
  kernel.rotation = rotation;
  kernel.axes = axes;
}

// CGAL's parallel insertion pays from about 10,000 points on 2 cores (10 k uniform: 0.058-0.073 s
// sequential, 0.052-0.055 s parallel; 1 M: 7.8 -> 5.0 s; Combustion 0.31 -> 0.20 s) where the points are
// not crowded (delaunay_tetrahedra checks; Blunt Fin is), and gives the same tetrahedra.
constexpr std::size_t kParallelDelaunayMinPoints = 10000;

std::vector<Tet> build_mesh(const FitInput& input, Topology topology, const UniquePoints& unique,
                            unsigned threads) {
  std::vector<Tet> tets;
  if (topology == Topology::Delaunay) {
    const unsigned triangulation_threads = unique.unique_count >= kParallelDelaunayMinPoints ? threads : 1;
    if (delaunay_tetrahedra(input.points, unique, tets, triangulation_threads) < 3)
      throw Error(ErrorCode::Degenerate, "the points span no volume (all coplanar or collinear)");
    return tets;
  }
  tets = input.cells.empty() ? structured_tetrahedra(input.nx, input.ny, input.nz) : input.cells;
  map_to_representatives(unique, tets);
  return tets;
}

// True if some tetrahedron has a volume that is not negligible against its edge lengths, each axis in
// units of the points' extent along it (so that points spread 1e10 times wider along x than along y
// still span a volume).
bool mesh_has_volume(const std::vector<Vec3>& points, const std::vector<Tet>& tets) {
  const auto [lo, hi] = bounding_box(points);
  const Vec3 extent = hi - lo;
  const Vec3 unit = (extent.array() > 0.0).select(extent.cwiseInverse(), Vec3::Ones());
  for (const Tet& t : tets) {
    const Vec3 a = (points[t[1]] - points[t[0]]).cwiseProduct(unit),
               b = (points[t[2]] - points[t[0]]).cwiseProduct(unit),
               c = (points[t[3]] - points[t[0]]).cwiseProduct(unit);
    if (std::abs(a.dot(b.cross(c))) > 1e-12 * a.norm() * b.norm() * c.norm()) return true;
  }
  return false;
}

// LM from the PCA guess; where the result still misses its guides (normalised energy E / (W rbar^2)
// above kRestartThreshold) the orthogonal-distance energy may have a lower minimum elsewhere over the
// rotations, and a global search follows (settings.restarts > 0):
//  1. LM from a second, independent start, the algebraic fit (algebraic_guess). Where both runs end in
//     the same minimum (energies within kAgreement) it is taken as the global one and the search stops;
//     this is so for about 3 in 4 poor fits of random points.
//  2. Otherwise up to settings.restarts further LM runs from the best result rotated by kRestartAngle
//     about its own axes (+x, +y, +z, -x, -y, -z).
// On 10,000 uniform random points this takes 20.8 trials per point where the rotated restarts alone took
// 38.5, and ends lower: mean energy 0.06 % above the per-point best of every method, against 0.22 %
// (docs/fitting.md has the table).
constexpr double kRestartThreshold = 3e-3;
constexpr double kRestartAngle = 0.8;
constexpr int kRestartBudget = 20;
constexpr double kAgreement = 3e-3;

// A restart only has to show whether its basin lies below the best, so it runs to a 1000x looser
// tolerance (1e-3 at the default 1e-6; never looser than 1e-3 unless the tolerance itself is), and only
// one that went below the best is finished at the tolerance. On 10,000 scattered points this takes 18 %
// of the trials off (47.4 -> 38.7 per point) and moves 0.2-0.4 % of the per-point energies by more than
// 1 % (as many down as up; mean energy equal to 5 digits).
double restart_tolerance(double tolerance) {
  return std::max(tolerance, std::min(1e-3, 1e3 * tolerance));
}

// One exploring LM run from a start, finished at the tolerance where it stopped if it went below `best`
// (which it then replaces). Returns the explored energy; adds the run's trials to `iterations`.
double explore(const Objective& objective, const Vec3& log_axes, const Mat3& rotation,
               const FitSettings& settings, LmRun& run, Minimum& best, int& iterations) {
  start_lm(objective, log_axes, rotation, run);
  continue_lm(objective, run, restart_tolerance(settings.tolerance),
              std::min(kRestartBudget, settings.max_iterations));
  const double explored = run.current.value.total;
  if (explored < best.value.total) {
    continue_lm(objective, run, settings.tolerance, settings.max_iterations);
    best = run.current;
  }
  iterations += run.current.iterations;
  return explored;
}

Minimum minimize_lm_global(const Objective& objective, const Vec3& log_axes, const Mat3& rotation,
                           const FitSettings& settings) {
  Minimum best = minimize_lm(objective, log_axes, rotation, settings.tolerance, settings.max_iterations);
  const double scale = objective.guides->weight_sum > 0.0 ? mean_square_radius(*objective.guides) : 0.0;
  if (settings.restarts == 0 || !(best.value.total > kRestartThreshold * scale)) return best;
  int iterations = best.iterations;  // every run counts, kept or not
  LmRun run;
  Ellipsoid algebraic;
  bool agreed = false;
  if (algebraic_guess(*objective.guides, algebraic)) {  // start_lm clamps its axes to the bounds
    const double first = best.value.total;
    const double explored =
        explore(objective, algebraic.axes.array().log(), algebraic.rotation, settings, run, best, iterations);
    agreed = std::abs(explored - first) <= kAgreement * first;
  }
  for (int k = 0; !agreed && k < settings.restarts; ++k) {
    Vec3 axis = Vec3::Zero();
    axis[k % 3] = (k / 3) % 2 == 0 ? kRestartAngle : -kRestartAngle;
    explore(objective, best.log_axes, best.rotation * rotation_exp(axis), settings, run, best, iterations);
  }
  best.iterations = iterations;
  return best;
}

// The warm start's axes (clamped to the bounds) and rotation (made proper), if it is usable.
bool warm_guess(const Kernel* warm, const Objective& objective, Vec3& log_axes, Mat3& rotation) {
  if (!warm || !(warm->axes.minCoeff() > 0.0) || !warm->axes.allFinite() || !warm->rotation.allFinite())
    return false;
  log_axes = warm->axes.array().log().cwiseMax(objective.log_lower).cwiseMin(objective.log_upper);
  rotation = warm->rotation;
  if (rotation.determinant() < 0.0) rotation.col(2) = -rotation.col(2);
  return true;
}

// LM keeps a warm kernel only if it still fits the (moved) guide points at least as well as the PCA guess
// (`guess`) does; where the points moved a lot (boundary cells) LM took 20-65 trials from the stale kernel
// against 6-23 from the fresh guess, so such a point is fitted as if cold. The check leaves the root hints
// alone, so that a point fitted as if cold is fitted exactly so.
bool fits_as_well(const Objective& objective, const Vec3& log_axes, const Mat3& rotation,
                  const EnergyValue& guess) {
  Objective without_hints = objective;
  without_hints.root_hints = nullptr;
  return energy(without_hints, log_axes, rotation).total <= guess.total;
}

Kernel fit_kernel_unguarded(const GuideSet& guides, const FitSettings& settings, double fallback_radius,
                            unsigned long seed, const Kernel* warm, double axis_cap) {
  Kernel kernel;
  kernel.guide_count = std::uint32_t(guides.offsets.size());
  kernel.guide_radius = guides.max_radius;
  if (guides.weight_sum < 4.0 * M_PI * (1.0 - 1e-6)) kernel.flags |= kFlagBoundary;
  if (guides.far_replaced > 0) kernel.flags |= kFlagFarGuide;

  Ellipsoid guess;
  const bool has_guess = pca_guess(guides, guess);
  if (!has_guess || settings.method == Method::Isotropic) {
    // Isotropic kernels, or flat or missing guides: a sphere of the RMS guide distance, sqrt(sum of the
    // PCA eigenvalues), which equals the PCA semi-axis for a cube cell (or half the typical spacing).
    const double rms =
        guides.weight_sum > 0.0 ? std::sqrt(mean_square_radius(guides) / guides.weight_sum) : 0.0;
    kernel.axes = Vec3::Constant(rms > 0.0 ? rms : fallback_radius);
    if (axis_cap > 0.0) kernel.axes = kernel.axes.cwiseMin(axis_cap);
    if (!has_guess) kernel.flags |= kFlagDegenerate;
    if (guides.weight_sum > 0.0) {
      Objective objective;
      objective.guides = &guides;
      const EnergyValue value = energy(objective, kernel.axes.array().log(), kernel.rotation);
      kernel.energy = kernel.initial_energy = kernel.paper_energy = value.paper;
    }
    return kernel;
  }

  Objective objective;
  objective.guides = &guides;
  std::vector<double> root_hints(guides.offsets.size(), std::numeric_limits<double>::quiet_NaN());
  objective.root_hints = &root_hints;
  objective.log_lower = std::log(kAxisLowerBound * guides.max_radius);
  objective.log_upper = std::log(settings.axis_bound * guides.max_radius);
  if (axis_cap > 0.0) objective.log_upper = std::min(objective.log_upper, std::log(axis_cap));
  objective.reference_log_axes =
      guess.axes.array().log().cwiseMax(objective.log_lower).cwiseMin(objective.log_upper);
  if (settings.energy == EnergyKind::Default)
    objective.penalty_weight = settings.penalty * mean_square_radius(guides);  // mu * W * rbar^2
  const Vec3 start_axes = objective.reference_log_axes;
  const EnergyValue initial = energy(objective, start_axes, guess.rotation);
  // The minimiser starts from the warm kernel if there is one, else from the PCA guess.
  Vec3 from_axes = start_axes;
  Mat3 from_rotation = guess.rotation;

  const bool warm_started = warm_guess(warm, objective, from_axes, from_rotation);

  Minimum minimum{start_axes, guess.rotation, initial, 0};
  const bool warm_fits = settings.method == Method::Lm && warm_started &&
                         fits_as_well(objective, from_axes, from_rotation, initial);
  if (warm_fits) {
    // No global search: the warm kernel already is the best its own fit's search found (restarting where
    // the energy doubled was measured: no lower mean energy on Blunt Fin, 5 % more iterations).
    minimum = minimize_lm(objective, from_axes, from_rotation, settings.tolerance, settings.max_iterations,
                          kLmWarmDamping);
  } else if (settings.method == Method::Lm)
    minimum = minimize_lm_global(objective, start_axes, guess.rotation, settings);
  else if (settings.method == Method::Praxis)
    minimum = minimize_praxis(objective, from_axes, from_rotation, settings.tolerance,
                              100 * settings.max_iterations, seed);
  // The guess is kept where the minimiser failed (a non-finite result: flagged PCA_FALLBACK) and where it
  // found nothing lower, as where the guess already is the exact minimum (a rectilinear cell) and the
  // minimiser only wanders by rounding: that is no failure and is not flagged.
  const bool failed =
      !std::isfinite(minimum.value.total) || !minimum.log_axes.allFinite() || !minimum.rotation.allFinite();
  if (failed || !(minimum.value.total <= initial.total)) {
    const int iterations = minimum.iterations;
    minimum = Minimum{start_axes, guess.rotation, initial, failed ? 0 : iterations};
    if (failed) kernel.flags |= kFlagPcaFallback;
  }
  kernel.rotation = minimum.rotation;
  kernel.axes = minimum.log_axes.array().exp();
  kernel.energy = minimum.value.total;
  kernel.paper_energy = minimum.value.paper;
  kernel.initial_energy = initial.total;
  kernel.iterations = std::uint32_t(std::max(0, minimum.iterations));
  const double margin = 1e-9;
  if ((minimum.log_axes.array() >= objective.log_upper - margin).any() ||
      (minimum.log_axes.array() <= objective.log_lower + margin).any())
    kernel.flags |= kFlagBounded;
  sort_axes(kernel);
  return kernel;
}

}  // namespace

// The numeric guard: a kernel whose semi-axes or rotation came out non-finite or not positive (guide
// points at extreme scales) becomes the documented fallback, a sphere of fallback_radius flagged
// DEGENERATE, so that no NaN or infinity ever leaves the library.
Kernel fit_kernel(const GuideSet& guides, const FitSettings& settings, double fallback_radius,
                  unsigned long seed, const Kernel* warm, double axis_cap) {
  Kernel kernel = fit_kernel_unguarded(guides, settings, fallback_radius, seed, warm, axis_cap);
  const bool usable = kernel.axes.allFinite() && kernel.axes.minCoeff() > 0.0 &&
                      kernel.rotation.allFinite() && std::abs(kernel.rotation.determinant() - 1.0) < 1e-6;
  if (!usable) {
    kernel.axes = Vec3::Constant(axis_cap > 0.0 ? std::min(fallback_radius, axis_cap) : fallback_radius);
    kernel.rotation = Mat3::Identity();
    kernel.flags = (kernel.flags & ~std::uint32_t(kFlagBounded | kFlagPcaFallback)) | kFlagDegenerate;
    kernel.energy = kernel.initial_energy = kernel.paper_energy = 0.0;  // as for a point without guides
    kernel.iterations = 0;
  }
  return kernel;
}

namespace {

// GHOST_POINT on the caller's ghost points; DUPLICATE on a non-ghost point whose position an earlier
// non-ghost point already has, so that each position is drawn once (by fit() and with_kernels()).
void flag_twins_and_ghosts(const FitInput& input, const std::vector<Index>& representative,
                           std::vector<Kernel>& kernels) {
  std::vector<char> drawn(kernels.size(), 0);
  for (std::size_t i = 0; i < kernels.size(); ++i) {
    const bool ghost = !input.ghost_points.empty() && input.ghost_points[i] != 0;
    std::uint32_t& flags = kernels[i].flags;
    flags &= ~std::uint32_t(kFlagDuplicate | kFlagGhostPoint);
    if (ghost) {
      flags |= kFlagGhostPoint;
      continue;
    }
    if (drawn[representative[i]]) flags |= kFlagDuplicate;
    drawn[representative[i]] = 1;
  }
}

FitSettings resolved(const FitSettings& requested, const FitInput& input) {
  FitSettings settings = requested;
  if (settings.threads == 0) settings.threads = std::max(1u, std::thread::hardware_concurrency());
  if (settings.topology == Topology::Auto)
    settings.topology = input.has_cells() ? Topology::Cells : Topology::Delaunay;
  return settings;
}

// Step 1 for fit() and with_kernels(): distinct points and the tetrahedra.
FitResult triangulate(const FitInput& input, const FitSettings& settings) {
  const auto start = Clock::now();
  auto report = [&](double fraction) {
    if (settings.progress && !settings.progress(Phase::Triangulate, fraction))
      throw Error(ErrorCode::Cancelled, "cancelled by the progress callback");
  };
  FitResult result;
  FitStats& stats = result.stats;
  stats.points = input.points.size();
  stats.topology = settings.topology;
  stats.threads = settings.threads;
  report(0.0);
  const UniquePoints unique = find_unique_points(input.points);
  stats.unique_points = unique.unique_count;
  result.representative = unique.representative;
  if (unique.unique_count < 4)
    throw Error(ErrorCode::TooFewPoints,
                "need at least 4 distinct points, got " + std::to_string(unique.unique_count));
  result.tets = build_mesh(input, settings.topology, unique, settings.threads);
  if (!mesh_has_volume(input.points, result.tets))
    throw Error(ErrorCode::Degenerate, "every tetrahedron is flat: the mesh spans no volume");
  stats.tetrahedra = result.tets.size();
  report(1.0);
  stats.seconds_triangulate = seconds_since(start);
  return result;
}

}  // namespace

std::vector<Index> drawn_kernels(const FitResult& result) {
  const std::vector<Kernel>& kernels = result.kernels;
  std::vector<Index> drawn_at_position(kernels.size(), -1);
  for (std::size_t i = 0; i < kernels.size(); ++i) {
    Index& drawn = drawn_at_position[std::size_t(result.representative[i])];
    if (!(kernels[i].flags & kFlagGhostPoint) && drawn < 0) drawn = Index(i);
  }
  std::vector<Index> drawn(kernels.size(), -1);
  for (std::size_t i = 0; i < kernels.size(); ++i)
    if (!(kernels[i].flags & kFlagGhostPoint))
      drawn[i] = drawn_at_position[std::size_t(result.representative[i])];
  return drawn;
}

FitResult with_kernels(const FitInput& input, const FitSettings& requested, std::vector<Kernel> kernels) {
  validate(input, requested);
  if (kernels.size() != input.points.size())
    throw Error(ErrorCode::InvalidArgument, std::to_string(kernels.size()) + " kernels for " +
                                                std::to_string(input.points.size()) + " points");
  const FitSettings settings = resolved(requested, input);
  FitResult result = triangulate(input, settings);
  const auto [lo, hi] = bounding_box(input.points);
  const double tolerance = 1e-6 * (hi - lo).norm();
  for (std::size_t i = 0; i < kernels.size(); ++i) {
    const Kernel& k = kernels[i];
    if (!k.center.allFinite() || !k.rotation.allFinite() || !k.axes.allFinite() || !std::isfinite(k.value) ||
        !std::isfinite(k.amplitude) || !std::isfinite(k.coefficient) || !k.gradient.allFinite())
      throw Error(ErrorCode::NonFinite, "kernel " + std::to_string(i) + " has a NaN or infinite number");
    if (!(k.axes.minCoeff() > 0.0) || !(k.amplitude >= 0.0))
      throw Error(ErrorCode::InvalidArgument,
                  "kernel " + std::to_string(i) + " has a semi-axis <= 0 or amplitude < 0");
    // Q = R diag(1/a^2, ...) R^T and the covariance R diag(a^2, ...) R^T stay finite and non-zero.
    if (k.axes.minCoeff() < 1.0 / kMagnitudeLimit || k.axes.maxCoeff() > kMagnitudeLimit)
      throw Error(ErrorCode::OutOfRange,
                  "kernel " + std::to_string(i) + " has a semi-axis outside [1e-100, 1e100]");
    if ((k.rotation.transpose() * k.rotation - Mat3::Identity()).cwiseAbs().maxCoeff() > 1e-6)
      throw Error(ErrorCode::InvalidArgument, "kernel " + std::to_string(i) + ": R is not orthonormal");
    if ((k.center - input.points[i]).norm() > tolerance)
      throw Error(ErrorCode::InvalidArgument, "kernel " + std::to_string(i) + " is not centred on point " +
                                                  std::to_string(i) + " of the input");
    // The linear term stays finite across the data: |c| and |gradient| x diagonal within the limit.
    if (std::abs(k.coefficient) > kMagnitudeLimit || k.gradient.norm() * (hi - lo).norm() > kMagnitudeLimit)
      throw Error(ErrorCode::OutOfRange, "kernel " + std::to_string(i) +
                                             " has a coefficient or gradient beyond 1e100 across the data");
  }
  bool plain = true;
  for (std::size_t i = 0; i < kernels.size(); ++i) {
    kernels[i].center = input.points[i];
    plain = plain && kernels[i].coefficient == kernels[i].value && kernels[i].gradient.isZero(0.0);
    result.refined = result.refined || kernels[i].amplitude != 1.0;
  }
  flag_twins_and_ghosts(input, result.representative, kernels);
  result.kernels = std::move(kernels);
  result.terms = plain ? Terms::Plain : Terms::Interpolating;
  return result;
}

namespace {

// Neighbour distances of the distinct points (neighbours.hpp).
struct Spacing {
  std::vector<double> kth;  // d8 by input index; set at representatives
  double median_nearest = 0.0;
};
Spacing neighbour_spacing(const std::vector<Vec3>& points, const std::vector<Index>& representative,
                          unsigned threads) {
  std::vector<Index> sites;
  for (std::size_t i = 0; i < points.size(); ++i)
    if (representative[i] == Index(i)) sites.push_back(Index(i));
  const NeighbourDistances distances = neighbour_distances(points, sites, kCompactNeighbour, threads);
  Spacing spacing;
  spacing.kth.assign(points.size(), 0.0);
  for (std::size_t s = 0; s < sites.size(); ++s) spacing.kth[sites[s]] = distances.kth[s];
  std::vector<double> nearest = distances.nearest;
  std::nth_element(nearest.begin(), nearest.begin() + nearest.size() / 2, nearest.end());
  spacing.median_nearest = nearest.empty() ? 0.0 : nearest[nearest.size() / 2];
  return spacing;
}

// Compact kernels leave the convex hull of the points by at most the median nearest-neighbour distance,
// and at most half their own d8 (hull.hpp).
std::size_t flatten_to_hull(const std::vector<Vec3>& points, FitResult& result,
                            const std::vector<BoundaryFace>& faces, const std::vector<Index>& work,
                            const Spacing& spacing, unsigned threads) {
  std::vector<double> margin(points.size(), 0.0);
  for (Index i : work) margin[i] = std::min(0.5 * spacing.kth[i], spacing.median_nearest);
  return flatten_against_hull(result.kernels, work, points, boundary_facets(points, result.tets, faces),
                              margin, threads);
}

FitResult fit_as_given(const FitInput& input, const FitSettings& requested) {
  const auto start = Clock::now();
  const FitSettings settings = resolved(requested, input);
  auto report = [&](Phase phase, double fraction) {
    return !settings.progress || settings.progress(phase, fraction);
  };
  FitResult result = triangulate(input, settings);
  FitStats& stats = result.stats;

  // 2. Incidence (the guide points themselves are gathered per point inside the fit loop).
  const auto guides_start = Clock::now();
  const bool compact = settings.compact && settings.topology == Topology::Delaunay;
  // The mesh's boundary faces, found once for the ghosts and the hull (a sort of every face).
  const std::vector<BoundaryFace> boundary =
      settings.ghosts || compact ? boundary_faces(result.tets) : std::vector<BoundaryFace>{};
  // Guide points come from the data mesh, plus mirrored ghost tetrahedra across its boundary if asked:
  // those are appended to the mesh's own for the fit (no copy of the mesh) and dropped after it.
  const std::size_t data_tets = result.tets.size();
  std::vector<Vec3> guide_points;
  if (settings.ghosts) {
    guide_points = input.points;
    result.tets.reserve(data_tets + boundary.size());
    stats.ghosts = add_mirror_ghosts(guide_points, result.tets, boundary);
  }
  // With ghosts every solid angle sums to 4 pi: the boundary points are then the data vertices of the
  // mirrored faces.
  std::vector<char> on_boundary;
  if (settings.ghosts) {
    on_boundary.assign(input.points.size(), 0);
    for (std::size_t t = data_tets; t < result.tets.size(); ++t)
      for (int v = 0; v < 3; ++v) on_boundary[result.tets[t][v]] = 1;
  }
  const std::vector<Vec3>& mesh_points = settings.ghosts ? guide_points : input.points;
  const std::vector<Tet>& mesh_tets = result.tets;
  const Incidence incidence = build_incidence(mesh_points.size(), mesh_tets);
  // A distinct position is fitted if one of its points is not a ghost.
  const bool any_ghosts = !input.ghost_points.empty();
  auto is_ghost = [&](std::size_t i) { return any_ghosts && input.ghost_points[i] != 0; };
  std::vector<char> needed(input.points.size(), 0);
  for (std::size_t i = 0; i < input.points.size(); ++i)
    if (!is_ghost(i)) needed[result.representative[i]] = 1;
  std::vector<Index> work;
  work.reserve(stats.unique_points);
  for (std::size_t i = 0; i < input.points.size(); ++i)
    if (result.representative[i] == Index(i) && needed[i]) work.push_back(Index(i));
  sort_along_z_curve(input.points, work);  // cache locality only: each point's fit is independent
  const Spacing spacing = neighbour_spacing(input.points, result.representative, settings.threads);
  stats.median_spacing = spacing.median_nearest;
  if (!report(Phase::Guides, 1.0)) throw Error(ErrorCode::Cancelled, "cancelled by the progress callback");
  stats.seconds_guides = seconds_since(guides_start);

  // 3-5. Guides, PCA guess and minimisation per distinct point, in parallel.
  const auto fit_start = Clock::now();
  const double fallback_radius = 0.5 * typical_spacing(input.points, stats.unique_points);
  result.kernels.resize(input.points.size());
  std::vector<int> far_counts(input.points.size(), 0), pulled_in(input.points.size(), 0);
  parallel_for(
      work.size(), settings.threads, 64,
      [&](std::size_t begin, std::size_t end) {
        GuideSet guides;
        for (std::size_t w = begin; w < end; ++w) {
          const Index i = work[w];
          const double scale = spacing.kth[i];  // d8
          gather_guides(i, mesh_points, mesh_tets, incidence, settings.far_factor,
                        compact ? kCompactReach * scale : 0.0, guides);
          const Kernel* warm = settings.warm_start ? &(*settings.warm_start)[i] : nullptr;
          result.kernels[i] = fit_kernel(guides, settings, fallback_radius, 1000003ul + std::size_t(i), warm,
                                         compact ? kCompactAxisCap * scale : 0.0);
          if (compact && !(result.kernels[i].flags & kFlagDegenerate))
            result.kernels[i].axes =
                (kCompactGrowth * result.kernels[i].axes).cwiseMin(kCompactAxisCap * scale);
          far_counts[i] = guides.far_replaced;
          pulled_in[i] = guides.pulled_in;
          if (settings.ghosts)
            result.kernels[i].flags = (result.kernels[i].flags & ~std::uint32_t(kFlagBoundary)) |
                                      (on_boundary[i] ? kFlagBoundary : 0u);
        }
      },
      [&](double fraction) { return report(Phase::Fit, fraction); });
  result.tets.resize(data_tets);  // the ghost tetrahedra served the guides only
  if (compact)
    stats.flattened = flatten_to_hull(input.points, result, boundary, work, spacing, settings.threads);

  // Twins share their representative's kernel; every kernel gets its own center and value. A ghost
  // point's kernel is a placeholder sphere of the fallback radius. Two passes: the non-ghost points copy
  // their representative's fitted kernel before any ghost placeholder overwrites it.
  for (std::size_t i = 0; i < input.points.size(); ++i)
    if (!is_ghost(i) && result.representative[i] != Index(i))
      result.kernels[i] = result.kernels[result.representative[i]];
  for (std::size_t i = 0; i < input.points.size(); ++i) {
    if (is_ghost(i)) {
      result.kernels[i] = Kernel{};
      result.kernels[i].axes = Vec3::Constant(fallback_radius);
      ++stats.ghost_points;
    }
    result.kernels[i].center = input.points[i];
    result.kernels[i].value = input.values.empty() ? 0.0 : input.values[i];
  }
  flag_twins_and_ghosts(input, result.representative, result.kernels);
  stats.seconds_fit = seconds_since(fit_start);

  std::vector<double> energies;
  energies.reserve(work.size());
  for (Index i : work) {
    const Kernel& k = result.kernels[i];
    energies.push_back(k.energy);
    stats.paper_energy_mean += k.paper_energy / double(work.size());
    stats.initial_energy_mean += k.initial_energy / double(work.size());
    stats.fallbacks += (k.flags & kFlagPcaFallback) ? 1 : 0;
    stats.degenerate += (k.flags & kFlagDegenerate) ? 1 : 0;
    stats.bounded += (k.flags & kFlagBounded) ? 1 : 0;
    stats.boundary += (k.flags & kFlagBoundary) ? 1 : 0;
    stats.far_guides += std::size_t(far_counts[i]);
    stats.pulled_in += std::size_t(pulled_in[i]);
    stats.oversized += k.axes.maxCoeff() > kCompactAxisCap * spacing.kth[i] ? 1 : 0;
    stats.iterations += k.iterations;
  }
  if (energies.empty())
    throw Error(ErrorCode::InvalidArgument, "every point is a ghost point: nothing to fit");
  stats.energy_mean = std::accumulate(energies.begin(), energies.end(), 0.0) / double(energies.size());
  std::nth_element(energies.begin(), energies.begin() + energies.size() / 2, energies.end());
  stats.energy_median = energies[energies.size() / 2];
  stats.seconds_total = seconds_since(start);
  return result;
}

// The power of two 2^k that brings the largest |coordinate| into [0.5, 1), or 1 if it already lies in
// [2^-20, 2^20]. Multiplying by a power of two is exact, so the fit of the scaled points is the fit of
// the given ones, scaled, without the overflow (|x|^6 in circumcenters and solid angles above ~1e50) or
// underflow (below ~1e-50) that extreme units would cause.
double power_of_two_scale(const std::vector<Vec3>& points) {
  double largest = 0.0;
  for (const Vec3& p : points) largest = std::max(largest, p.cwiseAbs().maxCoeff());
  if (!(largest > 0.0) || (largest >= std::ldexp(1.0, -20) && largest <= std::ldexp(1.0, 20))) return 1.0;
  int exponent = 0;
  std::frexp(largest, &exponent);  // largest = m 2^exponent, m in [0.5, 1)
  return std::ldexp(1.0, -exponent);
}

// A kernel fitted to points scaled by `scale`, in the given units again (lengths / scale, energies /
// scale^2).
void unscale(Kernel& kernel, double scale) {
  kernel.axes /= scale;
  kernel.guide_radius /= scale;
  const double energy_scale = 1.0 / (scale * scale);
  kernel.energy *= energy_scale;
  kernel.initial_energy *= energy_scale;
  kernel.paper_energy *= energy_scale;
}

// Steps 1-5 in the caller's units.
FitResult fit_kernels(const FitInput& input, const FitSettings& settings) {
  const double scale = power_of_two_scale(input.points);
  if (scale == 1.0) return fit_as_given(input, settings);
  FitInput scaled = input;
  for (Vec3& p : scaled.points) p *= scale;
  std::vector<Kernel> warm;
  FitSettings scaled_settings = settings;
  if (settings.warm_start) {
    warm = *settings.warm_start;
    for (Kernel& k : warm) k.axes *= scale, k.center *= scale, k.guide_radius *= scale;
    scaled_settings.warm_start = &warm;
  }
  FitResult result = fit_as_given(scaled, scaled_settings);
  for (std::size_t i = 0; i < result.kernels.size(); ++i) {
    unscale(result.kernels[i], scale);
    result.kernels[i].center = input.points[i];
  }
  const double energy_scale = 1.0 / (scale * scale);
  result.stats.energy_mean *= energy_scale;
  result.stats.energy_median *= energy_scale;
  result.stats.paper_energy_mean *= energy_scale;
  result.stats.initial_energy_mean *= energy_scale;
  result.stats.median_spacing /= scale;
  return result;
}

std::vector<char> twins_and_ghosts(const std::vector<Kernel>& kernels) {
  std::vector<char> skip(kernels.size());
  for (std::size_t i = 0; i < kernels.size(); ++i)
    skip[i] = (kernels[i].flags & (kFlagDuplicate | kFlagGhostPoint)) != 0;
  return skip;
}

}  // namespace

FitResult fit(const FitInput& input, const FitSettings& settings) {
  validate(input, settings);
  FitResult result = fit_kernels(input, settings);
  const auto start = Clock::now();
  const unsigned threads = resolved(settings, input).threads;
  if (settings.refine) {
    RefineSettings refine;
    refine.threads = threads;
    refine_ensemble(result, twins_and_ghosts(result.kernels), refine);
  }
  store_terms(result, settings.terms, threads);
  result.stats.seconds_terms = seconds_since(start);
  result.stats.seconds_total += result.stats.seconds_terms;
  return result;
}

}  // namespace egk
