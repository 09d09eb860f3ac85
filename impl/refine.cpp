#include "refine.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <new>

#include "errors.hpp"
#include "evaluate.hpp"
#include "geometry.hpp"
#include "ghosts.hpp"
#include "large_array.hpp"
#include "parallel.hpp"
#include "reconstruct.hpp"

namespace egk {
namespace {

// Fixed sizes of the work split. None depends on the thread count, so neither do the results.
constexpr std::size_t kLeaf = 32;           // samples per leaf of the search tree
constexpr std::size_t kGroup = 8;           // kernels that share one search of the tree
constexpr std::size_t kBlock = 1024;        // kernels per block: G's storage and the scatter's unit
constexpr std::size_t kSampleChunk = 4096;  // samples per unit of the gather

template <class T>
using Array = LargeArray<T>;

// The samples in the search tree's order: positions (one array per axis), weights and targets.
struct Samples {
  Array<double> x, y, z, weight;
  Array<std::uint8_t> target;  // 1 inside the mesh, 0 just outside
  std::size_t size() const { return weight.size(); }
};

// A sample as the mesh gives it.
struct Found {
  Vec3 position;
  double weight;
  std::uint32_t index;  // among the found samples (the tree's tie-break)
  std::uint8_t target;
};

// Centroids of the non-flat tetrahedra (target 1) and, with outside_weight > 0, of the tetrahedra
// mirrored across the boundary faces (target 0), weighted by volume.
Array<Found> mesh_samples(const std::vector<Kernel>& kernels, const std::vector<Tet>& tets,
                          double outside_weight) {
  std::vector<Vec3> points(kernels.size());
  for (std::size_t i = 0; i < kernels.size(); ++i) points[i] = kernels[i].center;
  std::vector<Tet> mirrored;
  if (outside_weight > 0.0) {
    mirrored = tets;
    add_mirror_ghosts(points, mirrored);
  }
  const std::vector<Tet>& all = outside_weight > 0.0 ? mirrored : tets;
  if (all.size() >= std::numeric_limits<std::uint32_t>::max())
    throw Error(ErrorCode::OutOfRange, "refinement: 2^32 sample tetrahedra or more");
  Array<Found> found;
  found.reserve(all.size());
  for (std::size_t n = 0; n < all.size(); ++n) {
    const Tet& t = all[n];
    const Vec3& p0 = points[t[0]];
    const Vec3 a = points[t[1]] - p0, b = points[t[2]] - p0, c = points[t[3]] - p0;
    const double volume = std::abs(a.dot(b.cross(c))) / 6.0;
    if (!(volume > 1e-12 * a.norm() * b.norm() * c.norm())) continue;
    const bool outside = n >= tets.size();
    found.push_back({p0 + (a + b + c) / 4.0, outside ? outside_weight * volume : volume,
                     std::uint32_t(found.size()), std::uint8_t(outside ? 0 : 1)});
  }
  return found;
}

struct Box {
  Vec3 lo, hi;
};

bool overlap(const Box& a, const Box& b) {
  for (int i = 0; i < 3; ++i)
    if (a.lo[i] > b.hi[i] || a.hi[i] < b.lo[i]) return false;
  return true;
}

// A k-d tree over the samples, which it reorders: every node halves its samples across the longest side
// of its box, down to leaves of at most kLeaf samples. Nodes are stored depth first: a node's children
// follow it (left first), and a depth-first walk meets the leaves, and so the samples, in ascending order.
class SampleTree {
 public:
  struct Node {
    Box box;
    std::uint32_t begin, end;  // samples
    std::uint32_t right;       // the right child; 0 for a leaf (the left child is the next node)
  };
  Array<Node> nodes;

  // Orders the found samples (it takes them) into `samples`. The subtrees below the first levels are
  // built in parallel; the tree depends on the samples only.
  SampleTree(Array<Found> found, unsigned threads, Samples& samples) : items_(std::move(found)) {
    const std::size_t n = items_.size();
    if (n == 0) return;
    nodes.resize(node_count(std::uint32_t(n)));
    struct Task {
      std::uint32_t node, begin, end;
      int depth;
    };
    // 2 to 16 subtrees, about two per thread (the tree is the same whatever the depth).
    int parallel_depth = 1;
    while (parallel_depth < 4 && (1u << parallel_depth) < 2 * threads) ++parallel_depth;
    std::vector<Task> tasks, pending{{0, 0, std::uint32_t(n), 0}};
    while (!pending.empty()) {
      const Task task = pending.back();
      pending.pop_back();
      if (task.depth == parallel_depth || task.end - task.begin <= kLeaf) {
        tasks.push_back(task);
        continue;
      }
      const std::uint32_t middle = split(task.node, task.begin, task.end);
      pending.push_back({nodes[task.node].right, middle, task.end, task.depth + 1});
      pending.push_back({task.node + 1, task.begin, middle, task.depth + 1});
    }
    parallel_for(
        tasks.size(), threads, 1,
        [&](std::size_t begin, std::size_t end) {
          for (std::size_t t = begin; t < end; ++t) build(tasks[t].node, tasks[t].begin, tasks[t].end);
        },
        nullptr);
    samples.x.resize(n), samples.y.resize(n), samples.z.resize(n);
    samples.weight.resize(n), samples.target.resize(n);
    for (std::size_t s = 0; s < n; ++s) {
      const Found& item = items_[s];
      samples.x[s] = item.position[0], samples.y[s] = item.position[1], samples.z[s] = item.position[2];
      samples.weight[s] = item.weight;
      samples.target[s] = item.target;
    }
    items_ = {};
  }

  // The leaves whose boxes meet `box`, ascending.
  void leaves_meeting(const Box& box, std::vector<std::uint32_t>& out) const {
    out.clear();
    std::uint32_t stack[64];  // depth + 1 at most; the depth is log2(samples / kLeaf) rounded up
    std::size_t top = 0;
    stack[top++] = 0;
    while (top > 0) {
      const std::uint32_t index = stack[--top];
      const Node& node = nodes[index];
      if (!overlap(node.box, box)) continue;
      if (node.right == 0) {
        out.push_back(index);
        continue;
      }
      stack[top++] = node.right;
      stack[top++] = index + 1;
    }
  }

 private:
  Array<Found> items_;

  // Nodes of a subtree over `size` samples (a walk over them: about size / kLeaf steps).
  static std::uint32_t node_count(std::uint32_t size) {
    return size <= kLeaf ? 1 : 1 + node_count(size / 2) + node_count(size - size / 2);
  }

  // Fills node `index` over items [begin, end) and, unless it is a leaf, splits them at their middle
  // across its box's longest side (ties by sample index); returns the middle (end for a leaf).
  std::uint32_t split(std::uint32_t index, std::uint32_t begin, std::uint32_t end) {
    Box box{items_[begin].position, items_[begin].position};
    for (std::uint32_t s = begin + 1; s < end; ++s)
      box.lo = box.lo.cwiseMin(items_[s].position), box.hi = box.hi.cwiseMax(items_[s].position);
    nodes[index] = {box, begin, end, 0};
    if (end - begin <= kLeaf) return end;
    int axis = 0;
    (box.hi - box.lo).maxCoeff(&axis);
    const std::uint32_t middle = begin + (end - begin) / 2;
    std::nth_element(items_.begin() + begin, items_.begin() + middle, items_.begin() + end,
                     [axis](const Found& a, const Found& b) {
                       return a.position[axis] < b.position[axis] ||
                              (a.position[axis] == b.position[axis] && a.index < b.index);
                     });
    nodes[index].right = index + 1 + node_count(middle - begin);
    return middle;
  }

  void build(std::uint32_t index, std::uint32_t begin, std::uint32_t end) {
    const std::uint32_t middle = split(index, begin, end);
    if (middle == end) return;
    build(index + 1, begin, middle);
    build(nodes[index].right, middle, end);
  }
};

// A kernel's truncated support {x : q(x) = (x - c)^T Q (x - c) <= q_max} and two conservative box tests.
// A box cannot hold a point of the support if it misses the support's bounding box, or if it lies beyond
// the support along the gradient of q at its middle m: with d = m - c and r the box's half extents, every
// point y of the box has sqrt(q(y)) >= (q(m) - sum_j r_j |(Q d)_j|) / sqrt(q(m)) (Cauchy-Schwarz in the
// metric Q), so q(m) - sum_j r_j |(Q d)_j| > sqrt(q_max q(m)) separates them. Both tests allow a margin
// for rounding; the sample test q <= q_max decides.
struct Support {
  Vec3 center;
  Mat3 Q;
  Vec3 extent;  // half extents of the bounding box
  double q_max;

  Support(const Kernel& kernel, double level) : center(kernel.center), Q(quadric_of(kernel)), q_max(level) {
    const Mat3 covariance =
        kernel.rotation * kernel.axes.cwiseAbs2().asDiagonal() * kernel.rotation.transpose();
    extent = (1.0 + 1e-9) * (q_max * covariance.diagonal()).cwiseSqrt();
  }

  Box bounds() const { return {center - extent, center + extent}; }

  // The gradient test (the caller has made the bounding box test). Its rounding error stays below the
  // 1e-9 margin while q(m) < 1e10 q_max; a box farther out (and yet reaching the bounding box) is kept.
  bool may_meet(const Box& box) const {
    const Vec3 d = 0.5 * (box.lo + box.hi) - center, half = 0.5 * (box.hi - box.lo);
    const Vec3 gradient = Q * d;
    const double q = d.dot(gradient), gap = q - half.dot(gradient.cwiseAbs());
    return !(gap > 0.0 && gap * gap > (1.0 + 1e-9) * q_max * q && q < 1e10 * q_max);
  }
};

// The leaves a group of kernels may meet, with their boxes side by side for a branch-free first test.
struct Candidates {
  std::vector<std::uint32_t> leaves;
  std::vector<double> bounds[6];  // lo x, y, z, hi x, y, z per leaf
  std::vector<std::uint32_t> passing;

  void find(const SampleTree& tree, const Box& box) {
    tree.leaves_meeting(box, leaves);
    for (int i = 0; i < 6; ++i) bounds[i].resize(leaves.size());
    for (std::size_t j = 0; j < leaves.size(); ++j) {
      const Box& leaf = tree.nodes[leaves[j]].box;
      for (int a = 0; a < 3; ++a) bounds[a][j] = leaf.lo[a], bounds[3 + a][j] = leaf.hi[a];
    }
    passing.resize(leaves.size());
  }
};

// The rows of a block as they are found: sample index and g per entry.
struct RowScratch {
  Array<std::uint32_t> sample;
  Array<float> g;
  std::size_t size = 0;

  void make_room(std::size_t more) {
    if (size + more > sample.size()) {
      sample.resize(2 * (size + more));
      g.resize(2 * (size + more));
    }
  }
};

// Appends the samples of the kernel's support (ascending) and g = 0.25^q there, looking in the
// candidate leaves (ascending) only.
void support_row(const Support& support, const SampleTree& tree, const Samples& samples,
                 Candidates& candidates, double q_max, RowScratch& row) {
  const double ln4 = std::log(4.0);
  const Mat3& Q = support.Q;
  const double qxx = Q(0, 0), qyy = Q(1, 1), qzz = Q(2, 2);
  const double qxy = 2.0 * Q(0, 1), qxz = 2.0 * Q(0, 2), qyz = 2.0 * Q(1, 2);
  const double cx = support.center[0], cy = support.center[1], cz = support.center[2];
  // The candidates that meet the support's bounding box, then those the gradient test keeps.
  const Vec3 lo = support.center - support.extent, hi = support.center + support.extent;
  const double* b[6];
  for (int i = 0; i < 6; ++i) b[i] = candidates.bounds[i].data();
  std::uint32_t* passing = candidates.passing.data();
  std::size_t count = 0;
  for (std::size_t j = 0; j < candidates.leaves.size(); ++j) {
    passing[count] = std::uint32_t(j);
    count += (b[0][j] <= hi[0]) & (b[3][j] >= lo[0]) & (b[1][j] <= hi[1]) & (b[4][j] >= lo[1]) &
             (b[2][j] <= hi[2]) & (b[5][j] >= lo[2]);
  }
  for (std::size_t k = 0; k < count; ++k) {
    const SampleTree::Node& leaf = tree.nodes[candidates.leaves[passing[k]]];
    if (!support.may_meet(leaf.box)) continue;
    const std::uint32_t n = leaf.end - leaf.begin;
    const double* x = samples.x.data() + leaf.begin;
    const double* y = samples.y.data() + leaf.begin;
    const double* z = samples.z.data() + leaf.begin;
    double q[kLeaf];
    for (std::uint32_t j = 0; j < n; ++j) {
      const double dx = x[j] - cx, dy = y[j] - cy, dz = z[j] - cz;
      q[j] = dx * (qxx * dx + qxy * dy + qxz * dz) + dy * (qyy * dy + qyz * dz) + dz * (qzz * dz);
    }
    row.make_room(n);
    std::uint32_t* sample = row.sample.data() + row.size;
    float* g = row.g.data() + row.size;
    std::size_t found = 0;
    for (std::uint32_t j = 0; j < n; ++j) {
      sample[found] = leaf.begin + j;
      found += q[j] <= q_max;
    }
    for (std::size_t e = 0; e < found; ++e) g[e] = float(std::exp(-ln4 * q[sample[e] - leaf.begin]));
    row.size += found;
  }
}

// Stored rows' memory: pieces of large chunks (allocate_large), never given back one by one.
class Arena {
 public:
  Arena() = default;
  Arena(const Arena&) = delete;
  Arena& operator=(const Arena&) = delete;
  ~Arena() {
    for (void* chunk : chunks_) std::free(chunk);
  }

  // Room for `count` objects of T (a trivial type; uninitialised).
  template <class T>
  T* take(std::size_t count) {
    const std::size_t bytes = (count * sizeof(T) + 15) / 16 * 16;
    if (bytes > left_) {
      const std::size_t size = std::max(8 * kHugePage, (bytes + kHugePage - 1) / kHugePage * kHugePage);
      chunks_.reserve(chunks_.size() + 1);
      chunks_.push_back(allocate_large(size));
      free_ = static_cast<char*>(chunks_.back());
      left_ = size;
    }
    T* piece = reinterpret_cast<T*>(free_);
    free_ += bytes;
    left_ -= bytes;
    return piece;
  }

 private:
  std::vector<void*> chunks_;
  char* free_ = nullptr;
  std::size_t left_ = 0;
};

// A block: kBlock consecutive kernels of the work order, and the list of samples its rows of G touch
// (ascending), so that the block scatters into a slice of its own: the sums then do not depend on the
// thread count. Its rows are stored while the stored rows of all blocks stay within the budget, and
// computed again on every pass otherwise (the same numbers: a block's rows depend on the block only).

struct Block {
  std::vector<std::uint32_t> samples;
  std::size_t slice = 0;                  // offset of the block's slice in the scatter buffer
  bool stored = false;                    // the rows below hold its G
  std::vector<std::size_t> row_end;       // row r holds entries [row_end[r - 1], row_end[r])
  const float* g = nullptr;               // per entry: 0.25^q
  const std::uint16_t* narrow = nullptr;  // per entry: index into `samples`, if it has at most 2^16
  const std::uint32_t* wide = nullptr;    // the same otherwise
};

// One block's rows, as a lane computes them: per entry g = 0.25^q and the entry's index among the
// block's samples (set bits of `touched` before the sample's bit).
struct BlockRows {
  std::vector<Support> supports;
  Candidates candidates;
  RowScratch row;                             // per entry: the sample and g
  std::vector<std::size_t> row_end;           // row r holds entries [row_end[r - 1], row_end[r])
  std::vector<std::uint32_t> local;           // per entry: index into `samples`
  std::vector<std::uint32_t> samples;         // the samples the rows touch, ascending
  std::vector<std::uint64_t> touched;         // one bit per sample, cleared after each block
  std::vector<std::uint32_t> touched_before;  // per word of `touched`: set bits in earlier words
};

// Set bits of a word (SWAR: the baseline x86-64 target has no popcount instruction).
std::uint32_t bit_count(std::uint64_t x) {
  x = x - ((x >> 1) & 0x5555555555555555u);
  x = (x & 0x3333333333333333u) + ((x >> 2) & 0x3333333333333333u);
  x = (x + (x >> 4)) & 0x0f0f0f0f0f0f0f0fu;
  return std::uint32_t((x * 0x0101010101010101u) >> 56);
}

// The block's entries [start, stop): sum g_e v[local_e], in four interleaved partial sums.
template <class Local>
double row_dot(const float* g, const Local* local, std::size_t start, std::size_t stop, const double* v) {
  double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
  std::size_t e = start;
  for (; e + 4 <= stop; e += 4) {
    s0 += double(g[e]) * v[local[e]];
    s1 += double(g[e + 1]) * v[local[e + 1]];
    s2 += double(g[e + 2]) * v[local[e + 2]];
    s3 += double(g[e + 3]) * v[local[e + 3]];
  }
  for (; e < stop; ++e) s0 += double(g[e]) * v[local[e]];
  return (s0 + s1) + (s2 + s3);
}

// Computes the rows of kernels [first, last) of the work order into `rows` (the same on every call).
void compute_block(const std::vector<Kernel>& kernels, const std::vector<Index>& order, std::size_t first,
                   std::size_t last, const SampleTree& tree, const Samples& samples, double q_max,
                   BlockRows& rows) {
  RowScratch& row = rows.row;
  row.size = 0;
  rows.row_end.resize(last - first);
  for (std::size_t group = first; group < last; group += kGroup) {
    const std::size_t group_end = std::min(last, group + kGroup);
    rows.supports.clear();
    for (std::size_t i = group; i < group_end; ++i)
      rows.supports.emplace_back(kernels[std::size_t(order[i])], q_max);
    Box box = rows.supports[0].bounds();
    for (const Support& support : rows.supports)
      box = {box.lo.cwiseMin(support.bounds().lo), box.hi.cwiseMax(support.bounds().hi)};
    rows.candidates.find(tree, box);
    for (std::size_t i = group; i < group_end; ++i) {
      support_row(rows.supports[i - group], tree, samples, rows.candidates, q_max, row);
      rows.row_end[i - first] = row.size;
    }
  }
  rows.samples.clear();
  rows.local.resize(row.size);
  if (row.size == 0) return;
  const std::uint32_t* sample_of = row.sample.data();
  std::uint64_t* touched = rows.touched.data();
  std::size_t lo = sample_of[0], hi = sample_of[0];
  for (std::size_t e = 0; e < row.size; ++e) {
    const std::uint32_t s = sample_of[e];
    touched[s / 64] |= std::uint64_t(1) << (s % 64);
    lo = std::min<std::size_t>(lo, s), hi = std::max<std::size_t>(hi, s);
  }
  const std::size_t word_lo = lo / 64, word_hi = hi / 64 + 1;
  rows.touched_before.resize(word_hi - word_lo);
  for (std::size_t w = word_lo; w < word_hi; ++w) {
    rows.touched_before[w - word_lo] = std::uint32_t(rows.samples.size());
    for (std::uint64_t bits = touched[w]; bits != 0; bits &= bits - 1)
      rows.samples.push_back(std::uint32_t(64 * w + std::size_t(__builtin_ctzll(bits))));
  }
  for (std::size_t e = 0; e < row.size; ++e) {
    const std::uint32_t s = sample_of[e];
    const std::uint64_t below = touched[s / 64] & ((std::uint64_t(1) << (s % 64)) - 1);
    rows.local[e] = rows.touched_before[s / 64 - word_lo] + bit_count(below);
  }
  std::fill(touched + word_lo, touched + word_hi, 0);
}

// Stopping rule of the multiplicative update (refine.hpp).
constexpr double kConverged = 1e-6;       // every factor within this of 1
constexpr double kMinImprovement = 5e-3;  // an iteration lowering the RMS by less than this fraction of it

}  // namespace

RefineStats refine_amplitudes(std::vector<Kernel>& kernels, const std::vector<char>& skip,
                              const std::vector<Tet>& tets, double cutoff, int max_iterations,
                              unsigned threads, double outside_weight, std::size_t stored_budget) {
  RefineStats stats;
  threads = std::max(1u, threads);
  Samples samples;
  const SampleTree tree(mesh_samples(kernels, tets, outside_weight), threads, samples);
  const std::size_t sample_count = samples.size();
  stats.samples = sample_count;
  if (sample_count == 0) return stats;
  const double q_max = truncation_level(cutoff);

  // The kernels that take part, along the z-curve of their centres, so that a block's supports stay
  // together.
  std::vector<Index> order;
  order.reserve(kernels.size());
  for (std::size_t k = 0; k < kernels.size(); ++k)
    if (skip.empty() || !skip[k]) order.push_back(Index(k));
  {
    std::vector<Vec3> centers(kernels.size());
    for (std::size_t k = 0; k < kernels.size(); ++k) centers[k] = kernels[k].center;
    sort_along_z_curve(centers, order);
  }
  const std::size_t count = order.size();
  std::vector<Block> blocks((count + kBlock - 1) / kBlock);
  // Per kernel of the work order: its amplitude and sum_s w_s G_ks t_s.
  std::vector<double> amplitude(count, 1.0), numerator(count, 0.0);
  std::vector<double> block_change(blocks.size());
  Array<double> buffer, weighted_sum(sample_count);  // the blocks' slices; w_s C_s

  // Stores a block's rows just computed if the budget allows (in the lane's arena).
  std::atomic<std::size_t> stored_bytes{0};
  std::vector<Arena> arenas(threads);
  auto store = [&](Block& block, const BlockRows& rows, Arena& arena) {
    const std::size_t entries = rows.row.size;
    const bool narrow = block.samples.size() <= 65536;
    const std::size_t bytes = entries * (sizeof(float) + (narrow ? 2 : 4)) + rows.row_end.size() * 8;
    if (stored_bytes.fetch_add(bytes) + bytes > stored_budget) return;
    block.row_end = rows.row_end;
    float* g = arena.take<float>(entries);
    std::copy(rows.row.g.begin(), rows.row.g.begin() + std::ptrdiff_t(entries), g);
    block.g = g;
    if (narrow) {
      std::uint16_t* local = arena.take<std::uint16_t>(entries);
      std::copy(rows.local.begin(), rows.local.end(), local);
      block.narrow = local;
    } else {
      std::uint32_t* local = arena.take<std::uint32_t>(entries);
      std::copy(rows.local.begin(), rows.local.end(), local);
      block.wide = local;
    }
    block.stored = true;
  };
  // With `update`, each kernel's factor from the current w C (`current`, per sample of the block) and
  // its new amplitude; then amp G_k into the block's slice of the buffer. Returns the largest change.
  auto scatter_rows = [&](std::size_t first, const std::vector<std::size_t>& row_end, const float* g,
                          const auto* local, bool update, const std::vector<double>& current, double* slice) {
    double largest_change = 0.0;
    for (std::size_t r = 0, start = 0; r < row_end.size(); start = row_end[r++]) {
      const std::size_t stop = row_end[r];
      if (stop == start) continue;
      double& amp = amplitude[first + r];
      if (update) {
        const double denominator = row_dot(g, local, start, stop, current.data());
        if (denominator > 0.0) {
          const double factor = numerator[first + r] / denominator;
          const double updated = std::min(amp * factor, kMaxAmplitude);
          if (amp > 0.0) largest_change = std::max(largest_change, std::abs(updated / amp - 1.0));
          amp = updated;
        }
      }
      for (std::size_t e = start; e < stop; ++e) slice[local[e]] += amp * double(g[e]);
    }
    return largest_change;
  };

  // A pass over G, block by block, one lane per thread, each taking the next block. The first pass
  // (`first_pass`) finds the blocks' sample lists and the numerators and stores what rows it may; every
  // later pass scatters (scatter_rows).
  auto pass = [&](bool first_pass, bool update) {
    std::atomic<std::size_t> next_block{0};
    parallel_for(
        threads, threads, 1,
        [&](std::size_t lane, std::size_t) {
          BlockRows rows;
          rows.touched.assign((sample_count + 63) / 64, 0);
          std::vector<double> current;
          for (std::size_t b; (b = next_block.fetch_add(1)) < blocks.size();) {
            Block& block = blocks[b];
            const std::size_t first = b * kBlock, last = std::min(count, first + kBlock);
            if (!block.stored) compute_block(kernels, order, first, last, tree, samples, q_max, rows);
            if (first_pass) {
              block.samples = rows.samples;
              const float* g = rows.row.g.data();
              const std::uint32_t* sample_of = rows.row.sample.data();
              for (std::size_t r = 0, start = 0; r < rows.row_end.size(); start = rows.row_end[r++]) {
                double sum = 0.0;
                for (std::size_t e = start; e < rows.row_end[r]; ++e)
                  sum += samples.weight[sample_of[e]] * double(g[e]) * double(samples.target[sample_of[e]]);
                numerator[first + r] = sum;
              }
              store(block, rows, arenas[lane]);
              continue;
            }
            const std::size_t n = block.samples.size();
            if (update) {
              current.resize(n);
              for (std::size_t l = 0; l < n; ++l) current[l] = weighted_sum[block.samples[l]];
            }
            double* slice = buffer.data() + block.slice;
            std::fill(slice, slice + n, 0.0);
            if (!block.stored)
              block_change[b] = scatter_rows(first, rows.row_end, rows.row.g.data(), rows.local.data(),
                                             update, current, slice);
            else if (block.wide)
              block_change[b] =
                  scatter_rows(first, block.row_end, block.g, block.wide, update, current, slice);
            else
              block_change[b] =
                  scatter_rows(first, block.row_end, block.g, block.narrow, update, current, slice);
          }
        },
        nullptr);
  };
  pass(true, false);

  std::size_t buffer_size = 0;
  for (Block& block : blocks) block.slice = buffer_size, buffer_size += block.samples.size();
  buffer.resize(buffer_size);
  // Per sample chunk, the runs of the blocks' sample lists that fall in it, in block order.
  struct Run {
    std::uint32_t block;
    std::uint32_t begin, end;  // into the block's sample list
  };
  const std::size_t chunks = (sample_count + kSampleChunk - 1) / kSampleChunk;
  std::vector<std::vector<Run>> chunk_runs(chunks);
  for (std::size_t b = 0; b < blocks.size(); ++b) {
    const std::vector<std::uint32_t>& list = blocks[b].samples;
    for (std::size_t l = 0; l < list.size();) {
      const std::size_t c = list[l] / kSampleChunk;
      const auto stop = std::lower_bound(list.begin() + std::ptrdiff_t(l), list.end(),
                                         std::uint32_t((c + 1) * kSampleChunk));
      const std::size_t l_end = std::size_t(stop - list.begin());
      chunk_runs[c].push_back({std::uint32_t(b), std::uint32_t(l), std::uint32_t(l_end)});
      l = l_end;
    }
  }
  auto scatter = [&](bool update) { pass(false, update); };

  // Adds the slices up into C per sample (blocks in order), stores w C and returns the volume-weighted
  // RMS of C - t.
  double total_weight = 0.0;
  for (double w : samples.weight) total_weight += w;
  Array<double> sum(sample_count);
  std::vector<double> chunk_squares(chunks);
  auto gather = [&] {
    parallel_for(
        chunks, threads, 1,
        [&](std::size_t begin, std::size_t end) {
          for (std::size_t c = begin; c < end; ++c) {
            const std::size_t first = c * kSampleChunk, last = std::min(sample_count, first + kSampleChunk);
            std::fill(sum.begin() + std::ptrdiff_t(first), sum.begin() + std::ptrdiff_t(last), 0.0);
            for (const Run& run : chunk_runs[c]) {
              const Block& block = blocks[run.block];
              const double* slice = buffer.data() + block.slice;
              for (std::uint32_t l = run.begin; l < run.end; ++l) sum[block.samples[l]] += slice[l];
            }
            double squares = 0.0;
            for (std::size_t s = first; s < last; ++s) {
              const double deviation = sum[s] - double(samples.target[s]);
              squares += samples.weight[s] * deviation * deviation;
              weighted_sum[s] = samples.weight[s] * sum[s];
            }
            chunk_squares[c] = squares;
          }
        },
        nullptr);
    double squares = 0.0;
    for (double s : chunk_squares) squares += s;
    return std::sqrt(squares / total_weight);
  };

  scatter(false);
  stats.rms_before = stats.rms_after = gather();
  while (stats.iterations < max_iterations) {
    const double previous = stats.rms_after;
    scatter(true);
    ++stats.iterations;
    stats.rms_after = gather();
    double largest_change = 0.0;
    for (double change : block_change) largest_change = std::max(largest_change, change);
    if (largest_change < kConverged) break;
    if (previous - stats.rms_after < kMinImprovement * stats.rms_after) break;
  }

  stats.min_amplitude = 1e300;
  stats.max_amplitude = 0.0;
  for (std::size_t i = 0; i < count; ++i) {
    kernels[std::size_t(order[i])].amplitude = amplitude[i];
    stats.min_amplitude = std::min(stats.min_amplitude, amplitude[i]);
    stats.max_amplitude = std::max(stats.max_amplitude, amplitude[i]);
  }
  return stats;
}

RefineStats refine_ensemble(FitResult& result, const std::vector<char>& skip,
                            const RefineSettings& settings) {
  check(settings);
  std::vector<Kernel>& kernels = result.kernels;
  for (Kernel& k : kernels) k.amplitude = 1.0;
  const RefineStats stats =
      refine_amplitudes(kernels, skip, result.tets, settings.cutoff, settings.max_iterations,
                        worker_threads(settings.threads), settings.outside_weight, stored_matrix_budget());
  // Twins take their position's kernel's amplitude; ghost points keep 1 (they have no kernel).
  const std::vector<Index> drawn = drawn_kernels(result);
  for (std::size_t i = 0; i < kernels.size(); ++i)
    if (drawn[i] >= 0) kernels[i].amplitude = kernels[std::size_t(drawn[i])].amplitude;
  result.refined = true;
  // The coefficients depend on the amplitudes: the kernels' terms are computed again.
  if (result.terms != Terms::Plain) store_terms(result, result.terms, worker_threads(settings.threads));
  return stats;
}

}  // namespace egk
