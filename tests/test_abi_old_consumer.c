/* A consumer built against the frozen 0.2 header (tests/abi/egk-0.2) runs unchanged against this library:
 * - egk_fit_options_default writes no byte past the 0.2 struct, and egk_fit gives the fields that 0.2
 *   lacks their defaults (refinement on: amplitudes differ from 1, stats.refined = 1);
 * - egk_ensemble_get_kernel and egk_ensemble_get_stats write no byte past a 0.2 struct, nor does any
 *   0.2 _default() function, and the calls take those structs;
 * - egk_ensemble_from_kernels takes an array of 0.2 kernels (its stride) and evaluates them as the
 *   paper's normalised sum (coefficient = value, gradient 0): the density at a grid point equals
 *   sum w v / sum w computed here from the kernels. */
#define _XOPEN_SOURCE 700 /* mkdtemp */
#include <egk/egk.h>      /* the frozen 0.2 copy: the include path puts tests/abi/egk-0.2 first */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <cmocka.h>

#if EGK_VERSION_MINOR != 2
#error "this test must be compiled against the frozen 0.2 header"
#endif

/* A struct followed by canary bytes that no call may touch. */
#define CANARY 0xA5
#define GUARDED(type)         \
  struct {                    \
    type s;                   \
    unsigned char canary[64]; \
  }

static int canary_intact(const unsigned char* canary) {
  for (int i = 0; i < 64; ++i)
    if (canary[i] != CANARY) return 0;
  return 1;
}

enum { NX = 5, NY = 4, NZ = 4, N = NX * NY * NZ };
static double xyz[3 * N], values[N];

static egk_context make_context(void) {
  for (int k = 0, n = 0; k < NZ; ++k)
    for (int j = 0; j < NY; ++j)
      for (int i = 0; i < NX; ++i, ++n) {
        xyz[3 * n] = i + 0.2 * sin(0.7 * j), xyz[3 * n + 1] = j * (1.0 + 0.05 * i), xyz[3 * n + 2] = k;
        values[n] = sin(0.5 * xyz[3 * n]) + 0.3 * xyz[3 * n + 2];
      }
  egk_context context = NULL;
  assert_int_equal(egk_context_create(&context), EGK_OK);
  assert_int_equal(
      egk_context_set_points(context, xyz, xyz + 1, xyz + 2, N, 3 * sizeof(double), EGK_ARRAY_BORROW),
      EGK_OK);
  assert_int_equal(egk_context_set_values(context, values, N, 0, EGK_ARRAY_BORROW), EGK_OK);
  assert_int_equal(egk_context_set_structured(context, NX, NY, NZ), EGK_OK);
  return context;
}

static void old_consumer_fits_with_new_defaults(void** state) {
  (void)state;
  egk_context context = make_context();
  GUARDED(egk_fit_options) options;
  memset(&options, CANARY, sizeof options);
  assert_int_equal(egk_fit_options_default(&options.s), EGK_OK);
  assert_true(canary_intact(options.canary));
  assert_int_equal(options.s.struct_size, sizeof(egk_fit_options));
  options.s.threads = 1;
  egk_ensemble ensemble = NULL;
  assert_int_equal(egk_fit(context, &options.s, &ensemble), EGK_OK);

  GUARDED(egk_fit_stats) stats;
  memset(&stats, CANARY, sizeof stats);
  stats.s.struct_size = sizeof(egk_fit_stats);
  assert_int_equal(egk_ensemble_get_stats(ensemble, &stats.s), EGK_OK);
  assert_true(canary_intact(stats.canary));
  assert_int_equal(stats.s.points, N);
  assert_int_equal(stats.s.refined, 1); /* the default the 0.2 struct has no field for */

  size_t count = 0, not_one = 0;
  assert_int_equal(egk_ensemble_count(ensemble, &count), EGK_OK);
  for (size_t i = 0; i < count; ++i) {
    GUARDED(egk_kernel) kernel;
    memset(&kernel, CANARY, sizeof kernel);
    kernel.s.struct_size = sizeof(egk_kernel);
    assert_int_equal(egk_ensemble_get_kernel(ensemble, i, &kernel.s), EGK_OK);
    assert_true(canary_intact(kernel.canary));
    assert_true(kernel.s.value == values[i]);
    not_one += kernel.s.amplitude != 1.0;
  }
  assert_true(not_one > 0);
  egk_ensemble_release(ensemble);
  egk_context_release(context);
}

/* Every 0.2 _default() function fills the 0.2 struct and no byte past it, and the calls take the result
 * (the fields 0.2 lacks get their defaults: an X-ray renders, a csv export writes). */
#define DEFAULTS_STAY_IN(type, fn)                                                      \
  do {                                                                                  \
    GUARDED(type) options;                                                              \
    memset(&options, CANARY, sizeof options);                                           \
    assert_int_equal(fn(&options.s), EGK_OK);                                           \
    if (!canary_intact(options.canary)) fail_msg("%s writes past the 0.2 struct", #fn); \
    assert_int_equal(options.s.struct_size, sizeof(type));                              \
  } while (0)

static void old_option_defaults_stay_in_their_structs(void** state) {
  (void)state;
  DEFAULTS_STAY_IN(egk_fit_options, egk_fit_options_default);
  DEFAULTS_STAY_IN(egk_eval_options, egk_eval_options_default);
  DEFAULTS_STAY_IN(egk_refine_options, egk_refine_options_default);
  DEFAULTS_STAY_IN(egk_render_options, egk_render_options_default);
  DEFAULTS_STAY_IN(egk_read_options, egk_read_options_default);
  DEFAULTS_STAY_IN(egk_export_options, egk_export_options_default);

  egk_context context = make_context();
  egk_ensemble ensemble = NULL;
  assert_int_equal(egk_fit(context, NULL, &ensemble), EGK_OK);
  GUARDED(egk_render_options) render;
  memset(&render, CANARY, sizeof render);
  assert_int_equal(egk_render_options_default(&render.s), EGK_OK);
  render.s.width = render.s.height = 32;
  egk_image image = NULL;
  assert_int_equal(egk_render(ensemble, &render.s, &image), EGK_OK);
  egk_image_release(image);
  GUARDED(egk_export_options) export_options;
  memset(&export_options, CANARY, sizeof export_options);
  assert_int_equal(egk_export_options_default(&export_options.s), EGK_OK);
  assert_int_equal(export_options.s.inside_only, 0); /* 0.2's default, whatever today's is */
  char folder[] = "/tmp/egk_old_consumer_XXXXXX", path[64];
  assert_non_null(mkdtemp(folder));
  snprintf(path, sizeof path, "%s/kernels.csv", folder);
  assert_int_equal(egk_export_file(ensemble, path, &export_options.s), EGK_OK);
  assert_int_equal(remove(path), 0);
  assert_int_equal(rmdir(folder), 0);
  egk_ensemble_release(ensemble);
  egk_context_release(context);
}

static void old_kernels_evaluate_as_the_normalised_sum(void** state) {
  (void)state;
  egk_context context = make_context();
  egk_kernel* kernels = calloc(N, sizeof *kernels);
  assert_non_null(kernels);
  for (int n = 0; n < N; ++n) { /* spheres of radius 0.8 on the points, amplitude 1 */
    egk_kernel* k = &kernels[n];
    k->struct_size = sizeof(egk_kernel);
    for (int a = 0; a < 3; ++a) k->center[a] = xyz[3 * n + a], k->axes[a] = 0.8, k->rotation[4 * a] = 1.0;
    k->value = values[n];
    k->amplitude = 1.0;
  }
  egk_ensemble ensemble = NULL;
  assert_int_equal(egk_ensemble_from_kernels(context, NULL, kernels, N, &ensemble), EGK_OK);

  egk_eval_options options;
  assert_int_equal(egk_eval_options_default(&options), EGK_OK);
  options.grid = 0;
  options.dims[0] = options.dims[1] = options.dims[2] = 1;
  const double probe[3] = {1.7, 1.4, 1.3};
  for (int a = 0; a < 3; ++a) options.origin[a] = probe[a], options.spacing[a] = 1.0;
  options.density_only = 1;
  egk_volume volume = NULL;
  assert_int_equal(egk_evaluate(ensemble, &options, &volume), EGK_OK);
  double density = 0.0;
  assert_int_equal(egk_volume_copy_field(volume, EGK_FIELD_DENSITY, &density, 1), EGK_OK);

  double weight = 0.0, value_sum = 0.0; /* sum w v / sum w, w = 0.25^(|x-c|^2/a^2) above the cutoff */
  for (int n = 0; n < N; ++n) {
    double q = 0.0;
    for (int a = 0; a < 3; ++a) q += (probe[a] - xyz[3 * n + a]) * (probe[a] - xyz[3 * n + a]) / 0.64;
    const double g = pow(0.25, q);
    if (g < options.cutoff) continue;
    weight += g, value_sum += g * values[n];
  }
  assert_true(weight > 0.0);
  assert_true(fabs(density - value_sum / weight) <= 1e-6 * (1.0 + fabs(density)));
  egk_volume_release(volume);
  egk_ensemble_release(ensemble);
  egk_context_release(context);
  free(kernels);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(old_consumer_fits_with_new_defaults),
      cmocka_unit_test(old_kernels_evaluate_as_the_normalised_sum),
      cmocka_unit_test(old_option_defaults_stay_in_their_structs),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
