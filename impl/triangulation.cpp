#include "triangulation.hpp"

#include <CGAL/Delaunay_triangulation_3.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Triangulation_vertex_base_with_info_3.h>
#include <tbb/info.h>
#include <tbb/parallel_sort.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cstdint>
#include <numeric>

namespace egk {

UniquePoints find_unique_points(const std::vector<Vec3>& points) {
  const std::size_t n = points.size();
  std::vector<Index> order(n);
  std::iota(order.begin(), order.end(), Index{0});
  auto less = [&](Index i, Index j) {
    const Vec3 &p = points[i], &q = points[j];
    if (p.x() != q.x()) return p.x() < q.x();
    if (p.y() != q.y()) return p.y() < q.y();
    if (p.z() != q.z()) return p.z() < q.z();
    return i < j;
  };
  std::sort(order.begin(), order.end(), less);
  UniquePoints unique;
  unique.representative.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    const Index i = order[k];
    if (k > 0 && points[order[k - 1]] == points[i]) {
      unique.representative[i] = unique.representative[order[k - 1]];
    } else {
      unique.representative[i] = i;  // the smallest index of its run, since ties sort by index
      ++unique.unique_count;
    }
  }
  return unique;
}

namespace {

using Kernel3 = CGAL::Exact_predicates_inexact_constructions_kernel;
using VertexBase = CGAL::Triangulation_vertex_base_with_info_3<Index, Kernel3>;
using CellBase = CGAL::Delaunay_triangulation_cell_base_3<Kernel3>;
using SequentialDelaunay =
    CGAL::Delaunay_triangulation_3<Kernel3, CGAL::Triangulation_data_structure_3<VertexBase, CellBase>>;
using ParallelDelaunay = CGAL::Delaunay_triangulation_3<
    Kernel3, CGAL::Triangulation_data_structure_3<VertexBase, CellBase, CGAL::Parallel_tag>>;
using InputPoints = std::vector<std::pair<Kernel3::Point_3, Index>>;

// Each tetrahedron's vertices sorted: the list is sorted afterwards, once CGAL is done.
template <class Triangulation>
int collect_tetrahedra(const Triangulation& triangulation, std::vector<Tet>& tets) {
  tets.clear();
  if (triangulation.dimension() < 3) return triangulation.dimension();
  tets.reserve(triangulation.number_of_finite_cells());
  for (auto cell = triangulation.finite_cells_begin(); cell != triangulation.finite_cells_end(); ++cell) {
    Tet tet{cell->vertex(0)->info(), cell->vertex(1)->info(), cell->vertex(2)->info(),
            cell->vertex(3)->info()};
    std::sort(tet.begin(), tet.end());
    tets.push_back(tet);
  }
  return 3;
}

// CGAL's parallel insertion (TBB) locks a grid of kLockCells^3 boxes over the bounding box.
constexpr int kLockCells = 50;

CGAL::Bbox_3 bounding_box(const InputPoints& input) {
  CGAL::Bbox_3 box = input.front().first.bbox();
  for (const auto& point : input) box += point.first.bbox();
  return box;
}

// The number of lock cells the points effectively spread over, (sum n_c)^2 / sum n_c^2 (n_c: points in
// cell c): the number of cells if they are equally full, about 1 if one cell holds nearly all.
double effective_lock_cells(const InputPoints& input, const CGAL::Bbox_3& box) {
  std::vector<std::uint32_t> counts(std::size_t(kLockCells) * kLockCells * kLockCells, 0);
  auto cell = [&](double x, int axis) {
    const double extent = box.max(axis) - box.min(axis);
    const int c = extent > 0.0 ? int((x - box.min(axis)) / extent * kLockCells) : 0;
    return std::clamp(c, 0, kLockCells - 1);
  };
  for (const auto& point : input) {
    const Kernel3::Point_3& p = point.first;
    ++counts[(std::size_t(cell(p.z(), 2)) * kLockCells + cell(p.y(), 1)) * kLockCells + cell(p.x(), 0)];
  }
  double sum_of_squares = 0.0;
  for (std::uint32_t n : counts) sum_of_squares += double(n) * double(n);
  const double n = double(input.size());
  return n * n / sum_of_squares;
}

// Where the points crowd into a few lock cells the threads keep colliding: Blunt Fin's grid (boundary layer
// 100x finer than the far field) spreads over 233 effective cells and took 0.75-1.9 s on 2 threads
// against 0.50 s sequential; Combustion (33,590) 0.20 s against 0.31 s, 20 Gaussian blobs of 10 k-1 M
// points (~3,000) and uniform points (> 9,000) also gain.
constexpr double kMinEffectiveLockCells = 1000.0;

bool spread_over_locks(const InputPoints& input, const CGAL::Bbox_3& box) {
  return effective_lock_cells(input, box) >= kMinEffectiveLockCells;
}

int parallel_delaunay(const InputPoints& input, const CGAL::Bbox_3& box, unsigned threads,
                      std::vector<Tet>& tets) {
  int dimension = 0;
  // No more threads than TBB allows (it warns on stderr when asked for more; the result is the same).
  tbb::task_arena arena(std::min(int(std::min(threads, 256u)), tbb::info::default_concurrency()));
  arena.execute([&] {
    ParallelDelaunay::Lock_data_structure locks(box, kLockCells);
    const ParallelDelaunay triangulation(input.begin(), input.end(), &locks);
    dimension = collect_tetrahedra(triangulation, tets);
    tbb::parallel_sort(tets.begin(), tets.end());
  });
  return dimension;
}

InputPoints representative_points(const std::vector<Vec3>& points, const UniquePoints& unique) {
  InputPoints input;
  input.reserve(unique.unique_count);
  for (std::size_t i = 0; i < points.size(); ++i)
    if (unique.representative[i] == static_cast<Index>(i))
      input.emplace_back(Kernel3::Point_3(points[i].x(), points[i].y(), points[i].z()), Index(i));
  return input;
}

}  // namespace

bool parallel_delaunay_pays(const std::vector<Vec3>& points, const UniquePoints& unique) {
  const InputPoints input = representative_points(points, unique);
  return !input.empty() && spread_over_locks(input, bounding_box(input));
}

int delaunay_tetrahedra(const std::vector<Vec3>& points, const UniquePoints& unique, std::vector<Tet>& tets,
                        unsigned threads) {
  const InputPoints input = representative_points(points, unique);
  if (input.empty()) {
    tets.clear();
    return -1;
  }
  // The Delaunay triangulation is unique (CGAL's symbolic perturbation settles cospherical points
  // independently of the insertion order), so with each tetrahedron sorted and the list sorted the result
  // does not depend on how, or on how many threads, CGAL built it.
  if (threads > 1) {
    const CGAL::Bbox_3 box = bounding_box(input);
    if (spread_over_locks(input, box)) return parallel_delaunay(input, box, threads, tets);
  }
  const SequentialDelaunay triangulation(input.begin(), input.end());  // spatially sorted insertion
  const int dimension = collect_tetrahedra(triangulation, tets);
  std::sort(tets.begin(), tets.end());
  return dimension;
}

std::vector<Tet> structured_tetrahedra(std::size_t nx, std::size_t ny, std::size_t nz) {
  std::vector<Tet> tets;
  if (nx < 2 || ny < 2 || nz < 2) return tets;
  tets.reserve((nx - 1) * (ny - 1) * (nz - 1) * 5);
  // Corner c = di + 2 dj + 4 dk of a cell. Even cells use the central tet {000,110,101,011}, odd cells
  // the complementary one {100,010,001,111}; the other 4 tets cut off the remaining corners.
  static const int even[5][4] = {{0, 3, 5, 6}, {1, 0, 3, 5}, {2, 0, 3, 6}, {4, 0, 5, 6}, {7, 3, 5, 6}};
  static const int odd[5][4] = {{1, 2, 4, 7}, {0, 1, 2, 4}, {3, 1, 2, 7}, {5, 1, 4, 7}, {6, 2, 4, 7}};
  for (std::size_t k = 0; k + 1 < nz; ++k)
    for (std::size_t j = 0; j + 1 < ny; ++j)
      for (std::size_t i = 0; i + 1 < nx; ++i) {
        Index corner[8];
        for (int c = 0; c < 8; ++c)
          corner[c] = Index((i + (c & 1)) + nx * ((j + ((c >> 1) & 1)) + ny * (k + ((c >> 2) & 1))));
        const auto& split = ((i + j + k) % 2 == 0) ? even : odd;
        for (const auto& t : split) tets.push_back({corner[t[0]], corner[t[1]], corner[t[2]], corner[t[3]]});
      }
  return tets;
}

void map_to_representatives(const UniquePoints& unique, std::vector<Tet>& tets) {
  for (Tet& t : tets)
    for (Index& v : t) v = unique.representative[v];
}

}  // namespace egk
