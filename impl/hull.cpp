#include "hull.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include "errors.hpp"
#include "parallel.hpp"

namespace egk {
namespace {
constexpr double kNeedle = 1e-6;  // |(b - a) x (c - a)| / longest edge^2 below which a facet is a needle
}  // namespace

std::vector<BoundaryFace> boundary_faces(const std::vector<Tet>& tets) {
  // Every face of every tetrahedron, sorted by its sorted vertices packed into 16 bytes (32-bit vertex
  // numbers: half the bytes to sort of the faces as BoundaryFace); a face that occurs once is a
  // boundary face.
  struct Packed {
    std::uint64_t first_two;  // vertices[0] << 32 | vertices[1]
    std::uint32_t third, opposite;
  };
  Index largest = 0;
  for (const Tet& t : tets) largest = std::max(largest, *std::max_element(t.begin(), t.end()));
  if (largest >= Index(std::numeric_limits<std::uint32_t>::max()))
    throw Error(ErrorCode::OutOfRange, "boundary faces: a vertex number of 2^32 or more");
  std::vector<Packed> faces;
  faces.reserve(4 * tets.size());
  for (const Tet& t : tets)
    for (int skip = 0; skip < 4; ++skip) {
      std::array<std::uint32_t, 3> v;
      int m = 0;
      for (int j = 0; j < 4; ++j)
        if (j != skip) v[m++] = std::uint32_t(t[j]);
      std::sort(v.begin(), v.end());
      faces.push_back({std::uint64_t(v[0]) << 32 | v[1], v[2], std::uint32_t(t[skip])});
    }
  std::sort(faces.begin(), faces.end(), [](const Packed& a, const Packed& b) {
    return a.first_two < b.first_two || (a.first_two == b.first_two && a.third < b.third);
  });
  auto same = [](const Packed& a, const Packed& b) {
    return a.first_two == b.first_two && a.third == b.third;
  };
  std::vector<BoundaryFace> boundary;
  for (std::size_t i = 0; i < faces.size();) {
    std::size_t j = i + 1;
    while (j < faces.size() && same(faces[j], faces[i])) ++j;
    const Index v0 = Index(faces[i].first_two >> 32), v1 = Index(faces[i].first_two & 0xffffffffu),
                v2 = Index(faces[i].third);
    if (j == i + 1 && v0 != v1 && v1 != v2) boundary.push_back({{v0, v1, v2}, Index(faces[i].opposite)});
    i = j;
  }
  return boundary;
}

std::vector<HullFacet> boundary_facets(const std::vector<Vec3>& points, const std::vector<Tet>& tets,
                                       const std::vector<BoundaryFace>& faces) {
  std::vector<HullFacet> facets;
  // A point inside the hull: the centroid of the tetrahedra's vertices. Outward is away from it, also for
  // the facets of flat tetrahedra (coplanar points on the hull), whose fourth vertex lies in their plane.
  Vec3 inner = Vec3::Zero();
  for (const Tet& t : tets)
    for (Index v : t) inner += points[v];
  inner /= double(4 * std::max<std::size_t>(tets.size(), 1));
  for (const BoundaryFace& face : faces) {
    const Vec3 &a = points[face.vertices[0]], &b = points[face.vertices[1]], &c = points[face.vertices[2]];
    Vec3 normal = (b - a).cross(c - a);
    const double length = normal.norm();
    // A needle (nearly collinear vertices, as along the edge of a rounded lattice) has a plane that
    // rounding can turn about its line, into the hull; its neighbours bound the hull there.
    const double longest = std::max({(b - a).squaredNorm(), (c - a).squaredNorm(), (c - b).squaredNorm()});
    if (!(length > kNeedle * longest) || !std::isfinite(length)) continue;
    normal /= length;
    if (normal.dot(inner - a) > 0.0) normal = -normal;
    facets.push_back(
        {normal, normal.dot(a), a.cwiseMin(b).cwiseMin(c), a.cwiseMax(b).cwiseMax(c), {a, b, c}});
  }
  return facets;
}

namespace {

constexpr int kMaxGridCells = 64;  // per axis
constexpr int kFlattenPasses = 4;
// No semi-axis shorter than this fraction of the longest: flattening against several facets (at a hull
// edge or corner) can otherwise leave an ellipsoid of no thickness, whose quadric has no inverse.
// Nor shorter than kThinnest^2 of the longest before flattening.
constexpr double kThinnest = 0.05;

// A uniform grid over a box; each cell lists the facets whose plane passes through it inside the facet's
// bounding box (compressed rows).
struct FacetGrid {
  Vec3 lo = Vec3::Zero();
  double cell = 1.0;
  int n[3] = {1, 1, 1};
  std::vector<std::size_t> start;
  std::vector<std::uint32_t> facets;

  int clamp_cell(double x, int axis) const {
    const double c = std::floor((x - lo[axis]) / cell);
    return int(std::min<double>(std::max(c, 0.0), n[axis] - 1));
  }
  std::size_t at(int i, int j, int k) const { return (std::size_t(k) * n[1] + j) * n[0] + i; }
};

FacetGrid build_grid(const std::vector<HullFacet>& facets, const Vec3& lo, const Vec3& hi, double cell) {
  FacetGrid grid;
  grid.lo = lo;
  const double longest = (hi - lo).maxCoeff();
  grid.cell = std::max(cell, longest / kMaxGridCells);
  if (!(grid.cell > 0.0)) grid.cell = 1.0;
  for (int a = 0; a < 3; ++a)
    grid.n[a] = std::clamp(int(std::ceil((hi[a] - lo[a]) / grid.cell)), 1, kMaxGridCells);
  const double half_diagonal = 0.5 * std::sqrt(3.0) * grid.cell;
  std::vector<std::pair<std::size_t, std::uint32_t>> entries;
  for (std::size_t f = 0; f < facets.size(); ++f) {
    const HullFacet& facet = facets[f];
    int from[3], to[3];
    for (int a = 0; a < 3; ++a)
      from[a] = grid.clamp_cell(facet.lo[a], a), to[a] = grid.clamp_cell(facet.hi[a], a);
    for (int k = from[2]; k <= to[2]; ++k)
      for (int j = from[1]; j <= to[1]; ++j)
        for (int i = from[0]; i <= to[0]; ++i) {
          const Vec3 centre = lo + grid.cell * Vec3(i + 0.5, j + 0.5, k + 0.5);
          if (std::abs(facet.normal.dot(centre) - facet.offset) <= half_diagonal)
            entries.emplace_back(grid.at(i, j, k), std::uint32_t(f));
        }
  }
  std::sort(entries.begin(), entries.end());
  grid.start.assign(std::size_t(grid.n[0]) * grid.n[1] * grid.n[2] + 1, 0);
  for (const auto& e : entries) ++grid.start[e.first + 1];
  for (std::size_t c = 1; c < grid.start.size(); ++c) grid.start[c] += grid.start[c - 1];
  grid.facets.reserve(entries.size());
  for (const auto& e : entries) grid.facets.push_back(e.second);
  return grid;
}

// True if the triangle meets the box centre +- half: no separating axis among the box's 3 face normals,
// the triangle's normal and the 9 cross products of box and triangle edges (the separating axis theorem).
bool triangle_meets_box(const HullFacet& facet, const Vec3& centre, const Vec3& half) {
  const Vec3 v[3] = {facet.corner[0] - centre, facet.corner[1] - centre, facet.corner[2] - centre};
  auto separated = [&](const Vec3& axis) {
    const double p0 = axis.dot(v[0]), p1 = axis.dot(v[1]), p2 = axis.dot(v[2]);
    const double radius = half.dot(axis.cwiseAbs());
    return std::min({p0, p1, p2}) > radius || std::max({p0, p1, p2}) < -radius;
  };
  for (int a = 0; a < 3; ++a)
    if (separated(Vec3::Unit(a))) return false;
  if (separated(facet.normal)) return false;
  for (int e = 0; e < 3; ++e) {
    const Vec3 edge = v[(e + 1) % 3] - v[e];
    for (int a = 0; a < 3; ++a)
      if (separated(Vec3::Unit(a).cross(edge))) return false;
  }
  return true;
}

// M = R diag(a^2) R^T, the ellipsoid's matrix: its support (half-width) along a unit n is sqrt(n^T M n).
Mat3 shape_matrix(const Kernel& k) {
  return k.rotation * k.axes.cwiseAbs2().asDiagonal() * k.rotation.transpose();
}

// The kernel of shape M: semi-axes descending, det R = +1.
void set_shape(Kernel& k, const Mat3& shape) {
  const double longest_before = k.axes.maxCoeff();
  Eigen::SelfAdjointEigenSolver<Mat3> solver(shape);
  const Vec3 lambda = solver.eigenvalues();  // ascending
  Mat3 rotation;
  for (int j = 0; j < 3; ++j) {
    rotation.col(j) = solver.eigenvectors().col(2 - j);
    k.axes[j] = std::sqrt(std::max(lambda[2 - j], 0.0));
  }
  if (rotation.determinant() < 0.0) rotation.col(2) = -rotation.col(2);
  k.rotation = rotation;
  // Too thin an ellipsoid is shrunk to kThinnest's ratio as a whole (within the same support, so no
  // farther out); only one thinner than kThinnest^2 of its length before is thickened to that, and may
  // then reach past the margin.
  const double thinnest = std::max(k.axes[2], kThinnest * kThinnest * longest_before);
  k.axes = k.axes.cwiseMax(thinnest).cwiseMin(thinnest / kThinnest).cwiseMin(longest_before);
}

// Flattens one kernel against the facets listed in the grid cells its box overlaps; true if it changed.
bool flatten_one(Kernel& kernel, const Vec3& centre, double margin, const std::vector<HullFacet>& facets,
                 const FacetGrid& grid, std::vector<std::uint32_t>& candidates) {
  Mat3 shape = shape_matrix(kernel);
  const Vec3 half = shape.diagonal().cwiseSqrt();
  int from[3], to[3];
  for (int a = 0; a < 3; ++a)
    from[a] = grid.clamp_cell(centre[a] - half[a], a), to[a] = grid.clamp_cell(centre[a] + half[a], a);
  candidates.clear();
  for (int k = from[2]; k <= to[2]; ++k)
    for (int j = from[1]; j <= to[1]; ++j)
      for (int i = from[0]; i <= to[0]; ++i) {
        const std::size_t cell = grid.at(i, j, k);
        candidates.insert(candidates.end(), grid.facets.begin() + std::ptrdiff_t(grid.start[cell]),
                          grid.facets.begin() + std::ptrdiff_t(grid.start[cell + 1]));
      }
  std::sort(candidates.begin(), candidates.end());
  candidates.erase(std::unique(candidates.begin(), candidates.end()), candidates.end());
  candidates.erase(
      std::remove_if(candidates.begin(), candidates.end(),
                     [&](std::uint32_t f) { return !triangle_meets_box(facets[f], centre, half); }),
      candidates.end());
  bool changed = false;
  // Scaling by t along n scales the support along n by t (n^T M n by t^2); it keeps the supports along
  // the directions normal to n but may grow others a little, so facets met earlier are checked again.
  for (int pass = 0; pass < kFlattenPasses; ++pass) {
    bool again = false;
    for (std::uint32_t f : candidates) {
      const Vec3& n = facets[f].normal;
      const double inside = facets[f].offset - n.dot(centre);  // >= 0 for a point of the hull
      const double reach = std::sqrt(std::max(n.dot(shape * n), 0.0));
      if (!(inside > -margin) || !(reach > (inside + margin) * (1.0 + 1e-9))) continue;
      const double t = std::max(inside + margin, 1e-3 * reach) / reach;
      const Mat3 scale = Mat3::Identity() + (t - 1.0) * n * n.transpose();
      shape = scale * shape * scale;
      changed = again = true;
    }
    if (!again) break;
  }
  if (changed) set_shape(kernel, shape);
  return changed;
}

}  // namespace

std::size_t flatten_against_hull(std::vector<Kernel>& kernels, const std::vector<Index>& which,
                                 const std::vector<Vec3>& points, const std::vector<HullFacet>& facets,
                                 const std::vector<double>& margin, unsigned threads) {
  if (facets.empty() || which.empty()) return 0;
  // The grid covers every facet and every kernel's box (with ghost points the hull reaches beyond the
  // fitted points); its cells are the median kernel's size, so that one large kernel (an outlier's)
  // does not collapse it to a single cell.
  Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  std::vector<double> longest_axes;
  longest_axes.reserve(which.size());
  for (Index i : which) {
    const double longest = kernels[i].axes.maxCoeff();
    lo = lo.cwiseMin(points[i] - Vec3::Constant(longest));
    hi = hi.cwiseMax(points[i] + Vec3::Constant(longest));
    longest_axes.push_back(longest);
  }
  for (const HullFacet& facet : facets) lo = lo.cwiseMin(facet.lo), hi = hi.cwiseMax(facet.hi);
  std::nth_element(longest_axes.begin(), longest_axes.begin() + longest_axes.size() / 2, longest_axes.end());
  const FacetGrid grid = build_grid(facets, lo, hi, longest_axes[longest_axes.size() / 2]);
  std::vector<char> flattened(which.size(), 0);
  parallel_for(
      which.size(), threads, 256,
      [&](std::size_t begin, std::size_t end) {
        std::vector<std::uint32_t> candidates;
        for (std::size_t w = begin; w < end; ++w) {
          const Index i = which[w];
          if (kernels[i].flags & kFlagDegenerate) continue;  // the documented fallback sphere stays one
          flattened[w] = flatten_one(kernels[i], points[i], margin[i], facets, grid, candidates);
          if (flattened[w]) kernels[i].flags |= kFlagFlattened;
        }
      },
      nullptr);
  return std::size_t(std::count(flattened.begin(), flattened.end(), 1));
}

}  // namespace egk
