#include "reconstruct.hpp"

#include <Eigen/IterativeLinearSolvers>
#include <Eigen/Sparse>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <numeric>

#include "errors.hpp"
#include "evaluate.hpp"
#include "parallel.hpp"

namespace egk {
namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

constexpr std::size_t kChunk = 256;
const double kLn4 = std::log(4.0);

void for_range(std::size_t count, unsigned threads, const std::function<void(std::size_t)>& body) {
  parallel_for(
      count, std::max(1u, threads), kChunk,
      [&](std::size_t begin, std::size_t end) {
        for (std::size_t i = begin; i < end; ++i) body(i);
      },
      ProgressPoll());
}

bool takes_part(const Kernel& kernel) {
  return (kernel.flags & (kFlagDuplicate | kFlagGhostPoint)) == 0;
}

// Points sharing a tetrahedron, as CSR over the point indices (the tetrahedra hold representatives).
struct Neighbours {
  std::vector<std::size_t> start;
  std::vector<std::uint32_t> items;
  const std::uint32_t* begin(std::size_t i) const { return items.data() + start[i]; }
  const std::uint32_t* end(std::size_t i) const { return items.data() + start[i + 1]; }
};

// Raw entries (3 per incident tetrahedron, before repeats are dropped) gathered at once: the points are
// taken in ranges of about this many, one pass over the tetrahedra per range, so that the scratch stays
// small (a point has about 80 raw entries and 15 neighbours).
constexpr std::size_t kNeighbourScratch = std::size_t(1) << 24;

Neighbours mesh_neighbours(std::size_t count, const std::vector<Tet>& tets) {
  if (count >= std::numeric_limits<std::uint32_t>::max())
    throw Error(ErrorCode::OutOfRange, "reconstruction: 2^32 points or more");
  std::vector<std::size_t> raw(count, 0);
  for (const Tet& t : tets)
    for (int a = 0; a < 4; ++a) raw[std::size_t(t[a])] += 3;
  Neighbours n;
  n.start.assign(count + 1, 0);
  std::vector<std::uint32_t> scratch;
  std::vector<std::size_t> fill;
  for (std::size_t lo = 0; lo < count;) {
    std::size_t hi = lo, total = 0;
    while (hi < count && (hi == lo || total + raw[hi] <= kNeighbourScratch)) total += raw[hi++];
    fill.resize(hi - lo + 1);
    fill[0] = 0;
    for (std::size_t i = lo; i < hi; ++i) fill[i - lo + 1] = fill[i - lo] + raw[i];
    scratch.resize(total);
    for (const Tet& t : tets)
      for (int a = 0; a < 4; ++a) {
        const std::size_t p = std::size_t(t[a]);
        if (p < lo || p >= hi) continue;
        for (int b = 0; b < 4; ++b)
          if (a != b) scratch[fill[p - lo]++] = std::uint32_t(t[b]);
      }
    // Sort, drop repeats and the point itself (flat tetrahedra at twins repeat a vertex), append.
    for (std::size_t i = lo, first = 0; i < hi; first = fill[i - lo], ++i) {
      std::uint32_t* begin = scratch.data() + first;
      std::uint32_t* end = scratch.data() + fill[i - lo];
      std::sort(begin, end);
      end = std::unique(begin, end);
      end = std::remove(begin, end, std::uint32_t(i));
      n.items.insert(n.items.end(), begin, end);
      n.start[i + 1] = n.items.size();
    }
    lo = hi;
  }
  n.items.shrink_to_fit();
  return n;
}

// The data value at each representative position: its kernel's, or the ghost point's own.
std::vector<double> position_values(const std::vector<Kernel>& kernels,
                                    const std::vector<Index>& representative, std::vector<char>& owned) {
  std::vector<double> values(kernels.size());
  owned.assign(kernels.size(), 0);
  for (std::size_t i = 0; i < kernels.size(); ++i) values[i] = kernels[i].value;
  for (std::size_t i = 0; i < kernels.size(); ++i)
    if (takes_part(kernels[i])) {
      values[representative[i]] = kernels[i].value;
      owned[representative[i]] = 1;
    }
  return values;
}

// Weighted least-squares gradient at point i (normal equations, pseudo-inverse). Returns false if a
// direction was dropped.
bool plane_gradient(std::size_t i, const std::vector<Kernel>& kernels, const std::vector<double>& values,
                    const Neighbours& neighbours, Vec3& gradient) {
  Mat3 normal = Mat3::Zero();
  Vec3 moment = Vec3::Zero();
  const Vec3& x0 = kernels[i].center;
  for (const std::uint32_t* j = neighbours.begin(i); j != neighbours.end(i); ++j) {
    const Vec3 d = kernels[*j].center - x0;
    const double d2 = d.squaredNorm();
    if (!(d2 > 0.0)) continue;
    normal += d * d.transpose() / d2;  // weight |d|^-2: unit directions
    moment += d * ((values[*j] - values[i]) / d2);
  }
  gradient.setZero();
  const Eigen::SelfAdjointEigenSolver<Mat3> eigen(normal);
  const Vec3 lambda = eigen.eigenvalues();
  const double largest = lambda.cwiseAbs().maxCoeff();
  if (!(largest > 0.0)) return false;
  bool full = true;
  for (int a = 0; a < 3; ++a) {
    if (!(lambda[a] > 1e-6 * largest)) {
      full = false;
      continue;
    }
    const Vec3 v = eigen.eigenvectors().col(a);
    gradient += v * (v.dot(moment) / lambda[a]);
  }
  return full;
}

// Half extents of the truncated ellipsoid x^T Q x <= q_max: sqrt(q_max (R diag(a^2) R^T)_ii).
Vec3 truncated_extent(const Kernel& kernel, double q_max) {
  const Mat3 covariance =
      kernel.rotation * kernel.axes.cwiseAbs2().asDiagonal() * kernel.rotation.transpose();
  return (q_max * covariance.diagonal()).cwiseSqrt();
}

// Max of grad . d over the truncated ellipsoid d^T Q d <= q_max: sqrt(q_max grad^T Q^-1 grad).
// w_k(x) = amp_k 0.25^q, 0 beyond the truncation level (q > q_max); d = x - x_k.
double term_weight(const KernelTerm& term, const Vec3& d, double q_max) {
  const double q = d.dot(term.quadric * d);
  return q > q_max ? 0.0 : term.amplitude * std::exp(-kLn4 * q);
}

double linear_extent(const Kernel& kernel, const Vec3& gradient, double q_max) {
  const Vec3 local = kernel.rotation.transpose() * gradient;
  return std::sqrt(q_max * local.cwiseProduct(kernel.axes).squaredNorm());
}

// Row s of the normalised weights Phi_st = w_t(x_s) / sum_u w_u(x_s) at the terms' own points: the
// terms whose truncated support holds x_s, ascending.
using WeightRow = std::vector<std::pair<std::uint32_t, double>>;

void weight_row(const Reconstruction& r, std::size_t s, WeightRow& row) {
  row.clear();
  const Vec3& x = r.terms[s].center;
  double total = 0.0;
  r.tree.for_each_containing(x, [&](std::uint32_t t) {
    const double w = term_weight(r.terms[t], x - r.terms[t].center, r.q_max);
    if (w == 0.0) return;
    row.emplace_back(t, w);
    total += w;
  });
  std::sort(row.begin(), row.end());
  for (auto& entry : row) entry.second /= total;
}

// (R1) at point s from its weights: sum_t Phi_st (c_t + grad_t . (x_s - x_t)).
template <class Entries>
double row_value(const Reconstruction& r, std::size_t s, const Entries& entries,
                 const std::vector<double>& coefficient) {
  double sum = 0.0;
  for (const auto& [column, phi] : entries) {
    const KernelTerm& t = r.terms[column];
    sum += phi * (coefficient[column] + t.gradient.dot(r.terms[s].center - t.center));
  }
  return sum;
}

// Phi stored whole and row-major, for the Krylov solvers (the sweeps use SweepWeights).
struct RowWeights {
  std::vector<std::size_t> start;
  std::vector<std::pair<std::uint32_t, double>> entries;
};

RowWeights point_weights(const Reconstruction& r, unsigned threads) {
  const std::size_t n = r.terms.size();
  std::vector<WeightRow> rows(n);
  for_range(n, threads, [&](std::size_t s) { weight_row(r, s, rows[s]); });
  RowWeights phi;
  phi.start.assign(n + 1, 0);
  for (std::size_t s = 0; s < n; ++s) phi.start[s + 1] = phi.start[s] + rows[s].size();
  phi.entries.reserve(phi.start[n]);
  for (WeightRow& row : rows) {
    phi.entries.insert(phi.entries.end(), row.begin(), row.end());
    row = WeightRow();
  }
  return phi;
}

struct StoredRow {
  const std::pair<std::uint32_t, double>*first, *last;
  const std::pair<std::uint32_t, double>* begin() const { return first; }
  const std::pair<std::uint32_t, double>* end() const { return last; }
};

// (R1) at the terms' own points from the stored weights.
void apply_rows(const Reconstruction& r, const RowWeights& phi, const std::vector<double>& coefficient,
                std::vector<double>& out, unsigned threads) {
  out.resize(r.terms.size());
  for_range(r.terms.size(), threads, [&](std::size_t s) {
    const StoredRow row{phi.entries.data() + phi.start[s], phi.entries.data() + phi.start[s + 1]};
    out[s] = row_value(r, s, row, coefficient);
  });
}

// Phi for the sweeps, in chunks of kChunk points in the tree's order (consecutive queries then meet the
// same nodes and terms; in the ensemble's order, points scattered at random would miss the cache on
// nearly every term). A chunk's rows are computed at its first use and kept while all kept rows stay
// within the budget; the others are computed again at each use, with the same sums, bit for bit.
class SweepWeights {
 public:
  SweepWeights(const Reconstruction& r, std::size_t budget)
      : r_(r), budget_(budget), chunks_((r.terms.size() + kChunk - 1) / kChunk) {}

  // out_s = (R1) at point s for the coefficients c.
  void apply(const std::vector<double>& c, std::vector<double>& out, unsigned threads) {
    out.resize(r_.terms.size());
    parallel_for(
        chunks_.size(), std::max(1u, threads), 1,
        [&](std::size_t begin, std::size_t end) {
          WeightRow row;
          for (std::size_t chunk = begin; chunk < end; ++chunk) apply_chunk(chunk, c, out, row);
        },
        ProgressPoll());
    first_use_ = false;
  }

 private:
  struct Chunk {
    bool stored = false;
    std::vector<std::uint32_t> row_end;  // per point of the chunk
    std::vector<std::uint32_t> column;
    std::vector<double> phi;
  };

  void apply_chunk(std::size_t index, const std::vector<double>& c, std::vector<double>& out,
                   WeightRow& row) {
    Chunk& chunk = chunks_[index];
    const std::size_t first = index * kChunk, last = std::min(r_.terms.size(), first + kChunk);
    if (chunk.stored) {
      for (std::size_t slot = first, e = 0; slot < last; ++slot) {
        const std::size_t s = r_.tree.order[slot];
        double sum = 0.0;
        for (const std::size_t stop = chunk.row_end[slot - first]; e < stop; ++e) {
          const KernelTerm& t = r_.terms[chunk.column[e]];
          sum += chunk.phi[e] * (c[chunk.column[e]] + t.gradient.dot(r_.terms[s].center - t.center));
        }
        out[s] = sum;
      }
      return;
    }
    const bool keep = first_use_;
    for (std::size_t slot = first; slot < last; ++slot) {
      const std::size_t s = r_.tree.order[slot];
      weight_row(r_, s, row);
      out[s] = row_value(r_, s, row, c);
      if (!keep) continue;
      for (const auto& [column, phi] : row) chunk.column.push_back(column), chunk.phi.push_back(phi);
      chunk.row_end.push_back(std::uint32_t(chunk.column.size()));
    }
    if (!keep) return;
    const std::size_t bytes = chunk.column.size() * (sizeof(std::uint32_t) + sizeof(double));
    if (stored_bytes_.fetch_add(bytes) + bytes <= budget_) {
      chunk.column.shrink_to_fit(), chunk.phi.shrink_to_fit();
      chunk.stored = true;
    } else {
      chunk = Chunk();
    }
  }

  const Reconstruction& r_;
  std::size_t budget_;
  std::vector<Chunk> chunks_;
  bool first_use_ = true;
  std::atomic<std::size_t> stored_bytes_{0};
};

double rms(const std::vector<double>& a, const std::vector<double>& b) {
  double sum = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) sum += (a[i] - b[i]) * (a[i] - b[i]);
  return a.empty() ? 0.0 : std::sqrt(sum / double(a.size()));
}

struct Bounds {
  std::vector<double> lo, hi;  // per term
  void clamp(std::vector<double>& c) const {
    for (std::size_t s = 0; s < c.size(); ++s) c[s] = std::clamp(c[s], lo[s], hi[s]);
  }
};

// Projected residual correction (iterated approximate MLS, Fasshauer & Zhang 2007):
//   c <- P(c + f - R(c)),
// stopped after max_sweeps, or once a sweep lowers the RMS residual by less than `stall` (kept), or raises
// it (undone).
void solve_sweeps(const Reconstruction& r, const std::vector<double>& f, const Bounds& bounds,
                  const ReconstructSettings& settings, std::vector<double>& c, ReconstructStats& stats) {
  SweepWeights weights(r, settings.stored_budget);
  std::vector<double> fitted;
  weights.apply(c, fitted, settings.threads);
  double residual = rms(fitted, f);
  stats.residual_before = residual;
  for (int sweep = 0; sweep < settings.max_sweeps; ++sweep) {
    std::vector<double> next = c;
    for (std::size_t s = 0; s < c.size(); ++s) next[s] += f[s] - fitted[s];
    bounds.clamp(next);
    std::vector<double> next_fitted;
    weights.apply(next, next_fitted, settings.threads);
    const double next_residual = rms(next_fitted, f);
    if (!(next_residual < residual)) break;
    c.swap(next);
    fitted.swap(next_fitted);
    ++stats.sweeps;
    const bool stalled = next_residual > settings.sweep_stall * residual;
    residual = next_residual;
    if (stalled) break;
  }
  stats.residual_after = residual;
}

using SparseRows = Eigen::SparseMatrix<double, Eigen::RowMajor>;

SparseRows sparse_phi(const RowWeights& phi, std::size_t n) {
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(phi.entries.size());
  for (std::size_t s = 0; s < n; ++s)
    for (std::size_t e = phi.start[s]; e < phi.start[s + 1]; ++e)
      triplets.emplace_back(int(s), int(phi.entries[e].first), phi.entries[e].second);
  SparseRows matrix{Eigen::Index(n), Eigen::Index(n)};
  matrix.setFromTriplets(triplets.begin(), triplets.end());
  return matrix;
}

// Krylov solves of Phi c = f - G (G: the gradient terms at the points) or of its Tikhonov form, then
// projected onto the bounds.
void solve_krylov(const Reconstruction& r, const std::vector<double>& f, const Bounds& bounds,
                  const ReconstructSettings& settings, std::vector<double>& c, ReconstructStats& stats) {
  const std::size_t n = r.terms.size();
  const RowWeights phi = point_weights(r, settings.threads);
  std::vector<double> fitted, zero(n, 0.0);
  apply_rows(r, phi, c, fitted, settings.threads);
  stats.residual_before = rms(fitted, f);
  std::vector<double> gradient_part;
  apply_rows(r, phi, zero, gradient_part, settings.threads);
  const SparseRows matrix = sparse_phi(phi, n);
  Eigen::VectorXd rhs(n), start(n);
  for (std::size_t s = 0; s < n; ++s) rhs[s] = f[s] - gradient_part[s], start[s] = c[s];
  Eigen::VectorXd solution;
  if (settings.solver == CoefficientSolver::BiCgStab) {
    Eigen::BiCGSTAB<SparseRows> solver(matrix);
    solver.setMaxIterations(settings.max_krylov_iterations);
    solver.setTolerance(settings.krylov_tolerance);
    solution = solver.solveWithGuess(rhs, start);
    stats.sweeps = int(solver.iterations());
  } else {
    // min |Phi d - rho|^2 + lambda |d|^2 with d = c - f, rho = rhs - Phi f: least squares on [Phi;
    // sqrt(lambda) I].
    std::vector<Eigen::Triplet<double>> triplets;
    for (int row = 0; row < matrix.outerSize(); ++row)
      for (SparseRows::InnerIterator it(matrix, row); it; ++it)
        triplets.emplace_back(row, int(it.col()), it.value());
    const double root = std::sqrt(settings.tikhonov);
    for (std::size_t s = 0; s < n; ++s) triplets.emplace_back(int(n + s), int(s), root);
    Eigen::SparseMatrix<double> stacked(int(2 * n), int(n));
    stacked.setFromTriplets(triplets.begin(), triplets.end());
    Eigen::VectorXd stacked_rhs = Eigen::VectorXd::Zero(2 * n);
    stacked_rhs.head(n) = rhs - matrix * start;
    Eigen::LeastSquaresConjugateGradient<Eigen::SparseMatrix<double>> solver(stacked);
    solver.setMaxIterations(settings.max_krylov_iterations);
    solver.setTolerance(settings.krylov_tolerance);
    solution = start + solver.solve(stacked_rhs);
    stats.sweeps = int(solver.iterations());
  }
  // Safeguard: the projected solution replaces the start only if it is finite and fits the data better.
  std::vector<double> projected(c);
  for (std::size_t s = 0; s < n; ++s) projected[s] = solution[s];
  bounds.clamp(projected);
  apply_rows(r, phi, projected, fitted, settings.threads);
  const double residual = rms(fitted, f);
  stats.residual_after = stats.residual_before;
  if (solution.allFinite() && residual < stats.residual_before) {
    c.swap(projected);
    stats.residual_after = residual;
  }
}

// Scales each term's gradient by alpha in [0, 1] (Barth & Jespersen 1989) so that its linear part
// c + alpha grad . d stays in a band: for Support, [band.lo, band.hi] over the whole truncated support,
// where max grad . d = sqrt(q_max grad^T Q^-1 grad); for Vertex, [local.lo, local.hi] (widened to contain
// c) at the mesh neighbours. Returns the number of gradients scaled down.
std::size_t limit_gradients(Reconstruction& r, const std::vector<Kernel>& kernels, const Bounds& band,
                            bool support, const Neighbours& neighbours,
                            const std::vector<Index>& representative, unsigned threads) {
  std::vector<char> limited(r.terms.size(), 0);
  for_range(r.terms.size(), threads, [&](std::size_t s) {
    KernelTerm& t = r.terms[s];
    const double c = t.coefficient;
    const double lo = std::min(band.lo[s], c), hi = std::max(band.hi[s], c);
    double alpha = 1.0;
    if (support) {
      const double extent = linear_extent(kernels[t.kernel], t.gradient, r.q_max);
      if (extent > 0.0) alpha = std::min({alpha, (hi - c) / extent, (c - lo) / extent});
    } else {
      const std::size_t p = std::size_t(representative[t.kernel]);
      for (const std::uint32_t* j = neighbours.begin(p); j != neighbours.end(p); ++j) {
        const double rise = t.gradient.dot(kernels[*j].center - t.center);
        if (rise > 0.0) alpha = std::min(alpha, (hi - c) / rise);
        if (rise < 0.0) alpha = std::min(alpha, (lo - c) / rise);
      }
    }
    if (alpha < 1.0) {
      t.gradient *= std::max(0.0, alpha);
      limited[s] = 1;
    }
  });
  return std::size_t(std::count(limited.begin(), limited.end(), 1));
}

// Per representative position that has a kernel: the least-squares gradient.
std::vector<Vec3> position_gradients(const std::vector<Kernel>& kernels, const std::vector<double>& values,
                                     const std::vector<char>& owned, const Neighbours& neighbours,
                                     const std::vector<Index>& representative, unsigned threads,
                                     std::size_t* flat) {
  std::vector<Vec3> gradient(kernels.size(), Vec3::Zero());
  std::vector<char> dropped(kernels.size(), 0);
  for_range(kernels.size(), threads, [&](std::size_t i) {
    if (representative[i] == Index(i) && owned[i])
      dropped[i] = !plane_gradient(i, kernels, values, neighbours, gradient[i]);
  });
  if (flat) *flat = std::size_t(std::count(dropped.begin(), dropped.end(), 1));
  return gradient;
}

}  // namespace

void KernelTree::build(const std::vector<Vec3>& lo, const std::vector<Vec3>& hi) {
  nodes.clear();
  order.resize(lo.size());
  std::iota(order.begin(), order.end(), 0u);
  if (lo.empty()) return;
  std::vector<Vec3> middle(lo.size());
  for (std::size_t i = 0; i < lo.size(); ++i) middle[i] = 0.5 * (lo[i] + hi[i]);
  // Iterative build: (node, begin, end) on a work list, children appended in a fixed order.
  struct Work {
    std::uint32_t node, begin, end;
  };
  std::vector<Work> work{{0, 0, std::uint32_t(lo.size())}};
  nodes.emplace_back();
  while (!work.empty()) {
    const Work w = work.back();
    work.pop_back();
    Vec3 box_lo = lo[order[w.begin]], box_hi = hi[order[w.begin]];
    Vec3 mid_lo = middle[order[w.begin]], mid_hi = mid_lo;
    for (std::uint32_t s = w.begin; s < w.end; ++s) {
      box_lo = box_lo.cwiseMin(lo[order[s]]);
      box_hi = box_hi.cwiseMax(hi[order[s]]);
      mid_lo = mid_lo.cwiseMin(middle[order[s]]);
      mid_hi = mid_hi.cwiseMax(middle[order[s]]);
    }
    nodes[w.node].lo = box_lo;
    nodes[w.node].hi = box_hi;
    nodes[w.node].begin = w.begin;
    nodes[w.node].end = w.end;
    if (w.end - w.begin <= 4) continue;
    int axis = 0;
    (mid_hi - mid_lo).maxCoeff(&axis);
    const std::uint32_t split = w.begin + (w.end - w.begin) / 2;
    std::nth_element(order.begin() + w.begin, order.begin() + split, order.begin() + w.end,
                     [&](std::uint32_t a, std::uint32_t b) {
                       return middle[a][axis] < middle[b][axis] ||
                              (middle[a][axis] == middle[b][axis] && a < b);
                     });
    const std::uint32_t left = std::uint32_t(nodes.size());
    nodes.emplace_back();
    nodes.emplace_back();
    nodes[w.node].left = left;
    nodes[w.node].right = left + 1;
    work.push_back({left + 1, split, w.end});
    work.push_back({left, w.begin, split});
  }
}

std::vector<Vec3> estimate_gradients(const std::vector<Kernel>& kernels, const std::vector<Tet>& tets,
                                     const std::vector<Index>& representative, unsigned threads,
                                     std::size_t* flat) {
  std::vector<char> owned;
  const std::vector<double> values = position_values(kernels, representative, owned);
  const Neighbours neighbours = mesh_neighbours(kernels.size(), tets);
  std::vector<Vec3> gradient =
      position_gradients(kernels, values, owned, neighbours, representative, threads, flat);
  for (std::size_t i = 0; i < kernels.size(); ++i)
    gradient[i] = (kernels[i].flags & kFlagGhostPoint) ? Vec3::Zero() : gradient[representative[i]];
  return gradient;
}

Reconstruction prepare_reconstruction(const std::vector<Kernel>& kernels, const std::vector<Tet>& tets,
                                      const std::vector<Index>& representative,
                                      const ReconstructSettings& settings) {
  if (representative.size() != kernels.size())
    throw Error(ErrorCode::InvalidArgument, "reconstruction: one representative per kernel expected");
  if (!(settings.cutoff > 0.0 && settings.cutoff < 1.0))
    throw Error(ErrorCode::InvalidArgument, "reconstruction: cutoff must lie in (0, 1)");
  Reconstruction r;
  r.q_max = truncation_level(settings.cutoff);
  const unsigned threads = std::max(1u, settings.threads);

  // 1. Neighbours, values at the positions, gradients.
  auto start = Clock::now();
  const Neighbours neighbours = mesh_neighbours(kernels.size(), tets);
  std::vector<char> owned;
  const std::vector<double> values = position_values(kernels, representative, owned);
  std::vector<Vec3> gradient(kernels.size(), Vec3::Zero());
  if (settings.gradients)
    gradient = position_gradients(kernels, values, owned, neighbours, representative, threads,
                                  &r.stats.flat_gradients);
  r.stats.seconds_gradients = seconds_since(start);

  // 2. Terms (kernels that take part, each at its position's gradient) and their tree.
  start = Clock::now();
  std::vector<Vec3> lo, hi;
  r.terms.reserve(kernels.size());
  for (std::size_t i = 0; i < kernels.size(); ++i) {
    if (!takes_part(kernels[i])) continue;
    KernelTerm t;
    t.center = kernels[i].center;
    t.quadric = quadric_of(kernels[i]);
    t.amplitude = kernels[i].amplitude;
    t.coefficient = kernels[i].value;
    t.gradient = gradient[representative[i]];
    t.kernel = Index(i);
    r.terms.push_back(t);
    const Vec3 extent = truncated_extent(kernels[i], r.q_max);
    lo.push_back(t.center - extent);
    hi.push_back(t.center + extent);
  }
  r.stats.kernels = r.terms.size();
  r.tree.build(lo, hi);
  const std::size_t n = r.terms.size();
  if (n == 0) return r;

  // 3. Ranges: the point's and its neighbours' values (coefficient bounds, Vertex), the data's (Clamp,
  // Support).
  std::vector<double> f(n);
  Bounds range{std::vector<double>(n), std::vector<double>(n)};
  double data_lo = HUGE_VAL, data_hi = -HUGE_VAL;
  for (std::size_t s = 0; s < n; ++s) {
    const std::size_t p = std::size_t(representative[r.terms[s].kernel]);
    f[s] = r.terms[s].coefficient;
    range.lo[s] = range.hi[s] = f[s];
    for (const std::uint32_t* j = neighbours.begin(p); j != neighbours.end(p); ++j) {
      range.lo[s] = std::min(range.lo[s], values[*j]);
      range.hi[s] = std::max(range.hi[s], values[*j]);
    }
    data_lo = std::min(data_lo, range.lo[s]);
    data_hi = std::max(data_hi, range.hi[s]);
  }
  const double slack = settings.limiter_margin * (data_hi - data_lo);
  const Bounds band{std::vector<double>(n, data_lo - slack), std::vector<double>(n, data_hi + slack)};
  Bounds coefficient_bounds = range, local = range;
  for (std::size_t s = 0; s < n; ++s) {
    const double width = range.hi[s] - range.lo[s];
    coefficient_bounds.lo[s] = std::max(range.lo[s] - settings.coefficient_margin * width, band.lo[s]);
    coefficient_bounds.hi[s] = std::min(range.hi[s] + settings.coefficient_margin * width, band.hi[s]);
    local.lo[s] = range.lo[s] - settings.vertex_margin * width;
    local.hi[s] = range.hi[s] + settings.vertex_margin * width;
  }
  const bool limit = settings.limiter == Limiter::Vertex || settings.limiter == Limiter::Support;
  const bool support = settings.limiter == Limiter::Support;
  const Bounds& limiter_band = support ? band : local;
  if (limit) limit_gradients(r, kernels, limiter_band, support, neighbours, representative, threads);
  if (settings.limiter != Limiter::None && !support) clamp_band(kernels, r.lo, r.hi);

  // 4. Coefficients, then the limiter again at the final coefficients.
  std::vector<double> c = f;
  r.stats.seconds_weights = seconds_since(start);
  start = Clock::now();
  if (settings.solver != CoefficientSolver::None) {
    if (settings.solver == CoefficientSolver::Sweeps)
      solve_sweeps(r, f, coefficient_bounds, settings, c, r.stats);
    else
      solve_krylov(r, f, coefficient_bounds, settings, c, r.stats);
    for (std::size_t s = 0; s < n; ++s) {
      r.terms[s].coefficient = c[s];
      r.stats.clamped +=
          (c[s] == coefficient_bounds.lo[s] || c[s] == coefficient_bounds.hi[s]) && c[s] != f[s];
    }
  }
  if (limit)
    r.stats.limited = limit_gradients(r, kernels, limiter_band, support, neighbours, representative, threads);
  r.stats.seconds_coefficients = seconds_since(start);
  return r;
}

double reconstruct_at(const Reconstruction& r, const Vec3& x, double* weight) {
  double total = 0.0, sum = 0.0;
  r.tree.for_each_containing(x, [&](std::uint32_t s) {
    const KernelTerm& t = r.terms[s];
    const Vec3 d = x - t.center;
    const double w = term_weight(t, d, r.q_max);
    if (w == 0.0) return;
    total += w;
    sum += w * (t.coefficient + t.gradient.dot(d));
  });
  if (weight) *weight = total;
  return total > 0.0 ? std::clamp(sum / total, r.lo, r.hi) : 0.0;
}

void reconstruct_points(const Reconstruction& r, const std::vector<Vec3>& points, std::vector<double>& values,
                        std::vector<double>* weights, unsigned threads) {
  values.resize(points.size());
  if (weights) weights->resize(points.size());
  for_range(points.size(), threads, [&](std::size_t i) {
    values[i] = reconstruct_at(r, points[i], weights ? &(*weights)[i] : nullptr);
  });
}

void clamp_band(const std::vector<Kernel>& kernels, double& lo, double& hi) {
  double v_lo = HUGE_VAL, v_hi = -HUGE_VAL;
  for (const Kernel& k : kernels)
    if (takes_part(k)) v_lo = std::min(v_lo, k.value), v_hi = std::max(v_hi, k.value);
  lo = -HUGE_VAL, hi = HUGE_VAL;
  if (v_lo > v_hi) return;
  const double slack = kClampMargin * (v_hi - v_lo);
  lo = v_lo - slack;
  hi = v_hi + slack;
}

Reconstruction stored_reconstruction(const std::vector<Kernel>& kernels, const std::vector<char>& skip,
                                     double cutoff) {
  if (!skip.empty() && skip.size() != kernels.size())
    throw Error(ErrorCode::InvalidArgument, "reconstruction: one skip flag per kernel expected");
  Reconstruction r;
  r.q_max = truncation_level(cutoff);
  std::vector<Vec3> lo, hi;
  for (std::size_t i = 0; i < kernels.size(); ++i) {
    if (!skip.empty() && skip[i]) continue;
    const Kernel& k = kernels[i];
    KernelTerm t;
    t.center = k.center;
    t.quadric = quadric_of(k);
    t.amplitude = k.amplitude;
    t.coefficient = k.coefficient;
    t.gradient = k.gradient;
    t.kernel = Index(i);
    r.terms.push_back(t);
    const Vec3 extent = truncated_extent(k, r.q_max);
    lo.push_back(t.center - extent);
    hi.push_back(t.center + extent);
  }
  r.stats.kernels = r.terms.size();
  r.tree.build(lo, hi);
  clamp_band(kernels, r.lo, r.hi);
  return r;
}

ReconstructSettings settings_of(Terms terms, unsigned threads) {
  ReconstructSettings settings;
  settings.threads = std::max(1u, threads);
  settings.gradients = terms != Terms::Plain;
  settings.solver = terms == Terms::Interpolating ? CoefficientSolver::Sweeps : CoefficientSolver::None;
  return settings;
}

ReconstructStats store_terms(FitResult& result, Terms terms, unsigned threads) {
  std::vector<Kernel>& kernels = result.kernels;
  set_plain_terms(kernels);
  result.terms = terms;
  if (terms == Terms::Plain) return result.terms_stats = ReconstructStats{};
  const Reconstruction r =
      prepare_reconstruction(kernels, result.tets, result.representative, settings_of(terms, threads));
  for (const KernelTerm& t : r.terms) {
    kernels[t.kernel].coefficient = t.coefficient;
    kernels[t.kernel].gradient = t.gradient;
  }
  // Twins share their position's kernel's terms (also where a ghost point comes first there).
  const std::vector<Index> drawn = drawn_kernels(result);
  for (std::size_t i = 0; i < kernels.size(); ++i) {
    if (drawn[i] < 0 || drawn[i] == Index(i)) continue;
    kernels[i].coefficient = kernels[std::size_t(drawn[i])].coefficient;
    kernels[i].gradient = kernels[std::size_t(drawn[i])].gradient;
  }
  return result.terms_stats = r.stats;
}

void set_values(FitResult& result, const std::vector<double>& values) {
  if (values.size() != result.kernels.size())
    throw Error(ErrorCode::InvalidArgument, "values: count " + std::to_string(values.size()) +
                                                " differs from the kernel count " +
                                                std::to_string(result.kernels.size()));
  for (std::size_t i = 0; i < values.size(); ++i) check_value(i, values[i]);
  for (std::size_t i = 0; i < values.size(); ++i) result.kernels[i].value = values[i];
  store_terms(result, result.terms, result.stats.threads);
}

void sample_ensemble(const FitResult& result, const std::vector<char>& skip, const EvalSettings& settings,
                     const std::vector<Vec3>& points, std::vector<double>& values,
                     std::vector<double>* weights) {
  check(settings);
  const Reconstruction r = stored_reconstruction(result.kernels, skip, settings.cutoff);
  reconstruct_points(r, points, values, weights, worker_threads(settings.threads));
}

}  // namespace egk
