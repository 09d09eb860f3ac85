#include "ray_domain.hpp"

#include "errors.hpp"
#include "large_array.hpp"
#include "parallel.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <thread>

namespace egk {
namespace {

__extension__ typedef __int128 Wide;  // edge functions of 2^-20 pixel coordinates up to 2^50: exact

constexpr double kFixed = 1048576.0;        // 2^20 fixed-point steps per pixel
constexpr double kFarthest = 1073741824.0;  // 2^30 pixels from the image centre at most
constexpr std::int64_t kHalf = 1 << 19;     // half a pixel in fixed point

// Rows dealt to the workers in stripes of 4, as the renderer's (each pixel belongs to one worker).
bool owns_row(int row, unsigned worker, unsigned workers) {
  return unsigned(row / 4) % workers == worker;
}

struct Face {
  std::int64_t x[3], y[3];  // the vertices in fixed point
  bool positive;            // screen orientation (counter-clockwise with rows growing down)
  bool enter;               // faces the camera: the ray enters the mesh here
  bool tie[3];              // edge k (vertex k to k + 1): does a centre on it count (before orientation)?
  int column_lo, column_hi, row_lo, row_hi;
  Vec3 normal;  // view-space plane normal . q = offset
  double offset, z_lo, z_hi;
};

struct Crossing {
  double z;
  int enter;  // 1 entry, 0 exit
};

}  // namespace

namespace {

// The tetrahedra's faces, outward, in buckets by their smallest index (a counting sort: two passes over
// the tetrahedra), each as the other two indices sorted (its key) and its sign: +1 where its outward
// order is a rotation of the sorted one. Then each bucket sorted by key. Each copy of a face counts +1 or
// -1; a face is on the boundary as often as that sum says, with its sign: once for a face of one
// tetrahedron, never for one shared by two tetrahedra on its two sides, twice where a fold puts two on
// the same side (the winding number of the faces then counts the tetrahedra over a point, so the inside
// is their union). I holds an index (32 bits where the points allow: the keys are the largest array).
template <class I>
void boundary_faces(const std::vector<Vec3>& points, const std::vector<Tet>& tets, Boundary& boundary) {
  const Index n = Index(points.size());
  static const int kLocal[4][3] = {{1, 2, 3}, {0, 3, 2}, {0, 1, 3}, {0, 2, 1}};  // outward for det > 0
  // Each tetrahedron's orientation, found once (both passes must see the same faces): +1 or -1, 0 for
  // one that is flat or has an index out of range.
  std::vector<signed char> orientation(tets.size(), 0);
  for (std::size_t k = 0; k < tets.size(); ++k) {
    const Tet& t = tets[k];
    if (std::any_of(t.begin(), t.end(), [n](Index i) { return i < 0 || i >= n; })) continue;
    const Vec3 e1 = points[t[1]] - points[t[0]], e2 = points[t[2]] - points[t[0]],
               e3 = points[t[3]] - points[t[0]];
    const double det = e1.dot(e2.cross(e3));
    if (!(std::abs(det) > 1e-12 * e1.norm() * e2.norm() * e3.norm())) continue;  // flat: no volume
    orientation[k] = det > 0.0 ? 1 : -1;
  }
  // Visits the faces of the tetrahedra with volume: visit(lo, mid, hi, sign).
  const auto for_each_face = [&](auto&& visit) {
    for (std::size_t k = 0; k < tets.size(); ++k) {
      if (orientation[k] == 0) continue;
      const Tet& t = tets[k];
      for (const auto& local : kLocal) {
        Index v[3] = {t[local[0]], t[local[1]], t[local[2]]};
        if (orientation[k] < 0) std::swap(v[1], v[2]);
        if (v[0] == v[1] || v[1] == v[2] || v[0] == v[2]) continue;
        const Index lo = std::min({v[0], v[1], v[2]}), hi = std::max({v[0], v[1], v[2]});
        const int sign = (v[0] < v[1]) + (v[1] < v[2]) + (v[2] < v[0]) == 2 ? 1 : -1;
        visit(lo, v[0] + v[1] + v[2] - lo - hi, hi, sign);
      }
    }
  };
  struct Keyed {
    I mid, hi;
    int sign;
  };
  std::vector<std::size_t> start(std::size_t(n) + 1, 0);
  for_each_face([&](Index lo, Index, Index, int) { ++start[std::size_t(lo) + 1]; });
  for (std::size_t i = 0; i < std::size_t(n); ++i) start[i + 1] += start[i];
  LargeArray<Keyed> keyed(start.back());
  {
    std::vector<std::size_t> cursor(start.begin(), start.end() - 1);
    for_each_face([&](Index lo, Index mid, Index hi, int sign) {
      keyed[cursor[std::size_t(lo)]++] = {I(mid), I(hi), sign};
    });
  }
  for (std::size_t b = 0; b < std::size_t(n); ++b) {
    const auto first = keyed.begin() + std::ptrdiff_t(start[b]);
    const auto last = keyed.begin() + std::ptrdiff_t(start[b + 1]);
    // The order among equal keys does not matter: only their sum does.
    std::sort(first, last,
              [](const Keyed& x, const Keyed& y) { return x.mid != y.mid ? x.mid < y.mid : x.hi < y.hi; });
    for (auto i = first; i != last;) {
      auto j = i;
      int net = 0;
      for (; j != last && j->mid == i->mid && j->hi == i->hi; ++j) net += j->sign;
      const Index lo = Index(b), mid = Index(i->mid), hi = Index(i->hi);
      for (int copy = 0; copy < std::abs(net); ++copy)
        boundary.faces.push_back(net > 0 ? std::array<Index, 3>{lo, mid, hi}
                                         : std::array<Index, 3>{lo, hi, mid});
      i = j;
    }
  }
}

}  // namespace

Boundary mesh_boundary(const std::vector<Vec3>& points, const std::vector<Tet>& tets) {
  Boundary boundary;
  boundary.points = points;
  if (points.size() <= std::numeric_limits<std::uint32_t>::max())
    boundary_faces<std::uint32_t>(points, tets, boundary);
  else
    boundary_faces<Index>(points, tets, boundary);
  return boundary;
}

Boundary mesh_boundary(const std::vector<Kernel>& kernels, const std::vector<Tet>& tets) {
  std::vector<Vec3> centers(kernels.size());
  for (std::size_t i = 0; i < kernels.size(); ++i) centers[i] = kernels[i].center;
  return mesh_boundary(centers, tets);
}

RayDomain ray_domain(const Boundary& boundary, const Camera& camera, unsigned threads) {
  RayDomain domain;
  domain.width = camera.width;
  domain.height = camera.height;
  if (camera.width < 1 || camera.height < 1) return domain;
  const std::size_t pixels = std::size_t(camera.width) * std::size_t(camera.height);
  const double half_w = 0.5 * camera.width, half_h = 0.5 * camera.height;
  const Vec3 origin = camera.perspective ? camera.eye : camera.target;
  const double near = camera.perspective ? 1e-9 * camera.focal * camera.pixel_size : -HUGE_VAL;

  // The vertices in view space and on the image (fixed point).
  const std::size_t n = boundary.points.size();
  std::vector<Vec3> view(n);
  std::vector<std::int64_t> fx(n), fy(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3 q = camera.view * (boundary.points[i] - origin);
    view[i] = q;
    double dc, dr;  // from the image centre, in pixels
    if (camera.perspective) {
      const double z = std::max(q[2], near);
      dc = camera.focal * q[0] / z, dr = -camera.focal * q[1] / z;
    } else {
      dc = q[0] / camera.pixel_size, dr = -q[1] / camera.pixel_size;
    }
    const double far = std::max(std::abs(dc), std::abs(dr));
    if (!(far <= kFarthest)) {
      const double shrink = std::isfinite(far) ? kFarthest / far : 0.0;
      dc = std::isfinite(dc) ? dc * shrink : std::copysign(kFarthest, dc);
      dr = std::isfinite(dr) ? dr * shrink : std::copysign(kFarthest, dr);
      if (std::isnan(dc)) dc = 0.0;
      if (std::isnan(dr)) dr = 0.0;
    }
    fx[i] = std::llround((dc + half_w) * kFixed);
    fy[i] = std::llround((dr + half_h) * kFixed);
  }

  const bool left_handed = camera.view.determinant() < 0.0;
  std::vector<Face> faces;
  faces.reserve(boundary.faces.size());
  for (const auto& tri : boundary.faces) {
    if (std::any_of(tri.begin(), tri.end(), [n](Index i) { return i < 0 || std::size_t(i) >= n; })) continue;
    if (camera.perspective) {
      int front = 0;
      for (Index v : tri) front += view[std::size_t(v)][2] > near;
      if (front == 0) continue;      // behind the eye
      if (front < 3) return domain;  // reaches the eye plane: not resolved here (available false)
    }
    Face f;
    for (int k = 0; k < 3; ++k) f.x[k] = fx[std::size_t(tri[k])], f.y[k] = fy[std::size_t(tri[k])];
    const Wide area =
        Wide(f.x[1] - f.x[0]) * Wide(f.y[2] - f.y[0]) - Wide(f.y[1] - f.y[0]) * Wide(f.x[2] - f.x[0]);
    if (area == 0) continue;  // edge-on: no ray crosses it (under the tie-break's perturbation)
    f.positive = area > 0;
    // The outward normal n faces the camera where n . view axis < 0; the screen orientation is the sign of
    // -(n . view axis) times det(view) (the view matrix may be a reflection: orbit_camera's is).
    f.enter = f.positive != left_handed;
    for (int k = 0; k < 3; ++k) {
      const std::int64_t dx = f.x[(k + 1) % 3] - f.x[k], dy = f.y[(k + 1) % 3] - f.y[k];
      // The edge function's sign at the centre moved by (epsilon, epsilon^2): -dy, else dx.
      f.tie[k] = dy != 0 ? dy < 0 : dx > 0;
    }
    const std::int64_t x_lo = std::min({f.x[0], f.x[1], f.x[2]}), x_hi = std::max({f.x[0], f.x[1], f.x[2]});
    const std::int64_t y_lo = std::min({f.y[0], f.y[1], f.y[2]}), y_hi = std::max({f.y[0], f.y[1], f.y[2]});
    // Pixel i's centre is at i 2^20 + 2^19: the centres in [lo, hi] (one pixel of slack either side).
    f.column_lo = int(std::max<double>(0.0, std::floor(double(x_lo - kHalf) / kFixed)));
    f.column_hi = int(std::min<double>(camera.width - 1, std::ceil(double(x_hi - kHalf) / kFixed)));
    f.row_lo = int(std::max<double>(0.0, std::floor(double(y_lo - kHalf) / kFixed)));
    f.row_hi = int(std::min<double>(camera.height - 1, std::ceil(double(y_hi - kHalf) / kFixed)));
    if (f.column_lo > f.column_hi || f.row_lo > f.row_hi) continue;
    const Vec3 &q0 = view[std::size_t(tri[0])], &q1 = view[std::size_t(tri[1])],
               &q2 = view[std::size_t(tri[2])];
    f.normal = (q1 - q0).cross(q2 - q0);
    f.offset = f.normal.dot(q0);
    f.z_lo = std::min({q0[2], q1[2], q2[2]});
    f.z_hi = std::max({q0[2], q1[2], q2[2]});
    faces.push_back(f);
  }

  // Does the face cover pixel (i, j)'s centre? Exact: fixed-point vertices, 128-bit edge functions.
  const auto covers = [](const Face& f, int i, int j) {
    const std::int64_t px = std::int64_t(i) * std::int64_t(kFixed) + kHalf;
    const std::int64_t py = std::int64_t(j) * std::int64_t(kFixed) + kHalf;
    for (int k = 0; k < 3; ++k) {
      const int l = (k + 1) % 3;
      const Wide e = Wide(f.x[l] - f.x[k]) * Wide(py - f.y[k]) - Wide(f.y[l] - f.y[k]) * Wide(px - f.x[k]);
      const bool side = e != 0 ? e > 0 : f.tie[k];
      if (side != f.positive) return false;
    }
    return true;
  };
  // The columns [lo, hi] of row j that can hold centres the face covers: where the row's centre line
  // crosses the face's edges (in floating point, off by far less than a pixel at the fixed point's
  // range), widened by a pixel either side and clipped to the face's box. Every centre covered lies within
  // (covers() decides exactly); lo > hi when the line misses the face.
  const auto row_span = [](const Face& f, int j, int& lo, int& hi) {
    const double py = double(std::int64_t(j) * std::int64_t(kFixed) + kHalf);
    double x_min = HUGE_VAL, x_max = -HUGE_VAL;
    for (int k = 0; k < 3; ++k) {
      const int l = (k + 1) % 3;
      const double yk = double(f.y[k]), yl = double(f.y[l]), xk = double(f.x[k]), xl = double(f.x[l]);
      if (py < std::min(yk, yl) || py > std::max(yk, yl)) continue;
      const double x = yk == yl ? xk : xk + (py - yk) * (xl - xk) / (yl - yk);
      x_min = std::min({x_min, x, yk == yl ? xl : x});
      x_max = std::max({x_max, x, yk == yl ? xl : x});
    }
    if (!(x_min <= x_max)) {
      lo = 1, hi = 0;
      return;
    }
    // Clamped in double first: the crossings may lie far outside the image.
    const double first = std::ceil((x_min - double(kHalf)) / kFixed) - 1.0;
    const double last = std::floor((x_max - double(kHalf)) / kFixed) + 1.0;
    lo = int(std::max(double(f.column_lo), first));
    hi = int(std::min(double(f.column_hi), last));
  };
  // The depth Z where the ray through pixel (i, j)'s centre meets the face's plane (within its range).
  const auto depth = [&](const Face& f, int i, int j) {
    const double dc = (i + 0.5) - half_w, dr = (j + 0.5) - half_h;
    double z;
    if (camera.perspective) {
      z = f.offset / f.normal.dot(Vec3(dc / camera.focal, -dr / camera.focal, 1.0));
    } else {
      const double x = dc * camera.pixel_size, y = -dr * camera.pixel_size;
      z = (f.offset - f.normal[0] * x - f.normal[1] * y) / f.normal[2];
    }
    if (!std::isfinite(z)) z = 0.5 * (f.z_lo + f.z_hi);
    return std::clamp(z, f.z_lo, f.z_hi);
  };

  threads = std::max(1u, std::min<unsigned>(threads, unsigned(camera.height)));
  const auto parallel = [&](auto&& work) { for_each_worker(threads, work); };
  // Pass 1: the crossings per pixel (each worker zeroes its own rows first).
  ScratchArray<std::uint32_t> count(pixels);
  parallel([&](unsigned t) {
    for (int j = 0; j < camera.height; ++j)
      if (owns_row(j, t, threads))
        std::fill_n(&count[std::size_t(j) * std::size_t(camera.width)], camera.width, 0u);
    for (const Face& f : faces)
      for (int j = f.row_lo; j <= f.row_hi; ++j) {
        if (!owns_row(j, t, threads)) continue;
        std::uint32_t* row = &count[std::size_t(j) * std::size_t(camera.width)];
        int lo, hi;
        row_span(f, j, lo, hi);
        for (int i = lo; i <= hi; ++i)
          if (covers(f, i, j)) ++row[i];
      }
  });
  LargeArray<std::size_t> start(pixels + 1, 0);
  for (std::size_t v = 0; v < pixels; ++v) {
    if (start[v] > std::numeric_limits<std::size_t>::max() / (2 * sizeof(Crossing)) - count[v])
      throw Error(ErrorCode::OutOfRange, "render: too many boundary crossings for memory");
    start[v + 1] = start[v] + count[v];
  }
  domain.crossings = start[pixels];
  // Pass 2: the crossings, sorted per pixel (entries first among equal depths), paired into intervals.
  // A pixel's intervals overwrite the depths of its first crossings (interval k's bounds at 2k and 2k + 1,
  // behind the crossing being read: every interval takes two crossings at least), and their count that of
  // its crossings (which the scatter has brought to 0).
  ScratchArray<Crossing> crossings(start[pixels]);  // every one written by the scatter below
  ScratchArray<std::uint32_t>& intervals = count;
  parallel([&](unsigned t) {
    for (const Face& f : faces)
      for (int j = f.row_lo; j <= f.row_hi; ++j) {
        if (!owns_row(j, t, threads)) continue;
        const std::size_t base = std::size_t(j) * std::size_t(camera.width);
        int lo, hi;
        row_span(f, j, lo, hi);
        for (int i = lo; i <= hi; ++i)
          if (covers(f, i, j)) {
            const std::size_t v = base + std::size_t(i);
            crossings[start[v] + --count[v]] = {depth(f, i, j), f.enter ? 1 : 0};
          }
      }
    for (int j = 0; j < camera.height; ++j) {
      if (!owns_row(j, t, threads)) continue;
      for (int i = 0; i < camera.width; ++i) {
        const std::size_t v = std::size_t(j) * std::size_t(camera.width) + std::size_t(i);
        Crossing* first = crossings.data() + start[v];
        Crossing* last = crossings.data() + start[v + 1];
        std::sort(first, last, [](const Crossing& a, const Crossing& b) {
          return a.z < b.z || (a.z == b.z && a.enter > b.enter);
        });
        const auto out = [first](std::uint32_t k) -> double& { return first[k].z; };
        std::uint32_t made = 0;
        long winding = 0;
        double entry = 0.0;
        for (const Crossing* c = first; c != last; ++c) {
          const long before = winding;
          winding += c->enter ? 1 : -1;
          if (before <= 0 && winding > 0) entry = c->z;
          if (before > 0 && winding <= 0 && c->z > entry) {
            const double exit = c->z;
            if (made > 0 && entry <= out(2 * made - 1)) {
              out(2 * made - 1) = std::max(out(2 * made - 1), exit);
            } else {
              out(2 * made) = entry, out(2 * made + 1) = exit;
              ++made;
            }
          }
        }
        intervals[v] = made;
      }
    }
  });
  // The offsets in place of the crossings' starts (never above them), which the domain then takes.
  std::size_t total = 0;
  for (std::size_t v = 0; v < pixels; ++v) total += intervals[v];
  domain.bounds.resize(2 * total);
  std::size_t running = 0;
  for (std::size_t v = 0; v < pixels; ++v) {
    const Crossing* from = crossings.data() + start[v];
    start[v] = running;
    for (std::uint32_t k = 0; k < 2 * intervals[v]; ++k) domain.bounds[2 * running + k] = from[k].z;
    running += intervals[v];
  }
  start[pixels] = running;
  domain.offsets = std::move(start);
  domain.available = true;
  return domain;
}

}  // namespace egk
