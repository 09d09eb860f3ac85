// C++ unit tests of impl/ (what the C ABI cannot reach): distance, solid angles, circumcenters,
// the far-circumcenter rule, the hex -> 5 tet split and the energy derivatives.
#include <algorithm>
#include <cmath>
#include <map>
#include <vector>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <random>

#include "ellipsoid_distance.hpp"
#include "energy.hpp"
#include "evaluate.hpp"
#include "geometry.hpp"
#include "ghosts.hpp"
#include "guides.hpp"
#include "parallel.hpp"
#include "pca.hpp"
#include "reconstruct.hpp"
#include "refine.hpp"
#include "triangulation.hpp"

// cmocka last: its macros clash with the C++ standard headers.
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
extern "C" {  // Debian's cmocka.h closes its own extern "C" block before the declarations
#include <cmocka.h>
}

using namespace egk;

namespace {

// Brute force: the distance from q to the surface (a sin t cos p, b sin t sin p, c cos t), sampled on a
// dense (t, p) grid and refined by a pattern search around the best sample. The parameterisation is
// singular at its poles, so it is run three times with the pole on each axis and the least is taken.
double brute_force_distance_with_pole(const Vec3& axes, const Vec3& q, int pole) {
  const int u = (pole + 1) % 3, v = (pole + 2) % 3;
  auto surface = [&](double t, double p) {
    Vec3 x;
    x[u] = axes[u] * std::sin(t) * std::cos(p);
    x[v] = axes[v] * std::sin(t) * std::sin(p);
    x[pole] = axes[pole] * std::cos(t);
    return x;
  };
  auto distance = [&](double t, double p) { return (surface(t, p) - q).norm(); };
  const int nt = 60, np = 120;
  double best = HUGE_VAL, best_t = 0, best_p = 0;
  for (int i = 0; i <= nt; ++i)
    for (int j = 0; j < np; ++j) {
      const double t = M_PI * i / nt, p = 2 * M_PI * j / np;
      const double d = distance(t, p);
      if (d < best) best = d, best_t = t, best_p = p;
    }
  // Pattern search that doubles its step after a success (to follow curved valleys) and halves it
  // after a failure, down to 1e-13.
  const double initial_step = M_PI / nt;
  double step = initial_step;
  for (int iteration = 0; iteration < 200000 && step > 1e-13; ++iteration) {
    bool moved = false;
    for (int k = 0; k < 16; ++k) {
      const double dt = step * std::cos(k * M_PI / 8), dp = step * std::sin(k * M_PI / 8);
      const double d = distance(best_t + dt, best_p + dp);
      if (d < best) best = d, best_t += dt, best_p += dp, moved = true;
    }
    step = moved ? std::min(2.0 * step, initial_step) : 0.5 * step;
  }
  return best;
}

double brute_force_distance(const Vec3& axes, const Vec3& q) {
  return std::min({brute_force_distance_with_pole(axes, q, 0), brute_force_distance_with_pole(axes, q, 1),
                   brute_force_distance_with_pole(axes, q, 2)});
}

void check_distance_case(const Vec3& axes, const Vec3& q, int* failures) {
  const ClosestPoint closest = closest_point_on_ellipsoid(axes, q);
  const double scale = axes.maxCoeff();
  const double brute = brute_force_distance(axes, q);
  const double level = (closest.point.cwiseQuotient(axes)).squaredNorm();
  const bool inside = q.cwiseQuotient(axes).squaredNorm() <= 1.0;
  bool ok = std::abs(std::abs(closest.distance) - brute) <= 1e-7 * scale &&  // the same minimum
            std::abs(level - 1.0) <= 1e-9 &&                                 // the point is on the surface
            std::abs((closest.point - q).norm() - std::abs(closest.distance)) <= 1e-12 * scale &&
            (std::abs(closest.distance) <= 1e-12 * scale || (closest.distance < 0.0) == inside);
  if (!ok && ++*failures <= 5)
    print_message(
        "distance mismatch: axes (%g %g %g) q (%.17g %.17g %.17g): solver %.17g brute %.17g level %.17g\n",
        axes[0], axes[1], axes[2], q[0], q[1], q[2], closest.distance, brute, level);
}

void test_distance_against_brute_force(void**) {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> unit(-1.0, 1.0), positive(0.1, 3.0);
  int failures = 0, cases = 0;
  auto random_axes = [&](int kind) -> Vec3 {
    if (kind == 0) return Vec3(positive(rng), positive(rng), positive(rng));
    const double a = positive(rng);
    if (kind == 1) return Vec3(a, a, a);                            // sphere
    if (kind == 2) return Vec3(a, a * (1 + 1e-9), a * (1 - 1e-9));  // nearly equal
    return Vec3(a, a, positive(rng));                               // spheroid
  };
  // Under valgrind (memcheck twin) 1,400 cases: each brute force is a long pattern search.
  const int total = std::getenv("EGK_UNDER_VALGRIND") ? 1400 : 10400;
  for (int n = 0; n < total; ++n, ++cases) {
    const Vec3 axes = random_axes(n % 4);
    const double reach = 2.0 * axes.maxCoeff();
    Vec3 q(unit(rng) * reach, unit(rng) * reach, unit(rng) * reach);
    switch ((n / 4) % 7) {
      case 0:
        break;  // anywhere
      case 1:
        q = q.cwiseQuotient(axes).normalized().cwiseProduct(axes);
        break;  // on the surface
      case 2:
        q[(n / 28) % 3] = 0.0;
        q *= 0.3;
        break;  // on a coordinate plane, inside
      case 3: {
        const int keep = (n / 28) % 3;
        for (int j = 0; j < 3; ++j)
          if (j != keep) q[j] = 0.0;
      } break;  // on an axis
      case 4:
        q *= 0.2;
        break;  // deep inside
      case 5:
        q = q.cwiseQuotient(axes).normalized().cwiseProduct(axes) * (1.0 + 1e-7 * unit(rng));
        break;  // near the surface
      case 6:
        if (n % 3 == 0)
          q = Vec3::Zero();
        else
          q *= 1e-6;
        break;  // at / near the center
    }
    check_distance_case(axes, q, &failures);
  }
  print_message("%d distance cases, %d failures\n", cases, failures);
  assert_int_equal(failures, 0);
}

// The batched solver (used by the energy) against one query at a time: bit-identical closest points,
// distances and hints, on the same kinds of axes and queries as above (and hinted twice, as in LM).
void test_batched_distance_is_bit_identical(void**) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> unit(-1.0, 1.0), positive(0.1, 3.0);
  std::size_t compared = 0;
  for (int set = 0; set < 400; ++set) {
    const double a = positive(rng);
    const Vec3 axes = set % 4 == 0   ? Vec3(positive(rng), positive(rng), positive(rng))
                      : set % 4 == 1 ? Vec3(a, a, a)
                      : set % 4 == 2 ? Vec3(a, a * (1 + 1e-9), a * (1 - 1e-9))
                                     : Vec3(a, a, positive(rng));
    std::vector<Vec3> queries(37);  // more than one batch of 16, not a multiple of it
    for (std::size_t i = 0; i < queries.size(); ++i) {
      const double reach = 2.0 * axes.maxCoeff() * (i % 5 == 0 ? 1e-6 : 1.0);
      queries[i] = Vec3(unit(rng), unit(rng), unit(rng)) * reach;
      if (i % 7 == 3) queries[i][i % 3] = 0.0;  // on a coordinate plane
      if (i % 11 == 4) queries[i] = Vec3::Zero();
    }
    const PreparedAxes prepared(axes);
    std::vector<double> hints(queries.size(), std::numeric_limits<double>::quiet_NaN()), single_hints = hints;
    std::vector<ClosestPoint> batch(queries.size());
    // Each lane width this CPU runs (two always; four with AVX2) against the one-query path.
    const int lanes = set % 2 == 0 || !closest_points_have_four_lanes() ? 2 : 4;
    for (int pass = 0; pass < 2; ++pass) {  // cold, then warm-started from the first pass's hints
      closest_points_on_ellipsoid(prepared, queries.data(), queries.size(), hints.data(), batch.data(),
                                  lanes);
      for (std::size_t i = 0; i < queries.size(); ++i, ++compared) {
        const ClosestPoint one = closest_point_on_ellipsoid(axes, queries[i], &single_hints[i]);
        assert_true(one.distance == batch[i].distance);
        assert_true(one.point == batch[i].point);
        assert_true(std::memcmp(&single_hints[i], &hints[i], sizeof(double)) == 0);
      }
      for (Vec3& q : queries) q *= 1.01;
    }
  }
  print_message("%zu batched closest points compared (four lanes: %s)\n", compared,
                closest_points_have_four_lanes() ? "yes" : "no, this CPU has no AVX2");
}

void test_solid_angles(void**) {
  const double cube_corner = solid_angle(Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(0, 0, 1));
  assert_true(std::abs(cube_corner - M_PI / 2) < 1e-14);
  // Regular tetrahedron: vertices of alternate cube corners; the solid angle at one vertex.
  const Vec3 v(1, 1, 1), a(1, -1, -1), b(-1, 1, -1), c(-1, -1, 1);
  const double regular = solid_angle(a - v, b - v, c - v);
  // Closed form: arccos(23/27) = 0.5512855984...
  assert_true(std::abs(regular - std::acos(23.0 / 27.0)) < 1e-12);
  assert_true(std::abs(regular - 0.551286) < 5e-7);
  // The eight octant trihedra around a point fill the sphere.
  double total = 0;
  for (int s = 0; s < 8; ++s)
    total += solid_angle(Vec3(s & 1 ? 1 : -1, 0, 0), Vec3(0, s & 2 ? 1 : -1, 0), Vec3(0, 0, s & 4 ? 1 : -1));
  assert_true(std::abs(total - 4 * M_PI) < 1e-12);
  // A flat trihedron has no solid angle; one past the half space is above 2*pi is impossible.
  assert_true(solid_angle(Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(1, 1, 0)) < 1e-15);
}

void test_circumcenters(void**) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> normal;
  for (int n = 0; n < 1000; ++n) {
    const Vec3 a(normal(rng), normal(rng), normal(rng)), b(normal(rng), normal(rng), normal(rng)),
        c(normal(rng), normal(rng), normal(rng));
    Vec3 center;
    assert_true(tet_circumcenter(a, b, c, center));
    const double r = center.norm();  // the 4th vertex is the origin
    assert_true(std::abs((center - a).norm() - r) < 1e-8 * (1 + r));
    assert_true(std::abs((center - b).norm() - r) < 1e-8 * (1 + r));
    assert_true(std::abs((center - c).norm() - r) < 1e-8 * (1 + r));
    Vec3 face;
    assert_true(triangle_circumcenter(a, b, c, face));
    const double rf = (face - a).norm();
    assert_true(std::abs((face - b).norm() - rf) < 1e-8 * (1 + rf));
    assert_true(std::abs((face - c).norm() - rf) < 1e-8 * (1 + rf));
    assert_true(std::abs((face - a).dot((b - a).cross(c - a))) <
                1e-8 * (1 + rf) * (b - a).cross(c - a).norm());
  }
  Vec3 unused;
  assert_false(tet_circumcenter(Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(1, 1, 0), unused));
}

void test_far_circumcenter_rule(void**) {
  // A sliver: the fourth vertex just above the plane of the other three and not on their circle, so
  // the circumsphere is huge and its center flies off along the normal (z = -240 here).
  const double eps = 1e-3;
  std::vector<Vec3> points = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(0.6, 0.6, eps)};
  std::vector<Tet> tets = {{0, 1, 2, 3}};
  const Incidence incidence = build_incidence(points.size(), tets);
  GuideSet guides;
  gather_guides(0, points, tets, incidence, 2.0, 0.0, guides);
  assert_int_equal(guides.offsets.size(), 1);
  assert_int_equal(guides.far_replaced, 1);
  Vec3 tet_center, face_center;
  assert_true(tet_circumcenter(points[1], points[2], points[3], tet_center));
  assert_true(tet_center.norm() > 200.0);  // far indeed: beyond 2 x the longest edge (1)
  assert_true(triangle_circumcenter(points[1], points[2], points[3], face_center));
  assert_true((guides.offsets[0] - face_center).norm() < 1e-12);
  assert_true(std::abs(guides.weights[0] - solid_angle(points[1], points[2], points[3])) < 1e-15);

  // A well-shaped tetrahedron keeps its circumcenter.
  points[3] = Vec3(0, 0, 1);
  gather_guides(0, points, tets, incidence, 2.0, 0.0, guides);
  assert_int_equal(guides.far_replaced, 0);
  assert_true((guides.offsets[0] - Vec3(0.5, 0.5, 0.5)).norm() < 1e-12);
  // ... unless the threshold is below its distance (sqrt(3)/2 against a longest edge of 1).
  gather_guides(0, points, tets, incidence, 0.8, 0.0, guides);
  assert_int_equal(guides.far_replaced, 1);
}

// Signed volume of a tetrahedron.
double volume(const std::vector<Vec3>& p, const Tet& t) {
  return (p[t[1]] - p[t[0]]).dot((p[t[2]] - p[t[0]]).cross(p[t[3]] - p[t[0]])) / 6.0;
}

void check_structured(std::size_t nx, std::size_t ny, std::size_t nz, std::size_t expected) {
  const std::vector<Tet> tets = structured_tetrahedra(nx, ny, nz);
  assert_int_equal(tets.size(), expected);
  std::vector<Vec3> points;
  for (std::size_t k = 0; k < nz; ++k)
    for (std::size_t j = 0; j < ny; ++j)
      for (std::size_t i = 0; i < nx; ++i) points.emplace_back(double(i), double(j), double(k));
  // The tetrahedra tile the box: volumes add up, and every inner face is shared by exactly two.
  double total = 0;
  std::map<std::array<Index, 3>, int> faces;
  for (const Tet& t : tets) {
    const double v = std::abs(volume(points, t));
    assert_true(v > 0.1);
    total += v;
    for (int skip = 0; skip < 4; ++skip) {
      std::array<Index, 3> face;
      int m = 0;
      for (int j = 0; j < 4; ++j)
        if (j != skip) face[m++] = t[j];
      std::sort(face.begin(), face.end());
      ++faces[face];
    }
  }
  assert_true(std::abs(total - double((nx - 1) * (ny - 1) * (nz - 1))) < 1e-6);
  std::size_t boundary_faces = 0;
  for (const auto& [face, count] : faces) {
    assert_true(count == 1 || count == 2);
    boundary_faces += count == 1;
  }
  // Each boundary quad is split into 2 triangles.
  assert_int_equal(boundary_faces, 4 * ((nx - 1) * (ny - 1) + (ny - 1) * (nz - 1) + (nx - 1) * (nz - 1)));
}

void test_structured_tetrahedra(void**) {
  check_structured(40, 32, 32, 187395);  // the paper's Blunt Fin count
  check_structured(57, 33, 25, 215040);  // the paper's Combustion count
  check_structured(3, 4, 5, 2 * 3 * 4 * 5);
  assert_int_equal(structured_tetrahedra(1, 4, 5).size(), 0);
}

void test_energy_derivatives(void**) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> normal;
  for (int trial = 0; trial < 20; ++trial) {
    GuideSet guides;
    for (int i = 0; i < 24; ++i) {
      guides.offsets.emplace_back(normal(rng), 0.5 * normal(rng), 0.3 * normal(rng));
      guides.weights.push_back(0.2 + std::abs(normal(rng)));
      guides.weight_sum += guides.weights.back();
    }
    Objective objective;
    objective.guides = &guides;
    objective.penalty_weight = 0.3;
    objective.reference_log_axes = Vec3(0.1, -0.2, -0.5);
    const Vec3 s(0.3 * normal(rng), -0.3 + 0.3 * normal(rng), -0.7 + 0.3 * normal(rng));
    const Mat3 rotation = rotation_exp(Vec3(normal(rng), normal(rng), normal(rng)));
    Mat6 jtj;
    Vec6 jtr;
    const EnergyValue value = energy_normal_equations(objective, s, rotation, jtj, jtr);
    assert_true(std::abs(value.total - energy(objective, s, rotation).total) < 1e-12 * value.total);
    const double h = 1e-6;
    for (int k = 0; k < 6; ++k) {
      Vec6 d = Vec6::Zero();
      d[k] = h;
      const double plus = energy(objective, s + d.head<3>(), rotation * rotation_exp(d.tail<3>())).total;
      const double minus = energy(objective, s - d.head<3>(), rotation * rotation_exp(-d.tail<3>())).total;
      const double numeric = (plus - minus) / (2 * h);
      // gradient of sum r^2 is 2 J^T r
      assert_true(std::abs(2 * jtr[k] - numeric) <= 1e-5 * (1 + std::abs(numeric)));
    }
  }
}

// The Z-order: a permutation; the 8 corners of a box come in the order x, then y, then z bit (x most
// significant); a flat set (no extent in z) and one point are fine.
void test_z_curve_order(void**) {
  std::vector<Vec3> corners;
  for (int c = 0; c < 8; ++c) corners.emplace_back(c & 4 ? 3.0 : -1.0, c & 2 ? 2.0 : 0.5, c & 1 ? 1.0 : 0.0);
  std::vector<Index> order = {5, 2, 7, 0, 3, 6, 1, 4};
  sort_along_z_curve(corners, order);
  for (int c = 0; c < 8; ++c) assert_int_equal(order[c], c);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::vector<Vec3> flat(500);
  for (Vec3& p : flat) p = Vec3(uniform(rng), uniform(rng), 0.25);
  std::vector<Index> all(flat.size());
  for (std::size_t i = 0; i < all.size(); ++i) all[i] = Index(i);
  sort_along_z_curve(flat, all);
  std::vector<Index> sorted = all;
  std::sort(sorted.begin(), sorted.end());
  for (std::size_t i = 0; i < sorted.size(); ++i) assert_int_equal(sorted[i], i);
  // Consecutive points are near: the mean step is far below a random pair's mean distance (~0.52).
  double step = 0.0;
  for (std::size_t i = 1; i < all.size(); ++i) step += (flat[all[i]] - flat[all[i - 1]]).norm();
  assert_true(step / double(all.size() - 1) < 0.15);
  std::vector<Index> one = {3};
  sort_along_z_curve(flat, one);
  assert_int_equal(one[0], 3);
}

// CGAL's parallel insertion gives the same sorted tetrahedra as the sequential one: random points, a
// cospherical lattice (every cube's 8 corners on one sphere, settled by the symbolic perturbation) and
// duplicates (left to their representative); crowded points take the sequential path.
void test_parallel_delaunay_identical(void**) {
  // Valgrind runs one thread at a time, and CGAL's parallel insertion retries a locked cell by spinning:
  // there it once spun for an hour. Under valgrind only the sequential insertion and the cost rule run;
  // the parallel one is checked natively and under ASan (check.sh steps 1 and 2).
  const bool under_valgrind = std::getenv("EGK_UNDER_VALGRIND") != nullptr;
  const int random_count = under_valgrind ? 2000 : 12000;
  std::mt19937_64 rng(2024);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::vector<Vec3> random_points(random_count), lattice;
  for (Vec3& p : random_points) p = Vec3(uniform(rng), uniform(rng), uniform(rng));
  for (int k = 0; k < 11; ++k)
    for (int j = 0; j < 11; ++j)
      for (int i = 0; i < 11; ++i) lattice.emplace_back(i, j, 0.5 * k);
  lattice.push_back(lattice[17]);
  lattice.push_back(lattice[500]);
  // Crowded: nearly all points in one corner box of the lock grid (as Blunt Fin's boundary layer), where
  // the parallel insertion does not pay and the sequential one runs.
  std::vector<Vec3> crowded(2000);
  for (Vec3& p : crowded) p = 1e-3 * Vec3(uniform(rng), uniform(rng), uniform(rng));
  for (int c = 0; c < 8; ++c) crowded.emplace_back(c & 1, (c >> 1) & 1, (c >> 2) & 1);
  assert_true(parallel_delaunay_pays(random_points, find_unique_points(random_points)));
  assert_true(parallel_delaunay_pays(lattice, find_unique_points(lattice)));
  assert_false(parallel_delaunay_pays(crowded, find_unique_points(crowded)));
  for (const std::vector<Vec3>* points : {&random_points, &lattice, &crowded}) {
    const UniquePoints unique = find_unique_points(*points);
    std::vector<Tet> sequential, parallel;
    assert_int_equal(delaunay_tetrahedra(*points, unique, sequential, 1), 3);
    assert_true(sequential.size() > points->size());
    for (unsigned threads : {2u, 3u}) {
      if (under_valgrind) break;
      assert_int_equal(delaunay_tetrahedra(*points, unique, parallel, threads), 3);
      assert_true(parallel == sequential);
    }
  }
}

// The algebraic fit is exact for guides on an ellipsoid, at any scale; it refuses a hyperboloid (M not
// positive definite), flat guides and fewer than 6 guides.
void test_algebraic_guess(void**) {
  std::mt19937_64 rng(31);
  std::normal_distribution<double> normal(0.0, 1.0);
  const Vec3 axes(2.0, 1.0, 0.3);
  for (double scale : {1.0, 1e-30, 1e30}) {
    const Mat3 rotation = rotation_exp(Vec3(normal(rng), normal(rng), normal(rng)));
    GuideSet guides;
    for (int i = 0; i < 40; ++i) {
      const Vec3 direction = Vec3(normal(rng), normal(rng), normal(rng)).normalized();
      guides.offsets.push_back(scale * (rotation * axes.cwiseProduct(direction)));
      guides.weights.push_back(0.1 + std::abs(normal(rng)));
      guides.weight_sum += guides.weights.back();
      guides.max_radius = std::max(guides.max_radius, guides.offsets.back().norm());
    }
    Ellipsoid guess;
    assert_true(algebraic_guess(guides, guess));
    for (int j = 0; j < 3; ++j) assert_true(std::abs(guess.axes[j] / (scale * axes[j]) - 1.0) < 1e-10);
    // The same axes up to sign: |R_guess^T R| = identity.
    const Mat3 overlap = (guess.rotation.transpose() * rotation).cwiseAbs();
    assert_true((overlap - Mat3::Identity()).cwiseAbs().maxCoeff() < 1e-9);
    assert_true(std::abs(guess.rotation.determinant() - 1.0) < 1e-12);
  }
  GuideSet hyperboloid;  // x^2 + y^2 - z^2 = 1
  for (int i = 0; i < 30; ++i) {
    const double t = 0.4 * i, z = std::sinh(0.1 * (i % 7) - 0.3);
    hyperboloid.offsets.emplace_back(std::cosh(std::asinh(z)) * std::cos(t),
                                     std::cosh(std::asinh(z)) * std::sin(t), z);
    hyperboloid.weights.push_back(1.0);
    hyperboloid.weight_sum += 1.0;
    hyperboloid.max_radius = std::max(hyperboloid.max_radius, hyperboloid.offsets.back().norm());
  }
  Ellipsoid untouched;
  untouched.axes = Vec3(7.0, 7.0, 7.0);
  assert_false(algebraic_guess(hyperboloid, untouched));
  assert_true(untouched.axes == Vec3(7.0, 7.0, 7.0));
  GuideSet flat = hyperboloid;
  for (Vec3& o : flat.offsets) o.z() = 0.0;
  assert_false(algebraic_guess(flat, untouched));
  GuideSet few = hyperboloid;
  few.offsets.resize(5);
  few.weights.resize(5);
  assert_false(algebraic_guess(few, untouched));
}

void test_pca_box(void**) {
  // The eight corners of a box cell (half sides h), equal weights: a = sqrt(3) h along the box axes.
  const Vec3 h(0.5, 1.0, 2.0);
  GuideSet guides;
  for (int s = 0; s < 8; ++s) {
    guides.offsets.emplace_back(s & 1 ? h[0] : -h[0], s & 2 ? h[1] : -h[1], s & 4 ? h[2] : -h[2]);
    guides.weights.push_back(M_PI / 2);
    guides.weight_sum += M_PI / 2;
  }
  Ellipsoid guess;
  assert_true(pca_guess(guides, guess));
  for (int j = 0; j < 3; ++j) assert_true(std::abs(guess.axes[j] - std::sqrt(3.0) * h[2 - j]) < 1e-12);
  assert_true(std::abs(std::abs(guess.rotation(2, 0)) - 1.0) < 1e-12);
  assert_true(std::abs(guess.rotation.determinant() - 1.0) < 1e-12);
  // Flat guides are refused.
  for (auto& o : guides.offsets) o[2] = 0.0;
  assert_false(pca_guess(guides, guess));
}

// --- Refinement (impl/refine.cpp) ---------------------------------------------------------------------

// The refinement as first written, for comparison: every kernel against every sample, plain sums, the
// same update and stopping rule (refine.hpp). Returns the amplitudes (1 where skipped).
std::vector<double> reference_amplitudes(const std::vector<Kernel>& kernels,
                                         const std::vector<char>& left_out, const std::vector<Tet>& tets,
                                         double cutoff, int max_iterations, double outside_weight,
                                         int& iterations) {
  std::vector<Vec3> points(kernels.size());
  for (std::size_t i = 0; i < kernels.size(); ++i) points[i] = kernels[i].center;
  std::vector<Tet> all = tets;
  if (outside_weight > 0.0) add_mirror_ghosts(points, all);
  std::vector<Vec3> position;
  std::vector<double> weight, target;
  for (std::size_t n = 0; n < all.size(); ++n) {
    const Tet& t = all[n];
    const Vec3& p0 = points[t[0]];
    const Vec3 a = points[t[1]] - p0, b = points[t[2]] - p0, c = points[t[3]] - p0;
    const double v = std::abs(a.dot(b.cross(c))) / 6.0;
    if (!(v > 1e-12 * a.norm() * b.norm() * c.norm())) continue;
    position.push_back(p0 + (a + b + c) / 4.0);
    weight.push_back(n >= tets.size() ? outside_weight * v : v);
    target.push_back(n >= tets.size() ? 0.0 : 1.0);
  }
  const double q_max = truncation_level(cutoff), ln4 = std::log(4.0);
  std::vector<std::vector<std::pair<std::size_t, double>>> rows(kernels.size());
  for (std::size_t k = 0; k < kernels.size(); ++k) {
    if (left_out[k]) continue;
    const Mat3 Q = quadric_of(kernels[k]);
    for (std::size_t s = 0; s < position.size(); ++s) {
      const Vec3 d = position[s] - kernels[k].center;
      const double q = d.dot(Q * d);
      if (q <= q_max) rows[k].push_back({s, double(float(std::exp(-ln4 * q)))});
    }
  }
  std::vector<double> amplitude(kernels.size(), 1.0), sum(position.size());
  double total = 0.0;
  for (double w : weight) total += w;
  auto rms = [&] {
    std::fill(sum.begin(), sum.end(), 0.0);
    for (std::size_t k = 0; k < kernels.size(); ++k)
      for (const auto& [s, g] : rows[k]) sum[s] += amplitude[k] * g;
    double squares = 0.0;
    for (std::size_t s = 0; s < sum.size(); ++s)
      squares += weight[s] * (sum[s] - target[s]) * (sum[s] - target[s]);
    return std::sqrt(squares / total);
  };
  double current = rms();
  for (iterations = 0; iterations < max_iterations;) {
    const double previous = current;
    double largest_change = 0.0;
    for (std::size_t k = 0; k < kernels.size(); ++k) {
      if (rows[k].empty()) continue;
      double numerator = 0.0, denominator = 0.0;
      for (const auto& [s, g] : rows[k])
        numerator += weight[s] * g * target[s], denominator += weight[s] * g * sum[s];
      if (!(denominator > 0.0)) continue;
      const double updated = std::min(amplitude[k] * numerator / denominator, kMaxAmplitude);
      if (amplitude[k] > 0.0)
        largest_change = std::max(largest_change, std::abs(updated / amplitude[k] - 1.0));
      amplitude[k] = updated;
    }
    ++iterations;
    current = rms();
    if (largest_change < 1e-6 || previous - current < 5e-3 * current) break;
  }
  return amplitude;
}

// A jittered nx x ny x nz lattice with its 5-tetrahedra split and rotated, anisotropic kernels (semi-axes
// from 0.3 to `largest` spacings).
void refine_case(std::size_t nx, std::size_t ny, std::size_t nz, double largest, unsigned seed,
                 std::vector<Kernel>& kernels, std::vector<Tet>& tets) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> jitter(-0.2, 0.2), axis(0.3, largest), angle(-3.0, 3.0);
  kernels.clear();
  for (std::size_t k = 0; k < nz; ++k)
    for (std::size_t j = 0; j < ny; ++j)
      for (std::size_t i = 0; i < nx; ++i) {
        Kernel kernel;
        kernel.center =
            Vec3(double(i) + jitter(rng), 1.5 * double(j) + jitter(rng), 0.7 * double(k) + jitter(rng));
        kernel.rotation = rotation_exp(Vec3(angle(rng), angle(rng), angle(rng)));
        kernel.axes = Vec3(axis(rng), axis(rng), axis(rng));
        kernels.push_back(kernel);
      }
  tets = structured_tetrahedra(nx, ny, nz);
}

void check_refine_against_reference(const std::vector<Kernel>& kernels, const std::vector<char>& left_out,
                                    const std::vector<Tet>& tets, double outside_weight) {
  int expected_iterations = 0;
  const std::vector<double> expected =
      reference_amplitudes(kernels, left_out, tets, 1e-3, 100, outside_weight, expected_iterations);
  std::vector<double> first;
  // G stored whole, not at all (computed again on every update) and in part: the same bits.
  const std::size_t budgets[] = {std::numeric_limits<std::size_t>::max(), 0, 100000};
  for (unsigned threads : {1u, 2u, 7u})
    for (std::size_t budget : budgets) {
      std::vector<Kernel> refined = kernels;
      const RefineStats stats =
          refine_amplitudes(refined, left_out, tets, 1e-3, 100, threads, outside_weight, budget);
      assert_int_equal(stats.iterations, expected_iterations);
      assert_true(stats.rms_after < stats.rms_before);
      double worst = 0.0;
      for (std::size_t k = 0; k < kernels.size(); ++k)
        worst = std::max(worst, std::abs(refined[k].amplitude - expected[k]) / expected[k]);
      assert_true(worst < 1e-12);
      // The same bits whatever the thread count and the budget.
      if (first.empty())
        for (const Kernel& k : refined) first.push_back(k.amplitude);
      for (std::size_t k = 0; k < kernels.size(); ++k) assert_true(refined[k].amplitude == first[k]);
    }
  print_message("refine: %zu kernels, %zu tetrahedra, outside weight %g: %d iterations, as the reference\n",
                kernels.size(), tets.size(), outside_weight, expected_iterations);
}

// The k-d tree search finds every sample of every support, and the sparse iteration computes what the
// dense one does, with and without the mirrored outside samples.
void test_refine_matches_reference(void**) {
  std::vector<Kernel> kernels;
  std::vector<Tet> tets;
  refine_case(13, 10, 9, 2.5, 11, kernels, tets);  // two blocks of kernels, two chunks of samples
  std::vector<char> left_out(kernels.size(), 0);
  left_out[5] = left_out[1100] = 1;
  check_refine_against_reference(kernels, left_out, tets, 0.0);
  check_refine_against_reference(kernels, left_out, tets, 0.5);
}

// A block of kernels touching more than 2^16 samples stores wide sample indices: a few kernels with
// supports over most of an 80,000-tetrahedra mesh.
void test_refine_wide_blocks(void**) {
  std::vector<Kernel> kernels;
  std::vector<Tet> tets;
  refine_case(30, 30, 20, 1.0, 12, kernels, tets);
  std::vector<char> left_out(kernels.size(), 1);
  for (std::size_t k = 0; k < kernels.size(); k += 400) {
    left_out[k] = 0;
    kernels[k].axes *= 12.0;
  }
  check_refine_against_reference(kernels, left_out, tets, 0.0);
}

// refine_ensemble: a position's kernel is its first non-ghost point's; twins take its amplitude, ghost
// points keep 1, also where a ghost point comes first (and is the representative) or is a twin itself.
void test_refine_twins_and_ghosts(void**) {
  FitResult result;
  refine_case(5, 5, 5, 1.5, 13, result.kernels, result.tets);
  const std::size_t lattice = result.kernels.size();
  for (std::size_t i = 0; i < lattice; ++i) result.representative.push_back(Index(i));
  // 62 is a ghost point with the twins 125 (its position's kernel) and 126; 127 is a ghost twin of 30;
  // 40 is a lone ghost point.
  for (const std::size_t twin_of : {62, 62, 30}) {
    result.kernels.push_back(result.kernels[twin_of]);
    result.representative.push_back(Index(twin_of));
  }
  result.kernels[62].flags = result.kernels[127].flags = result.kernels[40].flags = kFlagGhostPoint;
  result.kernels[126].flags = kFlagDuplicate;
  std::vector<char> left_out(result.kernels.size());
  for (std::size_t i = 0; i < left_out.size(); ++i)
    left_out[i] = (result.kernels[i].flags & (kFlagDuplicate | kFlagGhostPoint)) != 0;
  std::vector<Kernel> expected = result.kernels;
  refine_amplitudes(expected, left_out, result.tets, 1e-3, 100, 1, 0.0, stored_matrix_budget());
  for (Kernel& k : result.kernels) k.amplitude = 0.5;  // reset by the refinement
  refine_ensemble(result, left_out, RefineSettings{});
  const std::vector<Kernel>& k = result.kernels;
  assert_true(k[125].amplitude == expected[125].amplitude && k[125].amplitude != 1.0);
  assert_true(k[126].amplitude == k[125].amplitude);
  assert_true(k[30].amplitude == expected[30].amplitude && k[30].amplitude != 1.0);
  assert_true(k[62].amplitude == 1.0 && k[127].amplitude == 1.0 && k[40].amplitude == 1.0);
  for (std::size_t i = 0; i < lattice; ++i)
    if (!left_out[i]) assert_true(k[i].amplitude == expected[i].amplitude);
  assert_true(result.refined);
}

// store_terms: twins share their position's kernel's coefficient and gradient, also where a ghost point
// comes first at the position; ghost points keep plain terms.
void test_terms_twins_and_ghosts(void**) {
  FitResult result;
  refine_case(5, 5, 5, 1.5, 17, result.kernels, result.tets);
  const std::size_t lattice = result.kernels.size();
  for (std::size_t i = 0; i < lattice; ++i) {
    result.representative.push_back(Index(i));
    const Vec3& c = result.kernels[i].center;
    result.kernels[i].value = std::sin(c.x()) + 0.5 * c.y() * c.z();
  }
  // As above: 62 a ghost point with the twins 125 (the position's kernel) and 126; 127 a ghost twin of 30.
  for (const std::size_t twin_of : {62, 62, 30}) {
    result.kernels.push_back(result.kernels[twin_of]);
    result.representative.push_back(Index(twin_of));
  }
  result.kernels[62].flags = result.kernels[127].flags = kFlagGhostPoint;
  result.kernels[126].flags = kFlagDuplicate;
  for (const Terms terms : {Terms::FirstOrder, Terms::Interpolating}) {
    store_terms(result, terms, 2);
    const std::vector<Kernel>& k = result.kernels;
    assert_true(k[125].gradient.norm() > 0.0);
    assert_true(k[126].coefficient == k[125].coefficient && k[126].gradient == k[125].gradient);
    assert_true(k[30].gradient.norm() > 0.0);
    assert_true(k[62].gradient.norm() == 0.0 && k[127].gradient.norm() == 0.0);
    assert_true(k[62].coefficient == k[62].value && k[127].coefficient == k[127].value);
  }
}

}  // namespace

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_distance_against_brute_force),
      cmocka_unit_test(test_batched_distance_is_bit_identical),
      cmocka_unit_test(test_solid_angles),
      cmocka_unit_test(test_circumcenters),
      cmocka_unit_test(test_far_circumcenter_rule),
      cmocka_unit_test(test_structured_tetrahedra),
      cmocka_unit_test(test_energy_derivatives),
      cmocka_unit_test(test_pca_box),
      cmocka_unit_test(test_algebraic_guess),
      cmocka_unit_test(test_z_curve_order),
      cmocka_unit_test(test_parallel_delaunay_identical),
      cmocka_unit_test(test_refine_matches_reference),
      cmocka_unit_test(test_refine_wide_blocks),
      cmocka_unit_test(test_refine_twins_and_ghosts),
      cmocka_unit_test(test_terms_twins_and_ghosts),
  };
  return cmocka_run_group_tests(tests, nullptr, nullptr);
}
