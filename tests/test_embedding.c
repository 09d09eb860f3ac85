/* Embedding in simulation codes, through the C ABI:
 * - egk_ensemble_set_values replaces the values and nothing else (every other kernel field bit-identical);
 * - a warm-started refit after every point moved by <= 5 % of the spacing needs <= 50 % of the cold
 *   refit's iterations for the same mean energy (within 1 %), on a curvilinear grid and on Blunt Fin;
 * - ghost (halo) points: a grid split in two blocks with a 2-plane halo gives, for every owned point,
 *   the kernel of the whole-grid fit (to 1e-12), with and without ghost splats; exporters skip ghosts. */
#include <egk/egk.h>
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <cmocka.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "../examples/common/curvilinear.h"
#include "test_util.h"

/* A curvilinear grid (i fastest), spacing about 1, at pseudo-time t. */
static void make_grid(size_t nx, size_t ny, size_t nz, double t, double* xyz, double* values) {
  size_t n = 0;
  for (size_t k = 0; k < nz; ++k)
    for (size_t j = 0; j < ny; ++j)
      for (size_t i = 0; i < nx; ++i, ++n) {
        xyz[3 * n] = (double)i + 0.3 * sin(0.5 * (double)j + t);
        xyz[3 * n + 1] = (double)j * (1.0 + 0.04 * (double)i);
        xyz[3 * n + 2] = (double)k + 0.2 * sin(0.4 * (double)i + 0.3 * (double)j);
        if (values) values[n] = sin(0.3 * xyz[3 * n]) * cos(0.2 * xyz[3 * n + 1]) + 0.1 * xyz[3 * n + 2] + t;
      }
}

static unsigned long long rng_state = 99;
static double uniform(void) { /* [0, 1) */
  rng_state ^= rng_state >> 12, rng_state ^= rng_state << 25, rng_state ^= rng_state >> 27;
  return (double)((rng_state * 2685821657736338717ULL) >> 11) / 9007199254740992.0;
}

static egk_ensemble fit_grid(const double* xyz, const double* values, size_t nx, size_t ny, size_t nz,
                             const unsigned char* ghost, egk_ensemble warm, int ghost_splats) {
  egk_context context = NULL;
  CHECK_OK(egk_context_create(&context));
  const size_t n = nx * ny * nz;
  CHECK_OK(egk_context_set_points(context, xyz, xyz + 1, xyz + 2, n, 3 * sizeof(double), EGK_ARRAY_BORROW));
  if (values) CHECK_OK(egk_context_set_values(context, values, n, 0, EGK_ARRAY_BORROW));
  CHECK_OK(egk_context_set_structured(context, nx, ny, nz));
  if (ghost) CHECK_OK(egk_context_set_ghost_points(context, ghost, n, 0, EGK_ARRAY_BORROW));
  egk_fit_options options;
  egk_fit_options_default_v2(&options);
  options.method = EGK_METHOD_LM; /* warm starts continue an LM fit */
  options.warm_start = warm;
  options.ghosts = ghost_splats;
  egk_ensemble ensemble = NULL;
  CHECK_OK(egk_fit(context, &options, &ensemble));
  egk_context_release(context);
  return ensemble;
}

static egk_kernel kernel_at(egk_ensemble e, size_t i) {
  egk_kernel k;
  k.struct_size = sizeof k;
  CHECK_OK(egk_ensemble_get_kernel(e, i, &k));
  return k;
}

static egk_fit_stats stats_of(egk_ensemble e) {
  egk_fit_stats s;
  s.struct_size = sizeof s;
  CHECK_OK(egk_ensemble_get_stats(e, &s));
  return s;
}

static void test_set_values(void** state) {
  (void)state;
  enum { NX = 10, NY = 9, NZ = 8, N = NX * NY * NZ };
  static double xyz[3 * N], values[N], fresh[2 * N];
  make_grid(NX, NY, NZ, 0.0, xyz, values);
  egk_ensemble e = fit_grid(xyz, values, NX, NY, NZ, NULL, NULL, 0);
  static egk_kernel before[N];
  for (size_t i = 0; i < N; ++i) before[i] = kernel_at(e, i);
  for (size_t i = 0; i < N; ++i) fresh[2 * i] = 100.0 + (double)i, fresh[2 * i + 1] = -1.0; /* strided */
  CHECK_OK(egk_ensemble_set_values(e, fresh, N, 2 * sizeof(double)));
  size_t new_terms = 0;
  for (size_t i = 0; i < N; ++i) {
    egk_kernel after = kernel_at(e, i);
    assert_true(after.value == 100.0 + (double)i);
    /* the terms follow the new values: 100 + i grows by 1 along x (i fastest) */
    new_terms += fabs(after.gradient[0] - before[i].gradient[0]) > 1e-3;
    after.value = before[i].value;
    assert_memory_equal(&after, &before[i], offsetof(egk_kernel, coefficient)); /* the rest bit-identical */
  }
  assert_true(new_terms > N / 2);
  /* refused calls change nothing */
  fresh[2 * (N - 1)] = NAN;
  assert_int_equal(egk_ensemble_set_values(e, fresh, N, 2 * sizeof(double)), EGK_ERROR_NONFINITE);
  assert_int_equal(egk_ensemble_set_values(e, fresh, N - 1, 0), EGK_ERROR_INVALID_ARGUMENT);
  assert_true(kernel_at(e, 0).value == 100.0);
  egk_ensemble_release(e);
}

/* Moves the kernel centres of e (an nx*ny*nz grid) smoothly by <= 5 % of the spacing. */
static void move_smoothly(egk_ensemble e, size_t nx, size_t ny, size_t nz, double* moved) {
  const size_t n = nx * ny * nz;
  double* p = malloc(3 * n * sizeof(double));
  assert_non_null(p);
  for (size_t i = 0; i < n; ++i) {
    const egk_kernel k = kernel_at(e, i);
    for (int a = 0; a < 3; ++a) p[3 * i + a] = k.center[a];
  }
  example_move_smoothly(p, nx, ny, nz, moved);
  free(p);
}

/* Cold and warm refits of moved points: iterations and mean energies. */
static void compare_warm(const char* name, egk_ensemble previous, egk_ensemble cold, egk_ensemble warm) {
  const egk_fit_stats p = stats_of(previous), c = stats_of(cold), w = stats_of(warm);
  const double ratio = (double)w.iterations / (double)c.iterations;
  const double energy_change = fabs(w.energy_mean - c.energy_mean) / c.energy_mean;
  print_message(
      "%s: iterations first fit %zu, cold refit %zu, warm refit %zu (%.1f %%); mean energy cold %.6g "
      "warm %.6g (%.3f %%); fit seconds cold %.3f warm %.3f\n",
      name, p.iterations, c.iterations, w.iterations, 100.0 * ratio, c.energy_mean, w.energy_mean,
      100.0 * energy_change, c.seconds_fit, w.seconds_fit);
  assert_true(w.iterations > 0);
  assert_true(ratio <= 0.5);
  assert_true(energy_change <= 0.01);
}

static void test_warm_start_grid(void** state) {
  (void)state;
  enum { NX = 24, NY = 20, NZ = 16, N = NX * NY * NZ };
  static double xyz[3 * N], moved[3 * N];
  make_grid(NX, NY, NZ, 0.0, xyz, NULL);
  egk_ensemble first = fit_grid(xyz, NULL, NX, NY, NZ, NULL, NULL, 0);
  move_smoothly(first, NX, NY, NZ, moved);
  egk_ensemble cold = fit_grid(moved, NULL, NX, NY, NZ, NULL, NULL, 0);
  egk_ensemble warm = fit_grid(moved, NULL, NX, NY, NZ, NULL, first, 0);
  compare_warm("curvilinear grid 24x20x16, smooth motion", first, cold, warm);
  egk_ensemble_release(cold), egk_ensemble_release(warm);
  /* independent random jitter of every point (<= 5 % of the spacing, about 1) */
  for (size_t v = 0; v < 3 * N; ++v) moved[v] = xyz[v] + 0.05 / sqrt(3.0) * (2.0 * uniform() - 1.0);
  cold = fit_grid(moved, NULL, NX, NY, NZ, NULL, NULL, 0);
  warm = fit_grid(moved, NULL, NX, NY, NZ, NULL, first, 0);
  compare_warm("curvilinear grid 24x20x16, random jitter", first, cold, warm);
  egk_ensemble_release(cold), egk_ensemble_release(warm);
  /* A stale warm start (the kernels of the grid scaled by 3, so every warm kernel is 3x too large) fits
   * every point worse than its PCA guess: each point is fitted as if cold, bit for bit. */
  for (size_t v = 0; v < 3 * N; ++v) moved[v] = 3.0 * xyz[v];
  egk_ensemble stale = fit_grid(moved, NULL, NX, NY, NZ, NULL, NULL, 0);
  cold = fit_grid(xyz, NULL, NX, NY, NZ, NULL, NULL, 0);
  warm = fit_grid(xyz, NULL, NX, NY, NZ, NULL, stale, 0);
  for (size_t i = 0; i < N; ++i) {
    const egk_kernel a = kernel_at(cold, i), b = kernel_at(warm, i);
    assert_memory_equal(&a, &b, sizeof a);
  }
  assert_int_equal(stats_of(cold).iterations, stats_of(warm).iterations);
  egk_ensemble_release(stale);
  /* a warm start with another point count is refused */
  egk_context context = NULL;
  CHECK_OK(egk_context_create(&context));
  CHECK_OK(egk_context_set_points(context, moved, moved + 1, moved + 2, N - 1, 24, EGK_ARRAY_BORROW));
  egk_fit_options options;
  egk_fit_options_default_v2(&options);
  options.method = EGK_METHOD_LM;
  options.warm_start = first;
  egk_ensemble none = NULL;
  assert_int_equal(egk_fit(context, &options, &none), EGK_ERROR_INVALID_ARGUMENT);
  assert_null(none);
  egk_context_release(context);
  egk_ensemble_release(first), egk_ensemble_release(cold), egk_ensemble_release(warm);
}

static void test_warm_start_blunt_fin(void** state) {
  (void)state;
  const char* dir = getenv("EGK_DATA_DIR");
  char xyz_path[1024], q_path[1024];
  snprintf(xyz_path, sizeof xyz_path, "%s/bluntfinxyz.bin", dir ? dir : "../shared/data");
  snprintf(q_path, sizeof q_path, "%s/bluntfinq.bin", dir ? dir : "../shared/data");
  if (access(xyz_path, R_OK) != 0) skip();
  egk_context context = NULL;
  CHECK_OK(egk_context_create(&context));
  egk_read_options read;
  egk_read_options_default(&read);
  read.aux_path = q_path;
  CHECK_OK(egk_read_file(context, xyz_path, &read));
  size_t n = 0;
  int has_values = 0, has_cells = 0;
  CHECK_OK(egk_context_get_info(context, &n, &has_values, &has_cells));
  egk_fit_options options;
  egk_fit_options_default_v2(&options);
  options.method = EGK_METHOD_LM; /* warm starts continue an LM fit */
  egk_ensemble first = NULL, cold = NULL, warm = NULL;
  CHECK_OK(egk_fit(context, &options, &first));
  /* Move every point by <= 5 % of its spacing (the distance to its nearest grid neighbour) along a smooth
   * field, as a deforming simulation grid moves. */
  double* moved = malloc(3 * n * sizeof(double));
  assert_non_null(moved);
  move_smoothly(first, 40, 32, 32, moved);
  egk_context moved_context = NULL;
  CHECK_OK(egk_context_create(&moved_context));
  CHECK_OK(egk_context_set_points(moved_context, moved, moved + 1, moved + 2, n, 24, EGK_ARRAY_BORROW));
  CHECK_OK(egk_context_set_structured(moved_context, 40, 32, 32));
  CHECK_OK(egk_fit(moved_context, &options, &cold));
  options.warm_start = first;
  CHECK_OK(egk_fit(moved_context, &options, &warm));
  compare_warm("Blunt Fin (cells)", first, cold, warm);
  egk_ensemble_release(first), egk_ensemble_release(cold), egk_ensemble_release(warm);
  egk_context_release(moved_context);
  egk_context_release(context);
  free(moved);
}

/* Block [k0, k1) of planes of the grid, as its own structured grid. */
static void test_ghost_points(void** state) {
  (void)state;
  enum { NX = 9, NY = 8, NZ = 14, N = NX * NY * NZ, PLANE = NX * NY };
  static double xyz[3 * N], values[N];
  make_grid(NX, NY, NZ, 0.3, xyz, values);
  for (int splats = 0; splats <= 1; ++splats) {
    egk_ensemble whole = fit_grid(xyz, values, NX, NY, NZ, NULL, NULL, splats);
    /* Two blocks: owned planes [0, 7) and [7, 14); halo 2 planes; each block starts at an even plane so
     * that the structured 5-tetrahedra split alternates as in the whole grid. */
    const size_t owned[2][2] = {{0, 7}, {7, 14}}, block[2][2] = {{0, 9}, {4, 14}};
    double worst = 0.0;
    size_t compared = 0;
    for (int b = 0; b < 2; ++b) {
      const size_t k0 = block[b][0], nzb = block[b][1] - block[b][0], nb = nzb * PLANE;
      unsigned char* ghost = malloc(nb);
      assert_non_null(ghost);
      for (size_t v = 0; v < nb; ++v) {
        const size_t k = k0 + v / PLANE;
        ghost[v] = k < owned[b][0] || k >= owned[b][1];
      }
      egk_ensemble part =
          fit_grid(xyz + 3 * k0 * PLANE, values + k0 * PLANE, NX, NY, nzb, ghost, NULL, splats);
      const egk_fit_stats s = stats_of(part);
      assert_int_equal(s.ghost_points, nb - (owned[b][1] - owned[b][0]) * PLANE);
      for (size_t v = 0; v < nb; ++v) {
        const egk_kernel k = kernel_at(part, v);
        if (ghost[v]) {
          assert_true(k.flags & EGK_KERNEL_GHOST_POINT);
          continue;
        }
        const egk_kernel ref = kernel_at(whole, k0 * PLANE + v);
        const double* a = &k.center[0];
        const double* r = &ref.center[0];
        for (size_t f = 0; f < 29; ++f) /* center, value, rotation, axes, quadric, 3 energies, radius */
          worst = fmax(worst, fabs(a[f] - r[f]) / fmax(1.0, fabs(r[f])));
        assert_int_equal(k.flags, ref.flags);
        assert_int_equal(k.guide_count, ref.guide_count);
        ++compared;
      }
      /* exporters skip the ghosts: a PLY has one vertex per owned point */
      char path[1200], line[256];
      snprintf(path, sizeof path, "%s/ghost_block_%d.ply", test_tmp_dir(), b);
      CHECK_OK(egk_export_file(part, path, NULL));
      FILE* f = fopen(path, "rb");
      assert_non_null(f);
      size_t vertices = 0;
      while (fgets(line, sizeof line, f))
        if (sscanf(line, "element vertex %zu", &vertices) == 1) break;
      fclose(f);
      assert_int_equal(vertices, (owned[b][1] - owned[b][0]) * PLANE);
      free(ghost);
      egk_ensemble_release(part);
    }
    print_message(
        "ghost points (ghost splats %d): %zu owned kernels, largest relative difference to the "
        "whole-grid fit %.3g\n",
        splats, compared, worst);
    assert_int_equal(compared, N);
    assert_true(worst <= 1e-12);
    egk_ensemble_release(whole);
  }
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_set_values),
      cmocka_unit_test(test_warm_start_grid),
      cmocka_unit_test(test_warm_start_blunt_fin),
      cmocka_unit_test(test_ghost_points),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
