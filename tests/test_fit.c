/* Fitting through the C ABI: lattices with closed-form kernels, scattered points (LM against PRAXIS),
 * thread independence, strides, duplicates, and every bad call. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <cmocka.h>

#include "test_util.h"

/* A rectilinear lattice n^3 with spacings h, rotated by r (row-major) and shifted. */
typedef struct lattice {
  int n;
  double* xyz; /* interleaved */
} lattice;

static lattice make_lattice(int n, const double h[3], const double r[9]) {
  lattice l = {n, malloc(sizeof(double) * 3 * n * n * n)};
  size_t p = 0;
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i, ++p) {
        const double local[3] = {h[0] * i, h[1] * j, h[2] * k};
        for (int a = 0; a < 3; ++a)
          l.xyz[3 * p + a] = 0.25 + r[3 * a] * local[0] + r[3 * a + 1] * local[1] + r[3 * a + 2] * local[2];
      }
  return l;
}

static egk_ensemble fit_lattice(const lattice* l, egk_topology topology, egk_method method, int compact) {
  egk_context context = NULL;
  CHECK_OK(egk_context_create(&context));
  const size_t count = (size_t)l->n * l->n * l->n;
  CHECK_OK(egk_context_set_points(context, l->xyz, l->xyz + 1, l->xyz + 2, count, 3 * sizeof(double),
                                  EGK_ARRAY_BORROW));
  CHECK_OK(egk_context_set_structured(context, l->n, l->n, l->n));
  egk_fit_options options;
  CHECK_OK(egk_fit_options_default_v2(&options));
  options.topology = topology;
  options.method = method;
  options.compact = compact;
  egk_ensemble ensemble = NULL;
  CHECK_OK(egk_fit(context, &options, &ensemble));
  egk_context_release(context); /* the ensemble outlives its context */
  return ensemble;
}

/* Interior kernels of the lattice have semi-axes sqrt(3)/2 h along the lattice axes (columns of r), times
 * growth. */
static void check_lattice_kernels(const lattice* l, egk_ensemble ensemble, const double h[3],
                                  const double r[9], double growth) {
  const int n = l->n;
  /* expected semi-axes, descending, and which lattice axis each belongs to */
  int order[3] = {0, 1, 2};
  for (int a = 0; a < 3; ++a)
    for (int b = a + 1; b < 3; ++b)
      if (h[order[b]] > h[order[a]]) {
        int t = order[a];
        order[a] = order[b];
        order[b] = t;
      }
  size_t checked = 0;
  for (int k = 1; k < n - 1; ++k)
    for (int j = 1; j < n - 1; ++j)
      for (int i = 1; i < n - 1; ++i) {
        const egk_kernel kernel = test_kernel(ensemble, (size_t)i + n * (j + (size_t)n * k));
        assert_false(kernel.flags & EGK_KERNEL_BOUNDARY);
        for (int a = 0; a < 3; ++a) {
          const double expected = growth * sqrt(3.0) / 2.0 * h[order[a]];
          if (fabs(kernel.axes[a] - expected) > 1e-6 * expected)
            fail_msg("kernel (%d,%d,%d) axis %d = %.12g, expected %.12g", i, j, k, a, kernel.axes[a],
                     expected);
          if (h[0] != h[1] || h[1] != h[2]) { /* distinct axes: the direction is determined */
            double dot = 0;
            for (int c = 0; c < 3; ++c) dot += kernel.rotation[3 * c + a] * r[3 * c + order[a]];
            if (fabs(fabs(dot) - 1.0) > 1e-6)
              fail_msg("kernel (%d,%d,%d) axis %d off the lattice axis: %.12g", i, j, k, a, dot);
          }
        }
        assert_true(kernel.energy < 1e-12);
        ++checked;
      }
  assert_int_equal(checked, (size_t)(n - 2) * (n - 2) * (n - 2));
}

static void test_cubic_lattice_spheres(void** state) {
  (void)state;
  const double h[3] = {1, 1, 1}, identity[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  lattice l = make_lattice(9, h, identity);
  /* Under valgrind the lattices use their cells only: CGAL's filters need directed rounding, which valgrind
   * does not emulate, and the Delaunay triangulation of cospherical lattice points can loop there. */
  for (int topology = test_under_valgrind() ? EGK_TOPOLOGY_CELLS : EGK_TOPOLOGY_DELAUNAY;
       topology <= EGK_TOPOLOGY_CELLS; ++topology) {
    egk_ensemble ensemble = fit_lattice(&l, (egk_topology)topology, EGK_METHOD_LM, 0);
    check_lattice_kernels(&l, ensemble, h, identity, 1.0);
    egk_ensemble_release(ensemble);
  }
  /* Compact kernels (the default on the Delaunay topology) are the paper's grown by 1.3: here within 3 d8
   * (d8 = sqrt 2) and within the hull's margin (no interior kernel is flattened). */
  if (!test_under_valgrind()) {
    egk_ensemble ensemble = fit_lattice(&l, EGK_TOPOLOGY_DELAUNAY, EGK_METHOD_PCA, 1);
    check_lattice_kernels(&l, ensemble, h, identity, 1.3);
    egk_ensemble_release(ensemble);
  }
  free(l.xyz);
}

static void test_rotated_rectilinear_lattice(void** state) {
  (void)state;
  const double h[3] = {1, 2, 4};
  double r[9];
  test_rotation(0.9, 0.3, -0.2, 0.25, r);
  lattice l = make_lattice(8, h, r);
  for (int topology = test_under_valgrind() ? EGK_TOPOLOGY_CELLS : EGK_TOPOLOGY_DELAUNAY;
       topology <= EGK_TOPOLOGY_CELLS; ++topology)
    for (int method = EGK_METHOD_LM; method <= EGK_METHOD_PCA; ++method) {
      egk_ensemble ensemble = fit_lattice(&l, (egk_topology)topology, (egk_method)method, 0);
      check_lattice_kernels(&l, ensemble, h, r, 1.0);
      /* The PCA guess is the exact minimum in these cells: the minimiser finding nothing lower is no
       * failure, so no kernel is counted as a fallback. */
      egk_fit_stats stats;
      stats.struct_size = sizeof stats;
      CHECK_OK(egk_ensemble_get_stats(ensemble, &stats));
      if (stats.fallbacks != 0)
        fail_msg("method %d: %zu fallbacks on a rectilinear lattice", method, stats.fallbacks);
      egk_ensemble_release(ensemble);
    }
  free(l.xyz);
}

/* ---- scattered points ---------------------------------------------------------------------- */
static egk_ensemble fit_points(const double* xyz, size_t count, egk_method method, unsigned threads) {
  egk_context context = NULL;
  CHECK_OK(egk_context_create(&context));
  CHECK_OK(
      egk_context_set_points(context, xyz, xyz + 1, xyz + 2, count, 3 * sizeof(double), EGK_ARRAY_BORROW));
  egk_fit_options options;
  CHECK_OK(egk_fit_options_default_v2(&options));
  options.method = method;
  options.threads = threads;
  egk_ensemble ensemble = NULL;
  CHECK_OK(egk_fit(context, &options, &ensemble));
  egk_context_release(context);
  return ensemble;
}

static double* random_points(size_t count, unsigned long long seed) {
  double* xyz = malloc(sizeof(double) * 3 * count);
  for (size_t i = 0; i < 3 * count; ++i) xyz[i] = test_random(&seed);
  return xyz;
}

static void check_valid_kernel(const egk_kernel* k, double axis_bound) {
  for (int a = 0; a < 3; ++a) {
    assert_true(isfinite(k->axes[a]) && k->axes[a] > 0.0);
    assert_true(k->axes[a] <= axis_bound * k->guide_radius * (1 + 1e-9));
  }
  assert_true(k->axes[0] >= k->axes[1] && k->axes[1] >= k->axes[2]);
  /* R orthonormal with det +1 */
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      double dot = 0;
      for (int c = 0; c < 3; ++c) dot += k->rotation[3 * c + i] * k->rotation[3 * c + j];
      assert_true(fabs(dot - (i == j)) < 1e-9);
    }
  const double* r = k->rotation;
  const double det = r[0] * (r[4] * r[8] - r[5] * r[7]) - r[1] * (r[3] * r[8] - r[5] * r[6]) +
                     r[2] * (r[3] * r[7] - r[4] * r[6]);
  assert_true(fabs(det - 1.0) < 1e-9);
  /* Q = R diag(1/a^2) R^T */
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      double q = 0;
      for (int a = 0; a < 3; ++a) q += r[3 * i + a] * r[3 * j + a] / (k->axes[a] * k->axes[a]);
      assert_true(fabs(q - k->quadric[3 * i + j]) <= 1e-9 * fabs(q) + 1e-9 / (k->axes[2] * k->axes[2]));
    }
  assert_true(isfinite(k->energy) && k->energy >= 0.0);
  assert_true(k->energy <= k->initial_energy * (1 + 1e-12) + 1e-300); /* never worse than the PCA guess */
  assert_true(k->paper_energy <= k->energy * (1 + 1e-12) + 1e-300);   /* the penalty is >= 0 */
}

static void test_scattered_lm_against_praxis(void** state) {
  (void)state;
  const size_t count = test_under_valgrind() ? 2000 : 10000;
  double* xyz = random_points(count, 12345);
  egk_ensemble lm = fit_points(xyz, count, EGK_METHOD_LM, 0);
  egk_ensemble praxis = fit_points(xyz, count, EGK_METHOD_PRAXIS, 0);
  egk_fit_options defaults;
  egk_fit_options_default_v2(&defaults);
  size_t lm_worse = 0;
  for (size_t i = 0; i < count; ++i) {
    const egk_kernel a = test_kernel(lm, i), b = test_kernel(praxis, i);
    check_valid_kernel(&a, defaults.axis_bound);
    check_valid_kernel(&b, defaults.axis_bound);
    if (a.energy > 1.01 * b.energy) ++lm_worse;
  }
  print_message("lm energy > 1.01 x praxis energy for %zu of %zu points\n", lm_worse, count);
  assert_true(lm_worse <= count / 100);
  egk_ensemble_release(lm);
  egk_ensemble_release(praxis);
  free(xyz);
}

static void assert_same_ensembles(egk_ensemble a, egk_ensemble b) {
  size_t na = 0, nb = 0;
  CHECK_OK(egk_ensemble_count(a, &na));
  CHECK_OK(egk_ensemble_count(b, &nb));
  assert_int_equal(na, nb);
  for (size_t i = 0; i < na; ++i) {
    const egk_kernel ka = test_kernel(a, i), kb = test_kernel(b, i);
    assert_memory_equal(&ka, &kb, sizeof ka);
  }
}

static void test_threads_identical(void** state) {
  (void)state;
  const size_t count = test_under_valgrind() ? 300 : 3000;
  double* xyz = random_points(count, 777);
  for (int method = EGK_METHOD_LM; method <= EGK_METHOD_PRAXIS; ++method) {
    egk_ensemble one = fit_points(xyz, count, (egk_method)method, 1);
    egk_ensemble two = fit_points(xyz, count, (egk_method)method, 2);
    egk_ensemble three = fit_points(xyz, count, (egk_method)method, 3);
    assert_int_equal(test_stats(one).threads, 1);
    assert_int_equal(test_stats(two).threads, 2);
    assert_same_ensembles(one, two);
    assert_same_ensembles(one, three);
    egk_ensemble_release(one);
    egk_ensemble_release(two);
    egk_ensemble_release(three);
  }
  free(xyz);
}

static void test_strides_and_copies(void** state) {
  (void)state;
  const size_t count = 500;
  double* xyz = random_points(count, 99);
  double* soa = malloc(sizeof(double) * 3 * count);
  for (size_t i = 0; i < count; ++i)
    for (int a = 0; a < 3; ++a) soa[a * count + i] = xyz[3 * i + a];
  egk_ensemble interleaved = fit_points(xyz, count, EGK_METHOD_LM, 2);

  egk_context context = NULL;
  CHECK_OK(egk_context_create(&context));
  CHECK_OK(egk_context_set_points(context, soa, soa + count, soa + 2 * count, count, 0, EGK_ARRAY_COPY));
  memset(soa, 0, sizeof(double) * 3 * count); /* a copied array may be reused at once */
  egk_fit_options options;
  egk_fit_options_default_v2(&options);
  options.method = EGK_METHOD_LM;
  egk_ensemble separate = NULL;
  CHECK_OK(egk_fit(context, &options, &separate));
  assert_same_ensembles(interleaved, separate);
  egk_context_release(context);
  egk_ensemble_release(interleaved);
  egk_ensemble_release(separate);
  free(xyz);
  free(soa);
}

static void test_duplicates_share_kernels(void** state) {
  (void)state;
  const size_t count = 400;
  double* xyz = random_points(count + 2, 5);
  /* points count and count+1 repeat points 10 and 20 */
  for (int a = 0; a < 3; ++a)
    xyz[3 * count + a] = xyz[3 * 10 + a], xyz[3 * (count + 1) + a] = xyz[3 * 20 + a];
  double values[402];
  for (size_t i = 0; i < count + 2; ++i) values[i] = (double)i;
  egk_context context = NULL;
  CHECK_OK(egk_context_create(&context));
  CHECK_OK(egk_context_set_points(context, xyz, xyz + 1, xyz + 2, count + 2, 24, EGK_ARRAY_BORROW));
  CHECK_OK(egk_context_set_values(context, values, count + 2, 0, EGK_ARRAY_BORROW));
  egk_fit_options options;
  egk_fit_options_default_v2(&options);
  egk_ensemble ensemble = NULL;
  CHECK_OK(egk_fit(context, &options, &ensemble));
  const egk_fit_stats stats = test_stats(ensemble);
  assert_int_equal(stats.points, count + 2);
  assert_int_equal(stats.unique_points, count);
  const egk_kernel original = test_kernel(ensemble, 10), twin = test_kernel(ensemble, count);
  assert_false(original.flags & EGK_KERNEL_DUPLICATE);
  assert_true(twin.flags & EGK_KERNEL_DUPLICATE);
  assert_memory_equal(original.axes, twin.axes, sizeof original.axes);
  assert_memory_equal(original.rotation, twin.rotation, sizeof original.rotation);
  assert_true(original.value == 10.0 && twin.value == (double)count); /* each keeps its own value */
  egk_ensemble_release(ensemble);
  egk_context_release(context);
  free(xyz);
}

static void test_structured_counts_through_abi(void** state) {
  (void)state;
  const size_t dims[2][4] = {{40, 32, 32, 187395}, {57, 33, 25, 215040}};
  for (int d = 0; d < 2; ++d) {
    const size_t nx = dims[d][0], ny = dims[d][1], nz = dims[d][2], n = nx * ny * nz;
    double* xyz = malloc(sizeof(double) * 3 * n);
    for (size_t p = 0; p < n; ++p) {
      const size_t i = p % nx, j = (p / nx) % ny, k = p / (nx * ny);
      xyz[3 * p] = (double)i + 0.1 * sin((double)j), xyz[3 * p + 1] = (double)j,
              xyz[3 * p + 2] = (double)k * 1.5;
    }
    egk_context context = NULL;
    CHECK_OK(egk_context_create(&context));
    CHECK_OK(egk_context_set_points(context, xyz, xyz + 1, xyz + 2, n, 24, EGK_ARRAY_BORROW));
    CHECK_OK(egk_context_set_structured(context, nx, ny, nz));
    egk_fit_options options;
    egk_fit_options_default_v2(&options);
    options.method = EGK_METHOD_PCA;
    options.topology = EGK_TOPOLOGY_CELLS;
    egk_ensemble ensemble = NULL;
    CHECK_OK(egk_fit(context, &options, &ensemble));
    const egk_fit_stats stats = test_stats(ensemble);
    assert_int_equal(stats.tetrahedra, dims[d][3]);
    assert_int_equal(stats.topology, EGK_TOPOLOGY_CELLS);
    egk_ensemble_release(ensemble);
    egk_context_release(context);
    free(xyz);
  }
}

/* ---- bad calls --------------------------------------------------------------------------- */
static int callback_calls;
static void count_errors(void* user, egk_status status, const char* message) {
  (void)user;
  (void)status;
  (void)message;
  ++callback_calls;
}

/* egk_fit on the given points must fail with `expected`, a message, and no ensemble. */
static void expect_fit_failure(const double* xyz, size_t count, const egk_fit_options* options,
                               egk_status expected) {
  egk_context context = NULL;
  CHECK_OK(egk_context_create(&context));
  CHECK_OK(egk_context_set_points(context, xyz, xyz + 1, xyz + 2, count, 24, EGK_ARRAY_BORROW));
  egk_fit_options defaults;
  egk_fit_options_default_v2(&defaults);
  egk_ensemble ensemble = NULL;
  const egk_status status = egk_fit(context, options ? options : &defaults, &ensemble);
  if (status != expected)
    fail_msg("expected %s, got %s (%s)", egk_status_string(expected), egk_status_string(status),
             egk_last_error_message());
  assert_null(ensemble);
  assert_true(strlen(egk_last_error_message()) > 0);
  egk_context_release(context);
}

static int cancel_at_fit(void* user, egk_phase phase, double fraction) {
  (void)fraction;
  ++*(int*)user;
  return phase == EGK_PHASE_FIT;
}

static void test_bad_calls(void** state) {
  (void)state;
  callback_calls = 0;
  CHECK_OK(egk_set_error_callback(count_errors, NULL));
  double xyz[3 * 200];
  unsigned long long seed = 3;
  for (int i = 0; i < 3 * 200; ++i) xyz[i] = test_random(&seed);

  expect_fit_failure(xyz, 3, NULL, EGK_ERROR_TOO_FEW_POINTS);
  double same[3 * 6];
  for (int i = 0; i < 18; ++i) same[i] = (double)(i % 3); /* 6 copies of one point */
  expect_fit_failure(same, 6, NULL, EGK_ERROR_TOO_FEW_POINTS);
  double flat[3 * 200];
  memcpy(flat, xyz, sizeof flat);
  for (int i = 0; i < 200; ++i)
    flat[3 * i + 2] = 0.5 * flat[3 * i] - 0.25 * flat[3 * i + 1] + 1.0; /* one plane */
  /* Valgrind does not emulate directed rounding, which CGAL's interval filters need: on these nearly
   * coplanar points (the plane is rounded) CGAL's point location loops under valgrind only. The case
   * runs natively and under ASan; docs/reliability.md. */
  if (!test_under_valgrind()) expect_fit_failure(flat, 200, NULL, EGK_ERROR_DEGENERATE);
  for (int i = 0; i < 200; ++i) flat[3 * i + 1] = flat[3 * i + 2] = 2.0 * flat[3 * i]; /* one line */
  expect_fit_failure(flat, 200, NULL, EGK_ERROR_DEGENERATE);
  double bad[3 * 200];
  memcpy(bad, xyz, sizeof bad);
  bad[3 * 17 + 1] = NAN;
  expect_fit_failure(bad, 200, NULL, EGK_ERROR_NONFINITE);
  bad[3 * 17 + 1] = INFINITY;
  expect_fit_failure(bad, 200, NULL, EGK_ERROR_NONFINITE);

  egk_fit_options options;
  egk_fit_options_default_v2(&options);
  options.struct_size = sizeof options + 8; /* a newer library's struct */
  expect_fit_failure(xyz, 200, &options, EGK_ERROR_STRUCT_SIZE);
  egk_fit_options_default_v2(&options);
  options.far_factor = 0.0;
  expect_fit_failure(xyz, 200, &options, EGK_ERROR_INVALID_ARGUMENT);
  egk_fit_options_default_v2(&options);
  options.axis_bound = 0.5;
  expect_fit_failure(xyz, 200, &options, EGK_ERROR_INVALID_ARGUMENT);
  egk_fit_options_default_v2(&options);
  options.method = (egk_method)7;
  expect_fit_failure(xyz, 200, &options, EGK_ERROR_INVALID_ARGUMENT);
  egk_fit_options_default_v2(&options);
  options.topology = EGK_TOPOLOGY_CELLS; /* no cells given */
  expect_fit_failure(xyz, 200, &options, EGK_ERROR_INVALID_ARGUMENT);
  int calls = 0;
  egk_fit_options_default_v2(&options);
  options.progress = cancel_at_fit;
  options.progress_user_data = &calls;
  expect_fit_failure(xyz, 200, &options, EGK_ERROR_CANCELLED);
  assert_true(calls >= 1);

  /* NULL handles and pointers */
  egk_ensemble ensemble = NULL;
  assert_int_equal(egk_context_create(NULL), EGK_ERROR_NULL_POINTER);
  assert_int_equal(egk_fit(NULL, &options, &ensemble), EGK_ERROR_NULL_POINTER);
  assert_int_equal(egk_context_set_points(NULL, xyz, xyz, xyz, 1, 0, EGK_ARRAY_COPY), EGK_ERROR_NULL_POINTER);
  assert_int_equal(egk_ensemble_count(NULL, NULL), EGK_ERROR_NULL_POINTER);
  egk_kernel kernel;
  kernel.struct_size = sizeof kernel;
  assert_int_equal(egk_ensemble_get_kernel(NULL, 0, &kernel), EGK_ERROR_NULL_POINTER);
  assert_int_equal(egk_fit_options_default_v2(NULL), EGK_ERROR_NULL_POINTER);
  egk_context_release(NULL);
  egk_ensemble_release(NULL);

  egk_context context = NULL;
  CHECK_OK(egk_context_create(&context));
  assert_int_equal(egk_context_set_points(context, NULL, xyz, xyz, 10, 0, EGK_ARRAY_COPY),
                   EGK_ERROR_NULL_POINTER);
  CHECK_OK(egk_context_set_points(context, xyz, xyz + 1, xyz + 2, 200, 24, EGK_ARRAY_BORROW));
  double values[10] = {0};
  assert_int_equal(egk_context_set_values(context, values, 10, 0, EGK_ARRAY_COPY),
                   EGK_ERROR_INVALID_ARGUMENT);
  double nan_values[200];
  for (int i = 0; i < 200; ++i) nan_values[i] = i == 50 ? NAN : 1.0;
  CHECK_OK(egk_context_set_values(context, nan_values, 200, 0, EGK_ARRAY_BORROW));
  egk_fit_options_default_v2(&options);
  assert_int_equal(egk_fit(context, &options, &ensemble), EGK_ERROR_NONFINITE);
  const int64_t tets[8] = {0, 1, 2, 3, 0, 1, 2, 200};
  assert_int_equal(egk_context_set_tetrahedra(context, tets, 2, EGK_ARRAY_COPY), EGK_ERROR_OUT_OF_RANGE);
  assert_int_equal(egk_context_set_structured(context, 5, 5, 5), EGK_ERROR_INVALID_ARGUMENT);
  kernel.struct_size = 3;

  /* a good fit, then calls after release */
  CHECK_OK(egk_context_set_points(context, xyz, xyz + 1, xyz + 2, 200, 24, EGK_ARRAY_BORROW));
  CHECK_OK(egk_fit(context, &options, &ensemble));
  assert_int_equal(egk_ensemble_get_kernel(ensemble, 0, &kernel), EGK_ERROR_STRUCT_SIZE);
  kernel.struct_size = sizeof kernel;
  assert_int_equal(egk_ensemble_get_kernel(ensemble, 200, &kernel), EGK_ERROR_OUT_OF_RANGE);
  egk_ensemble_release(ensemble);
  size_t count = 0;
  assert_int_equal(egk_ensemble_count(ensemble, &count), EGK_ERROR_INVALID_ARGUMENT);
  egk_ensemble_release(ensemble); /* a second release is refused quietly */
  egk_context_release(context);
  assert_int_equal(egk_fit(context, &options, &ensemble), EGK_ERROR_INVALID_ARGUMENT);

  assert_true(callback_calls >= 20);
  CHECK_OK(egk_set_error_callback(NULL, NULL));
  assert_string_equal(egk_status_string(EGK_ERROR_CANCELLED), "cancelled");
  assert_int_equal(egk_version(), EGK_VERSION_NUMBER);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_cubic_lattice_spheres),
      cmocka_unit_test(test_rotated_rectilinear_lattice),
      cmocka_unit_test(test_scattered_lm_against_praxis),
      cmocka_unit_test(test_threads_identical),
      cmocka_unit_test(test_strides_and_copies),
      cmocka_unit_test(test_duplicates_share_kernels),
      cmocka_unit_test(test_structured_counts_through_abi),
      cmocka_unit_test(test_bad_calls),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
