#include "neighbours.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "parallel.hpp"

namespace egk {
namespace {

constexpr std::size_t kLeafSize = 8;

// A k-d tree over the sites, stored implicitly: each node is a range of `order`, split at its middle
// along the widest axis of its box (nth_element), so the children are the two halves.
struct Tree {
  const std::vector<Vec3>& points;
  std::vector<Index> order;
  struct Node {
    std::size_t begin, end;
    int axis;      // -1: a leaf
    double split;  // the middle element's coordinate
  };
  std::vector<Node> nodes;  // nodes[0] is the root; children of n at 2n+1, 2n+2

  Tree(const std::vector<Vec3>& p, const std::vector<Index>& sites) : points(p), order(sites) {
    std::size_t leaves = 1;
    while (leaves * kLeafSize < order.size()) leaves *= 2;
    nodes.resize(2 * leaves - 1);
    build(0, 0, order.size());
  }

  void build(std::size_t node, std::size_t begin, std::size_t end) {
    Node& n = nodes[node];
    n.begin = begin, n.end = end, n.axis = -1, n.split = 0.0;
    if (2 * node + 2 >= nodes.size() || end - begin <= kLeafSize) return;
    Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
    for (std::size_t i = begin; i < end; ++i) {
      lo = lo.cwiseMin(points[order[i]]);
      hi = hi.cwiseMax(points[order[i]]);
    }
    int axis = 0;
    (hi - lo).maxCoeff(&axis);
    const std::size_t middle = begin + (end - begin) / 2;
    std::nth_element(order.begin() + begin, order.begin() + middle, order.begin() + end,
                     [&](Index a, Index b) { return points[a][axis] < points[b][axis]; });
    n.axis = axis;
    n.split = points[order[middle]][axis];
    build(2 * node + 1, begin, middle);
    build(2 * node + 2, middle, end);
  }
};

// The k smallest squared distances seen so far, as a max-heap.
struct Nearest {
  std::vector<double> heap;
  std::size_t k;
  double bound() const { return heap.size() < k ? std::numeric_limits<double>::infinity() : heap.front(); }
  void offer(double d2) {
    if (heap.size() < k) {
      heap.push_back(d2);
      std::push_heap(heap.begin(), heap.end());
    } else if (d2 < heap.front()) {
      std::pop_heap(heap.begin(), heap.end());
      heap.back() = d2;
      std::push_heap(heap.begin(), heap.end());
    }
  }
};

void search(const Tree& tree, std::size_t node, Index self, const Vec3& q, Nearest& nearest) {
  const Tree::Node& n = tree.nodes[node];
  if (n.axis < 0) {
    for (std::size_t i = n.begin; i < n.end; ++i)
      if (tree.order[i] != self) nearest.offer((tree.points[tree.order[i]] - q).squaredNorm());
    return;
  }
  const double gap = q[n.axis] - n.split;
  const std::size_t near_child = gap < 0.0 ? 2 * node + 1 : 2 * node + 2;
  search(tree, near_child, self, q, nearest);
  if (gap * gap < nearest.bound()) search(tree, 4 * node + 3 - near_child, self, q, nearest);
}

}  // namespace

NeighbourDistances neighbour_distances(const std::vector<Vec3>& points, const std::vector<Index>& sites,
                                       int k, unsigned threads) {
  NeighbourDistances result;
  result.nearest.assign(sites.size(), 0.0);
  result.kth.assign(sites.size(), 0.0);
  if (sites.size() < 2) return result;
  const Tree tree(points, sites);
  const std::size_t wanted = std::min(std::size_t(std::max(k, 1)), sites.size() - 1);
  parallel_for(
      sites.size(), threads, 1024,
      [&](std::size_t begin, std::size_t end) {
        Nearest nearest;
        nearest.k = wanted;
        nearest.heap.reserve(wanted);
        for (std::size_t s = begin; s < end; ++s) {
          nearest.heap.clear();
          search(tree, 0, sites[s], points[sites[s]], nearest);
          result.kth[s] = std::sqrt(nearest.heap.front());
          result.nearest[s] = std::sqrt(*std::min_element(nearest.heap.begin(), nearest.heap.end()));
        }
      },
      nullptr);
  return result;
}

}  // namespace egk
