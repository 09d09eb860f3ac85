// Shared by the reader plugins (header-only, public API only): volume cells as tetrahedra, fields given on
// cells turned into point values, and points shared between the pieces or zones of one file kept once.
// Corner order is VTK's for every shape (CGNS and Exodus II use the same corner order for these shapes);
// higher-order cells (quadratic, Lagrange) list their corners first, so they are split by those.
#pragma once
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <vector>

namespace egk_cells {

enum class Shape { kTetra, kPyramid, kWedge, kHexahedron, kVoxel };

using Split = std::vector<std::array<int, 4>>;

// Tetrahedra of each shape, in its corner indices. Hexahedra and voxels: the 5-tetrahedron split of the
// structured grids (one central tetrahedron), which conforms between neighbours of a structured grid but
// not necessarily across the faces of an arbitrary unstructured mesh; wedges: 3; pyramids: 2.
// Voxel corner c = di + 2 dj + 4 dk (the structured split's order); hexahedra go round each face.
inline const Split& split_of(Shape shape) {
  static const Split tetra = {{0, 1, 2, 3}};
  static const Split voxel = {{0, 3, 5, 6}, {1, 0, 3, 5}, {2, 0, 3, 6}, {4, 0, 5, 6}, {7, 3, 5, 6}};
  static const Split hexahedron = {{0, 2, 5, 7}, {1, 0, 2, 5}, {3, 0, 2, 7}, {4, 0, 5, 7}, {6, 2, 5, 7}};
  static const Split wedge = {{0, 1, 2, 3}, {1, 2, 3, 4}, {2, 3, 4, 5}};
  static const Split pyramid = {{0, 1, 2, 4}, {0, 2, 3, 4}};
  switch (shape) {
    case Shape::kTetra:
      return tetra;
    case Shape::kPyramid:
      return pyramid;
    case Shape::kWedge:
      return wedge;
    case Shape::kHexahedron:
      return hexahedron;
    case Shape::kVoxel:
      break;
  }
  return voxel;
}

inline std::size_t corner_count(Shape shape) {
  switch (shape) {
    case Shape::kTetra:
      return 4;
    case Shape::kPyramid:
      return 5;
    case Shape::kWedge:
      return 6;
    default:
      return 8;
  }
}

// VTK's volume cell types (legacy and XML files number them alike): the shape whose corners the cell lists
// first, and its node count for the quadratic cells; nodes 0: the reader's rule, for linear cells (their
// corners) and Lagrange cells (`lagrange`: at least their corners, more with the order). Other types
// (false) have no volume: their points only.
struct VtkCell {
  Shape shape = Shape::kTetra;
  std::size_t nodes = 0;
  bool lagrange = false;
};

inline bool vtk_volume_cell(long long type, VtkCell& cell) {
  struct Entry {
    long long type;
    VtkCell cell;
  };
  static const Entry kCells[] = {
      {10, {Shape::kTetra, 0, false}},       {11, {Shape::kVoxel, 0, false}},
      {12, {Shape::kHexahedron, 0, false}},  {13, {Shape::kWedge, 0, false}},
      {14, {Shape::kPyramid, 0, false}},     {24, {Shape::kTetra, 10, false}},       // quadratic tetra
      {25, {Shape::kHexahedron, 20, false}}, {26, {Shape::kWedge, 15, false}},       // quadratic hex, wedge
      {27, {Shape::kPyramid, 13, false}},    {29, {Shape::kHexahedron, 27, false}},  // pyramid, triquadratic
      {32, {Shape::kWedge, 18, false}},      {33, {Shape::kHexahedron, 24, false}},  // biquadratic
      {71, {Shape::kTetra, 0, true}},        {72, {Shape::kHexahedron, 0, true}},    // Lagrange
      {73, {Shape::kWedge, 0, true}},        {74, {Shape::kPyramid, 0, true}}};
  for (const Entry& entry : kCells)
    if (entry.type == type) return cell = entry.cell, true;
  return false;
}

// Appends the tetrahedra of one cell whose corners are the point indices corners[0 .. corner_count).
inline void append_tetrahedra(Shape shape, const int64_t* corners, std::vector<int64_t>& tets) {
  for (const auto& tet : split_of(shape))
    for (int v : tet) tets.push_back(corners[v]);
}

// The tetrahedra of an nx × ny × nz structured block whose point (i, j, k) is index first + i + nx (j + ny
// k): the same split as egk_context_set_structured (even cells (i + j + k even) one central tetrahedron, odd
// cells the complementary one), so that a block read this way meshes exactly as a structured grid. parity 1
// swaps the two (a block whose first point is odd in the whole grid, so that blocks' faces match).
inline void append_structured_block(std::size_t nx, std::size_t ny, std::size_t nz, int64_t first,
                                    std::vector<int64_t>& tets, int parity = 0) {
  static const int even[5][4] = {{0, 3, 5, 6}, {1, 0, 3, 5}, {2, 0, 3, 6}, {4, 0, 5, 6}, {7, 3, 5, 6}};
  static const int odd[5][4] = {{1, 2, 4, 7}, {0, 1, 2, 4}, {3, 1, 2, 7}, {5, 1, 4, 7}, {6, 2, 4, 7}};
  if (nx < 2 || ny < 2 || nz < 2) return;
  for (std::size_t k = 0; k + 1 < nz; ++k)
    for (std::size_t j = 0; j + 1 < ny; ++j)
      for (std::size_t i = 0; i + 1 < nx; ++i) {
        int64_t corner[8];
        for (int c = 0; c < 8; ++c)
          corner[c] =
              first + int64_t((i + (c & 1)) + nx * ((j + ((c >> 1) & 1)) + ny * (k + ((c >> 2) & 1))));
        const auto& split = ((i + j + k + std::size_t(parity)) % 2 == 0) ? even : odd;
        for (const auto& t : split)
          for (int v : t) tets.push_back(corner[v]);
      }
}

// |volume| of the tetrahedron a, b, c, d (xyz interleaved points).
inline double tetrahedron_volume(const double* points, const int64_t* tet) {
  const double* a = points + 3 * tet[0];
  double e[3][3];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) e[r][c] = points[3 * tet[r + 1] + c] - a[c];
  const double det = e[0][0] * (e[1][1] * e[2][2] - e[1][2] * e[2][1]) -
                     e[0][1] * (e[1][0] * e[2][2] - e[1][2] * e[2][0]) +
                     e[0][2] * (e[1][0] * e[2][1] - e[1][1] * e[2][0]);
  return std::fabs(det) / 6.0;
}

// Cells as a reader collects them for a cell field: cell c has the corners
// corners[offsets[c] .. offsets[c + 1]) (checked point indices) and the tetrahedra
// tets[4 tet_offsets[c] .. 4 tet_offsets[c + 1]) (its split; none for a cell without volume cells).
struct CellList {
  std::vector<std::size_t> offsets{0};
  std::vector<int64_t> corners;
  std::vector<std::size_t> tet_offsets{0};
  std::size_t size() const { return offsets.size() - 1; }
  // Adds one cell: its corners, and (after the reader appended them to tets) its tetrahedra.
  void add(const int64_t* cell_corners, std::size_t count, std::size_t tets_after) {
    corners.insert(corners.end(), cell_corners, cell_corners + count);
    offsets.push_back(corners.size());
    tet_offsets.push_back(tets_after / 4);
  }
};

// A field on cells as values at the points: each point gets the volume-weighted mean of the values of the
// cells it is a corner of (volume = the sum of the cell's tetrahedra); where all of a point's cells have
// no volume, their plain mean. Throws std::runtime_error naming a point that no cell has as a corner (no
// cell value can reach it).
inline std::vector<double> average_to_points(std::size_t point_count, const double* points,
                                             const CellList& cells, const std::vector<int64_t>& tets,
                                             const std::vector<double>& cell_values) {
  std::vector<double> weighted(point_count, 0.0), weight(point_count, 0.0), plain(point_count, 0.0);
  std::vector<std::uint32_t> touching(point_count, 0);
  for (std::size_t c = 0; c < cells.size(); ++c) {
    double volume = 0.0;
    for (std::size_t t = cells.tet_offsets[c]; t < cells.tet_offsets[c + 1]; ++t)
      volume += tetrahedron_volume(points, tets.data() + 4 * t);
    for (std::size_t k = cells.offsets[c]; k < cells.offsets[c + 1]; ++k) {
      const std::size_t p = std::size_t(cells.corners[k]);
      weighted[p] += volume * cell_values[c];
      weight[p] += volume;
      plain[p] += cell_values[c];
      ++touching[p];
    }
  }
  std::vector<double> values(point_count);
  for (std::size_t p = 0; p < point_count; ++p) {
    if (touching[p] == 0)
      throw std::runtime_error("point " + std::to_string(p) +
                               " is a corner of no cell, so the cell field gives it no value "
                               "(cell_data centers makes one point per cell instead)");
    values[p] = weight[p] > 0.0 ? weighted[p] / weight[p] : plain[p] / touching[p];
  }
  return values;
}

// Points that no cell lists dropped, for a field on cells (average_to_points could give them no value):
// points (xyz interleaved) compacted in order, the cells' corners and the tetrahedra (which use cell
// corners only) renumbered. Returns how many points were dropped.
inline std::size_t drop_points_in_no_cell(std::vector<double>& points, CellList& cells,
                                          std::vector<int64_t>& tets) {
  const std::size_t count = points.size() / 3;
  std::vector<int64_t> remap(count, -1);
  for (int64_t corner : cells.corners) remap[std::size_t(corner)] = 0;
  std::size_t kept = 0;
  for (std::size_t p = 0; p < count; ++p) {
    if (remap[p] < 0) continue;
    for (int a = 0; a < 3; ++a) points[3 * kept + a] = points[3 * p + a];
    remap[p] = int64_t(kept++);
  }
  if (kept == count) return 0;
  points.resize(3 * kept);
  for (int64_t& corner : cells.corners) corner = remap[std::size_t(corner)];
  for (int64_t& v : tets) v = remap[std::size_t(v)];
  return count - kept;
}

// One point per cell at the mean of its corners (xyz interleaved, appended to centers).
inline void cell_centers(const double* points, const CellList& cells, std::vector<double>& centers) {
  centers.reserve(3 * cells.size());
  for (std::size_t c = 0; c < cells.size(); ++c) {
    double sum[3] = {0.0, 0.0, 0.0};
    const std::size_t count = cells.offsets[c + 1] - cells.offsets[c];
    for (std::size_t k = cells.offsets[c]; k < cells.offsets[c + 1]; ++k)
      for (int a = 0; a < 3; ++a) sum[a] += points[3 * cells.corners[k] + a];
    for (int a = 0; a < 3; ++a) centers.push_back(sum[a] / double(count));
  }
}

namespace detail {

// A point's coordinates as bits, -0 folded into +0: equal keys are the same point bit for bit.
struct PointKey {
  std::uint64_t bits[3];
  bool operator==(const PointKey& o) const {
    return bits[0] == o.bits[0] && bits[1] == o.bits[1] && bits[2] == o.bits[2];
  }
};
struct PointKeyHash {
  std::size_t operator()(const PointKey& k) const {
    std::uint64_t h = 1469598103934665603ull;
    for (std::uint64_t b : k.bits) h = (h ^ b) * 1099511628211ull, h ^= h >> 29;
    return std::size_t(h);
  }
};
inline PointKey point_key(const double* xyz) {
  PointKey key;
  for (int a = 0; a < 3; ++a) {
    const double v = xyz[a] == 0.0 ? 0.0 : xyz[a];
    std::memcpy(&key.bits[a], &v, sizeof v);
  }
  return key;
}

}  // namespace detail

// Points that a later piece (block, zone) shares with an earlier one, the same coordinates bit for bit,
// kept once as the earlier piece's point (the first such if the earlier pieces hold several). Points of
// one piece are never merged with each other: a piece may have coincident points of its own (a grid's
// collapsed edge), which its cells tell apart. piece_first[b] = the index of piece b's first point
// (ascending, piece_first[0] = 0). points (xyz interleaved) is compacted in order; remap[old] = new index.
inline void merge_points_shared_between_pieces(std::vector<double>& points,
                                               const std::vector<std::size_t>& piece_first,
                                               std::vector<int64_t>& remap) {
  const std::size_t count = points.size() / 3;
  std::unordered_map<detail::PointKey, int64_t, detail::PointKeyHash> earlier;
  earlier.reserve(count);
  remap.assign(count, 0);
  std::size_t kept = 0;
  for (std::size_t b = 0; b < piece_first.size(); ++b) {
    const std::size_t begin = piece_first[b], end = b + 1 < piece_first.size() ? piece_first[b + 1] : count;
    for (std::size_t p = begin; p < end; ++p) {  // looked up among the earlier pieces only
      const auto found = b == 0 ? earlier.end() : earlier.find(detail::point_key(points.data() + 3 * p));
      if (found != earlier.end()) {
        remap[p] = found->second;
        continue;
      }
      for (int a = 0; a < 3; ++a) points[3 * kept + a] = points[3 * p + a];
      remap[p] = int64_t(kept++);
    }
    for (std::size_t p = begin; p < end; ++p)  // then this piece's points join them (the first one wins)
      earlier.emplace(detail::point_key(points.data() + 3 * std::size_t(remap[p])), remap[p]);
  }
  points.resize(3 * kept);
}

}  // namespace egk_cells
