/* The Fortran example's kernels against the C API's for the same input (tests/fortran_check.sh):
 *   fortran_compare OUT.txt
 * OUT.txt (examples/fortran/fit_grid.f90): "n nx ny nz", then per point a line "x y z value" and a line
 * "centre(3) value axes(3) R(9) energy guide_radius flags". The same points, values and grid are fitted
 * here through the C API with the same options; every number must agree to 1e-15 relative (the
 * computation is the same, so they should be identical) and the flags exactly. */
#include <egk/egk.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

int main(int argc, char** argv) {
  if (argc != 2) return fprintf(stderr, "usage: fortran_compare OUT.txt\n"), 2;
  FILE* f = fopen(argv[1], "r");
  if (!f) return fprintf(stderr, "cannot open %s\n", argv[1]), 1;
  size_t n = 0, nx = 0, ny = 0, nz = 0;
  if (fscanf(f, "%zu %zu %zu %zu", &n, &nx, &ny, &nz) != 4 || n != nx * ny * nz || n == 0)
    return fprintf(stderr, "bad header\n"), 1;
  double* xyz = malloc(3 * n * sizeof(double));
  double* values = malloc(n * sizeof(double));
  double* expected = malloc(18 * n * sizeof(double));
  unsigned* flags = malloc(n * sizeof(unsigned));
  if (!xyz || !values || !expected || !flags) return 1;
  for (size_t i = 0; i < n; ++i) {
    if (fscanf(f, "%lf %lf %lf %lf", &xyz[3 * i], &xyz[3 * i + 1], &xyz[3 * i + 2], &values[i]) != 4)
      return fprintf(stderr, "bad point line %zu\n", i), 1;
    for (int c = 0; c < 18; ++c)
      if (fscanf(f, "%lf", &expected[18 * i + c]) != 1) return fprintf(stderr, "bad kernel line %zu\n", i), 1;
    if (fscanf(f, "%u", &flags[i]) != 1) return fprintf(stderr, "bad flags %zu\n", i), 1;
  }
  fclose(f);
  egk_context context = NULL;
  egk_ensemble ensemble = NULL;
  egk_fit_options options;
  egk_fit_options_default_v2(&options);
  options.topology = EGK_TOPOLOGY_CELLS;
  if (egk_context_create(&context) != EGK_OK ||
      egk_context_set_points(context, xyz, xyz + 1, xyz + 2, n, 24, EGK_ARRAY_BORROW) != EGK_OK ||
      egk_context_set_values(context, values, n, 0, EGK_ARRAY_BORROW) != EGK_OK ||
      egk_context_set_structured(context, nx, ny, nz) != EGK_OK || egk_fit(context, &options, &ensemble) != EGK_OK)
    return fprintf(stderr, "C fit failed: %s\n", egk_last_error_message()), 1;
  double worst = 0.0;
  size_t flag_mismatches = 0;
  for (size_t i = 0; i < n; ++i) {
    egk_kernel k;
    k.struct_size = sizeof k;
    egk_ensemble_get_kernel(ensemble, i, &k);
    const double mine[18] = {k.center[0],   k.center[1],   k.center[2],   k.value,       k.axes[0],
                             k.axes[1],     k.axes[2],     k.rotation[0], k.rotation[1], k.rotation[2],
                             k.rotation[3], k.rotation[4], k.rotation[5], k.rotation[6], k.rotation[7],
                             k.rotation[8], k.energy,      k.guide_radius};
    for (int c = 0; c < 18; ++c)
      worst = fmax(worst, fabs(mine[c] - expected[18 * i + c]) / fmax(1.0, fabs(mine[c])));
    flag_mismatches += k.flags != flags[i];
  }
  printf("Fortran vs C: %zu kernels, largest relative difference %.3g, %zu flag mismatches\n", n, worst,
         flag_mismatches);
  egk_ensemble_release(ensemble);
  egk_context_release(context);
  free(xyz), free(values), free(expected), free(flags);
  const int pass = worst <= 1e-15 && flag_mismatches == 0;
  printf("%d passed, %d failed\n", pass, !pass);
  return pass ? 0 : 1;
}
