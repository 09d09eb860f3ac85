/* egk_python_overhead — the C side of examples/bench/python_overhead.py (not a test): reads a PLOT3D
 * grid and its q file with egk_read_file, fits it once with the default options (a warm-up, as on the
 * Python side), then fits it again for each line read from standard input, printing the wall time of
 * that egk_fit call in seconds and the kernel count, one line each (reading is excluded). The driver
 * alternates these fits with its own, so that both see the same load.
 *
 *   egk_python_overhead XYZ Q
 */
#define _POSIX_C_SOURCE 200809L
#include <egk/egk.h>
#include <stdio.h>
#include <time.h>

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static int fail(const char* what, egk_status status) {
  fprintf(stderr, "egk_python_overhead: %s: %s (%s)\n", what, egk_last_error_message(),
          egk_status_string(status));
  return 1;
}

int main(int argc, char** argv) {
  if (argc != 3) {
    fprintf(stderr, "usage: egk_python_overhead XYZ Q  (one fit per line of standard input)\n");
    return 2;
  }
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
  char line[64];
  for (int k = 0; k == 0 || fgets(line, sizeof line, stdin); ++k) {
    egk_ensemble ensemble = NULL;
    const double start = now();
    status = egk_fit(context, &options, &ensemble);
    const double seconds = now() - start;
    if (status != EGK_OK) return fail("fit", status);
    size_t count = 0;
    egk_ensemble_count(ensemble, &count);
    if (k > 0) printf("%.6f %zu\n", seconds, count); /* k = 0: the warm-up */
    fflush(stdout);
    egk_ensemble_release(ensemble);
  }
  egk_context_release(context);
  return 0;
}
