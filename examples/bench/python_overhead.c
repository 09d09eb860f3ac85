/* egk_python_overhead — the C side of examples/bench/python_overhead.py (not a test): reads a PLOT3D
 * grid and its q file with egk_read_file and fits it with the default options REPEATS times, printing
 * the wall time of each egk_fit call in seconds, one a line (reading is excluded, as on the Python side).
 *
 *   egk_python_overhead XYZ Q [REPEATS]
 */
#define _POSIX_C_SOURCE 200809L
#include <egk/egk.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static int fail(const char* what, egk_status status) {
  fprintf(stderr, "egk_python_overhead: %s: %s (%s)\n", what, egk_last_error_message(), egk_status_string(status));
  return 1;
}

int main(int argc, char** argv) {
  if (argc < 3) {
    fprintf(stderr, "usage: egk_python_overhead XYZ Q [REPEATS]\n");
    return 2;
  }
  const int repeats = argc > 3 ? atoi(argv[3]) : 1;
  egk_context context = NULL;
  egk_status status = egk_context_create(&context);
  if (status != EGK_OK) return fail("context", status);
  egk_read_options read;
  egk_read_options_default_v2(&read);
  read.aux_path = argv[2];
  status = egk_read_file(context, argv[1], &read);
  if (status != EGK_OK) return fail(argv[1], status);
  egk_fit_options options;
  egk_fit_options_default_v2(&options);
  for (int k = 0; k < repeats; ++k) {
    egk_ensemble ensemble = NULL;
    const double start = now();
    status = egk_fit(context, &options, &ensemble);
    const double seconds = now() - start;
    if (status != EGK_OK) return fail("fit", status);
    size_t count = 0;
    egk_ensemble_count(ensemble, &count);
    printf("%.6f %zu\n", seconds, count);
    fflush(stdout);
    egk_ensemble_release(ensemble);
  }
  egk_context_release(context);
  return 0;
}
