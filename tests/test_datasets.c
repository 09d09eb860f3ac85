/* The paper's datasets (../shared/data) through the C ABI: PLOT3D read, both topologies, default
 * energy: the kernels stay compact (largest semi-axis <= 2 x largest guide distance for >= 99.9 %), and
 * the fast path (default tolerance 1e-6, LM stopping on the Gauss-Newton model's promise) matches the
 * reference path (tolerance 1e-12, the same 100-iteration cap): per-point energies within 1 % for >= 99 %
 * of the points, mean energies within 1 %. (Raising the reference's cap to 400 changes which points
 * reach it: Combustion/Delaunay then matches for 98.6 % only, for every tolerance down to 1e-11.)
 * Exits 77 (ctest: skipped, and says so) where the data folder is absent. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <cmocka.h>
#include <math.h>
#include <unistd.h>

#include "test_util.h"

static char data_dir[1024];

typedef struct dataset {
  const char* xyz;
  const char* q;
  size_t points, unique_points, cell_tets;
} dataset;

static const dataset kDatasets[2] = {
    {"bluntfinxyz.bin", "bluntfinq.bin", 40960, 40921, 187395},
    {"combxyz.bin", "combq.bin", 47025, 47025, 215040},
};

static void check_dataset(const dataset* d) {
  char xyz[1200], q[1200];
  snprintf(xyz, sizeof xyz, "%s/%s", data_dir, d->xyz);
  snprintf(q, sizeof q, "%s/%s", data_dir, d->q);
  egk_context context = NULL;
  CHECK_OK(egk_context_create(&context));
  egk_read_options read;
  egk_read_options_default(&read);
  read.aux_path = q;
  CHECK_OK(egk_read_file(context, xyz, &read));
  /* Under valgrind: the cells fit and its checks only (the Delaunay fit and the tolerance-1e-12 reference
   * run the same code for ~25 more minutes there; they run natively and under ASan). */
  const int quick = test_under_valgrind();
  for (int topology = quick ? EGK_TOPOLOGY_CELLS : EGK_TOPOLOGY_DELAUNAY; topology <= EGK_TOPOLOGY_CELLS;
       ++topology) {
    egk_fit_options options;
    egk_fit_options_default_v2(&options);
    options.topology = (egk_topology)topology;
    options.method = EGK_METHOD_LM; /* its fast path against its reference path */
    /* the fit alone: its shapes and stopping rule are what is checked */
    options.ghosts = 0, options.refine = 0, options.terms = EGK_TERMS_PLAIN;
    egk_ensemble ensemble = NULL;
    CHECK_OK(egk_fit(context, &options, &ensemble));
    const egk_fit_stats s = test_stats(ensemble);
    assert_int_equal(s.points, d->points);
    assert_int_equal(s.unique_points, d->unique_points);
    if (topology == EGK_TOPOLOGY_CELLS) assert_int_equal(s.tetrahedra, d->cell_tets);
    size_t compact = 0, kernels = 0, bounded = 0;
    double density_min = 1e300, density_max = -1e300;
    for (size_t i = 0; i < s.points; ++i) {
      const egk_kernel k = test_kernel(ensemble, i);
      for (int a = 0; a < 3; ++a) assert_true(isfinite(k.axes[a]) && k.axes[a] > 0);
      assert_true(k.axes[0] <= options.axis_bound * k.guide_radius * (1 + 1e-9) ||
                  (k.flags & EGK_KERNEL_DEGENERATE));
      if (k.value < density_min) density_min = k.value;
      if (k.value > density_max) density_max = k.value;
      if (k.flags & EGK_KERNEL_DUPLICATE) continue;
      ++kernels;
      compact += k.axes[0] <= 2.0 * k.guide_radius;
      bounded += (k.flags & EGK_KERNEL_BOUNDED) != 0;
    }
    assert_int_equal(bounded, s.bounded);
    print_message(
        "%s %s: %zu of %zu kernels within 2x guide radius (%.4f %%), bounded %zu, density [%g, %g]\n", d->xyz,
        topology == EGK_TOPOLOGY_CELLS ? "cells" : "delaunay", compact, kernels,
        100.0 * (double)compact / (double)kernels, s.bounded, density_min, density_max);
    /* Compact kernels (the Delaunay default) are the fitted ones grown by 1.3 within 3 d8 (test_scattered
     * checks d8 against brute force); the cells' kernels keep within 2x their guide radius. */
    if (topology == EGK_TOPOLOGY_CELLS)
      assert_true((double)compact >= 0.999 * (double)kernels);
    else
      assert_int_equal(s.oversized, 0);
    assert_true(density_min > 0.0 && density_max < 10.0); /* density (q array 0), not momentum */

    if (quick) {
      egk_ensemble_release(ensemble);
      continue;
    }
    egk_fit_options reference_options = options;
    reference_options.tolerance = 1e-12; /* same iteration cap: the stopping rule is what is compared */
    egk_ensemble reference = NULL;
    CHECK_OK(egk_fit(context, &reference_options, &reference));
    const egk_fit_stats r = test_stats(reference);
    size_t close = 0, compared = 0;
    for (size_t i = 0; i < s.points; ++i) {
      const egk_kernel fast = test_kernel(ensemble, i), slow = test_kernel(reference, i);
      if (fast.flags & EGK_KERNEL_DUPLICATE) continue;
      ++compared;
      close += fabs(fast.energy - slow.energy) <= 0.01 * fabs(slow.energy) + 1e-300;
    }
    const double mean_change = fabs(s.energy_mean - r.energy_mean) / r.energy_mean;
    print_message(
        "%s %s: fast vs reference path: %.3f %% of per-point energies within 1 %%, mean energy %.6g vs "
        "%.6g (%.4f %%), %.2f vs %.2f trials per point, fit %.3f vs %.3f s\n",
        d->xyz, topology == EGK_TOPOLOGY_CELLS ? "cells" : "delaunay",
        100.0 * (double)close / (double)compared, s.energy_mean, r.energy_mean, 100.0 * mean_change,
        (double)s.iterations / (double)compared, (double)r.iterations / (double)compared, s.seconds_fit,
        r.seconds_fit);
    assert_true((double)close >= 0.99 * (double)compared);
    assert_true(mean_change <= 0.01);
    egk_ensemble_release(reference);
    egk_ensemble_release(ensemble);
  }
  egk_context_release(context);
}

static void test_blunt_fin(void** state) {
  (void)state;
  check_dataset(&kDatasets[0]);
}

static void test_combustion(void** state) {
  (void)state;
  if (test_under_valgrind()) { /* the same paths as the Blunt Fin's */
    print_message("under valgrind: the Combustion Chamber is left to the native and ASan runs\n");
    return;
  }
  check_dataset(&kDatasets[1]);
}

int main(void) {
  const char* dir = getenv("EGK_DATA_DIR");
  snprintf(data_dir, sizeof data_dir, "%s", dir ? dir : "../shared/data");
  char probe[1100];
  snprintf(probe, sizeof probe, "%s/bluntfinxyz.bin", data_dir);
  if (access(probe, R_OK) != 0) {
    printf("SKIPPED: the paper's datasets are not at %s (set EGK_DATA_DIR)\n", data_dir);
    return 77;
  }
  const struct CMUnitTest tests[] = {cmocka_unit_test(test_blunt_fin), cmocka_unit_test(test_combustion)};
  return cmocka_run_group_tests(tests, NULL, NULL);
}
