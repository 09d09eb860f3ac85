/* egk_bench — fit-time benchmark over the public C API (not a test).
 *
 *   egk_bench [--data DIR] [--repeats N] [--methods pca,lm,praxis] [--topologies cells,delaunay]
 *             [--threads 1,2]
 *   egk_bench --mode insitu [--data DIR] [--repeats N]
 *   egk_bench --mode peers [--data DIR] [--repeats N] [--out DIR] [--grid N]
 *   egk_bench --mode scattered --kind uniform|clustered --n N [--repeats R] [--pipeline default|shapes]
 *
 * For each dataset (Blunt Fin, Combustion), topology, method and thread count it fits --repeats
 * times and prints one Markdown row: the median, min and max wall time of egk_fit (triangulation +
 * guide points + fit; reading the file is excluded), the mean energy, and two ratios: against the
 * paper's Table 1 fitting time, and against the 1-thread run of the same configuration in this run.
 * --mode insitu: on Blunt Fin, the median time of a cold fit, of egk_ensemble_set_values (new values,
 * no refit) and of a warm refit after every point moved by 5 % of its spacing, with the ratios.
 * --mode peers: egk's side of examples/bench/peers.sh: Blunt Fin's points with the analytic "wave" field,
 * fitted and resampled to N^3 (default 128) over the points' box; writes OUT/points.bin (x y z f per
 * point, float64), OUT/egk_density.bin and OUT/inside.bin (N^3 float64, i fastest) and prints one JSON
 * line with the grid and the median seconds of the fit and of the resampling (density_only: the kernel
 * sums, which is what the peers compute; the inside mask for scoring comes from an untimed evaluation).
 * --mode scattered: N random points in the unit cube (uniform, or clustered: 20 Gaussian blobs of
 * sigma 0.03 around random centres) with Delaunay topology; prints one JSON line with the median fit
 * seconds and the phases (--pipeline shapes: without refinement and terms) (run it under /usr/bin/time -v for
 * the peak RSS: examples/bench/scattered.sh).
 */
#define _POSIX_C_SOURCE 200809L
#define _DEFAULT_SOURCE /* M_PI */
#include <egk/egk.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "../common/curvilinear.h"

typedef struct dataset {
  const char* name;
  const char* xyz;
  const char* q;
  double paper_minutes;
} dataset;

static const dataset kDatasets[] = {{"Blunt Fin", "bluntfinxyz.bin", "bluntfinq.bin", 27.8},
                                    {"Combustion", "combxyz.bin", "combq.bin", 40.8}};

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static int compare(const void* a, const void* b) {
  const double x = *(const double*)a, y = *(const double*)b;
  return (x > y) - (x < y);
}

static int listed(const char* list, const char* word) {
  const size_t n = strlen(word);
  for (const char* p = list; (p = strstr(p, word)) != NULL; p += n)
    if ((p == list || p[-1] == ',') && (p[n] == ',' || p[n] == '\0')) return 1;
  return 0;
}

/* A PLOT3D dataset (xyz + q) from the data folder as a new context; NULL with a message on failure. */
static egk_context read_dataset(const char* data, const char* xyz_name, const char* q_name) {
  char xyz[2048], q[2048];
  snprintf(xyz, sizeof xyz, "%s/%s", data, xyz_name);
  snprintf(q, sizeof q, "%s/%s", data, q_name);
  egk_context context = NULL;
  egk_read_options read;
  egk_read_options_default(&read);
  read.aux_path = q;
  if (egk_context_create(&context) != EGK_OK || egk_read_file(context, xyz, &read) != EGK_OK) {
    fprintf(stderr, "egk_bench: %s: %s\n", xyz, egk_last_error_message());
    egk_context_release(context);
    return NULL;
  }
  return context;
}

static double median_of(double* seconds, int n) {
  qsort(seconds, (size_t)n, sizeof *seconds, compare);
  return n % 2 ? seconds[n / 2] : 0.5 * (seconds[n / 2 - 1] + seconds[n / 2]);
}

/* In-situ costs on Blunt Fin (see the file comment). */
static int bench_insitu(const char* data, int repeats) {
  egk_context context = read_dataset(data, "bluntfinxyz.bin", "bluntfinq.bin");
  if (!context) return 1;
  size_t n = 0;
  egk_context_get_info(context, &n, NULL, NULL);
  egk_fit_options options;
  egk_fit_options_default_v2(&options);
  options.method = EGK_METHOD_LM; /* warm starts continue an LM fit */
  double fit_seconds[99], set_seconds[999], warm_seconds[99];
  egk_ensemble first = NULL;
  for (int r = 0; r < repeats; ++r) {
    egk_ensemble e = NULL;
    const double start = now();
    if (egk_fit(context, &options, &e) != EGK_OK)
      return fprintf(stderr, "fit: %s\n", egk_last_error_message()), 1;
    fit_seconds[r] = now() - start;
    if (first)
      egk_ensemble_release(e);
    else
      first = e;
  }
  double* values = malloc(n * sizeof(double));
  double* moved = malloc(3 * n * sizeof(double));
  if (!values || !moved) return 1;
  const int set_repeats = 101;
  for (int r = 0; r < set_repeats; ++r) {
    for (size_t i = 0; i < n; ++i) values[i] = (double)(i % 97) + r;
    const double start = now();
    if (egk_ensemble_set_values(first, values, n, 0) != EGK_OK) return 1;
    set_seconds[r] = now() - start;
  }
  /* every point moves by <= 5 % of its spacing along a smooth field (examples/common/curvilinear.h) */
  for (size_t i = 0; i < n; ++i) {
    egk_kernel k;
    k.struct_size = sizeof k;
    egk_ensemble_get_kernel(first, i, &k);
    for (int a = 0; a < 3; ++a) moved[3 * i + a] = k.center[a];
  }
  double* centres = malloc(3 * n * sizeof(double));
  if (!centres) return 1;
  memcpy(centres, moved, 3 * n * sizeof(double));
  example_move_smoothly(centres, 40, 32, 32, moved);
  free(centres);
  egk_context moved_context = NULL;
  egk_context_create(&moved_context);
  egk_context_set_points(moved_context, moved, moved + 1, moved + 2, n, 24, EGK_ARRAY_BORROW);
  egk_context_set_structured(moved_context, 40, 32, 32);
  size_t cold_iterations = 0, warm_iterations = 0;
  egk_ensemble cold = NULL;
  egk_fit(moved_context, &options, &cold);
  egk_fit_stats stats;
  stats.struct_size = sizeof stats;
  egk_ensemble_get_stats(cold, &stats);
  cold_iterations = stats.iterations;
  egk_ensemble_release(cold);
  options.warm_start = first;
  for (int r = 0; r < repeats; ++r) {
    egk_ensemble e = NULL;
    const double start = now();
    if (egk_fit(moved_context, &options, &e) != EGK_OK) return 1;
    warm_seconds[r] = now() - start;
    egk_ensemble_get_stats(e, &stats);
    warm_iterations = stats.iterations;
    egk_ensemble_release(e);
  }
  const double fit = median_of(fit_seconds, repeats), set = median_of(set_seconds, set_repeats),
               warm = median_of(warm_seconds, repeats);
  printf("| Blunt Fin, %zu points (cells, lm) | median s | vs cold fit |\n|---|---|---|\n", n);
  printf("| cold fit (egk_fit) | %.4f | 1 |\n", fit);
  printf("| new values, no refit (egk_ensemble_set_values, %d runs) | %.6f | %.0fx cheaper |\n", set_repeats,
         set, fit / set);
  printf(
      "| warm refit after a 5 %% move (warm_start; iterations %zu vs cold %zu: %.1f %%) | %.4f | %.2fx "
      "cheaper |\n",
      warm_iterations, cold_iterations, 100.0 * (double)warm_iterations / (double)cold_iterations, warm,
      fit / warm);
  egk_ensemble_release(first);
  egk_context_release(moved_context);
  egk_context_release(context);
  free(values), free(moved);
  return 0;
}

/* The analytic field of `egk eval --field wave` over the box [lo, hi]. */
static double wave(const double* p, const double* lo, const double* hi) {
  double u[3];
  for (int a = 0; a < 3; ++a) u[a] = hi[a] > lo[a] ? (p[a] - lo[a]) / (hi[a] - lo[a]) : 0.0;
  return sin(2.0 * M_PI * (u[0] + 0.5 * u[1])) * cos(M_PI * u[2]);
}

static int write_doubles(const char* dir, const char* name, const double* data, size_t count) {
  char path[4096];
  snprintf(path, sizeof path, "%s/%s", dir, name);
  FILE* f = fopen(path, "wb");
  if (!f || fwrite(data, sizeof *data, count, f) != count)
    return fprintf(stderr, "cannot write %s\n", path), 1;
  return fclose(f) != 0;
}

/* egk's side of the peer comparison (see the file comment). */
static int bench_peers(const char* data, int repeats, const char* out, size_t grid) {
  egk_context context = read_dataset(data, "bluntfinxyz.bin", "bluntfinq.bin");
  if (!context) return 1;
  egk_fit_options fit;
  egk_fit_options_default_v2(&fit);
  egk_ensemble ensemble = NULL;
  if (egk_fit(context, &fit, &ensemble) != EGK_OK) return 1;
  size_t n = 0;
  egk_ensemble_count(ensemble, &n);
  double lo[3] = {HUGE_VAL, HUGE_VAL, HUGE_VAL}, hi[3] = {-HUGE_VAL, -HUGE_VAL, -HUGE_VAL};
  double* points = malloc(4 * n * sizeof(double));
  double* values = malloc(n * sizeof(double));
  if (!points || !values) return 1;
  for (size_t i = 0; i < n; ++i) {
    egk_kernel k;
    k.struct_size = sizeof k;
    egk_ensemble_get_kernel(ensemble, i, &k);
    for (int a = 0; a < 3; ++a) {
      points[4 * i + a] = k.center[a];
      if (k.center[a] < lo[a]) lo[a] = k.center[a];
      if (k.center[a] > hi[a]) hi[a] = k.center[a];
    }
  }
  for (size_t i = 0; i < n; ++i) values[i] = points[4 * i + 3] = wave(&points[4 * i], lo, hi);
  egk_ensemble_release(ensemble);
  if (egk_context_set_values(context, values, n, 0, EGK_ARRAY_BORROW) != EGK_OK) return 1;
  double fit_seconds[99], eval_seconds[99];
  unsigned threads_used = 0;
  egk_volume volume = NULL;
  egk_eval_options eval;
  egk_eval_options_default(&eval);
  eval.grid = grid;
  eval.density_only = 1; /* the peers compute the interpolated field only */
  for (int r = 0; r < repeats; ++r) {
    double start = now();
    if (egk_fit(context, &fit, &ensemble) != EGK_OK)
      return fprintf(stderr, "fit: %s\n", egk_last_error_message()), 1;
    fit_seconds[r] = now() - start;
    egk_fit_stats fit_stats;
    fit_stats.struct_size = sizeof fit_stats;
    egk_ensemble_get_stats(ensemble, &fit_stats);
    threads_used = fit_stats.threads;
    egk_volume_release(volume);
    start = now();
    if (egk_evaluate(ensemble, &eval, &volume) != EGK_OK)
      return fprintf(stderr, "eval: %s\n", egk_last_error_message()), 1;
    eval_seconds[r] = now() - start;
    egk_ensemble_release(ensemble);
  }
  egk_eval_stats stats;
  stats.struct_size = sizeof stats;
  egk_volume_get_stats(volume, &stats);
  const size_t total = stats.dims[0] * stats.dims[1] * stats.dims[2];
  double* field = malloc(total * sizeof(double));
  if (!field) return 1;
  int failed = write_doubles(out, "points.bin", points, 4 * n);
  failed |= egk_volume_copy_field(volume, EGK_FIELD_DENSITY, field, total) != EGK_OK ||
            write_doubles(out, "egk_density.bin", field, total);
  /* the inside mask for scoring, untimed */
  egk_volume_release(volume);
  volume = NULL;
  eval.density_only = 0;
  egk_fit(context, &fit, &ensemble);
  failed |= egk_evaluate(ensemble, &eval, &volume) != EGK_OK;
  egk_ensemble_release(ensemble);
  failed |= egk_volume_copy_field(volume, EGK_FIELD_INSIDE, field, total) != EGK_OK ||
            write_doubles(out, "inside.bin", field, total);
  printf(
      "{\"points\": %zu, \"dims\": [%zu, %zu, %zu], \"origin\": [%.17g, %.17g, %.17g], \"spacing\": [%.17g, "
      "%.17g, %.17g], \"box_lo\": [%.17g, %.17g, %.17g], \"box_hi\": [%.17g, %.17g, %.17g], \"seconds_fit\": "
      "%.6f, \"seconds_resample\": %.6f, \"threads\": %u}\n",
      n, stats.dims[0], stats.dims[1], stats.dims[2], stats.origin[0], stats.origin[1], stats.origin[2],
      stats.spacing[0], stats.spacing[1], stats.spacing[2], lo[0], lo[1], lo[2], hi[0], hi[1], hi[2],
      median_of(fit_seconds, repeats), median_of(eval_seconds, repeats), threads_used);
  egk_volume_release(volume);
  egk_context_release(context);
  free(points), free(values), free(field);
  return failed;
}

/* A xorshift random number in [0, 1). */
static double uniform_random(unsigned long long* state) {
  *state ^= *state >> 12, *state ^= *state << 25, *state ^= *state >> 27;
  return (double)((*state * 2685821657736338717ULL) >> 11) / 9007199254740992.0;
}

/* Scattered points (see the file comment). */
static int bench_scattered(const char* kind, size_t n, int repeats, int shapes_only) {
  const int clustered = strcmp(kind, "clustered") == 0;
  if (!clustered && strcmp(kind, "uniform") != 0) return fprintf(stderr, "--kind uniform or clustered\n"), 2;
  double* xyz = malloc(3 * n * sizeof(double));
  if (!xyz || n < 4) return 1;
  unsigned long long state = 12345;
  double centres[20][3];
  for (int c = 0; c < 20; ++c)
    for (int a = 0; a < 3; ++a) centres[c][a] = 0.1 + 0.8 * uniform_random(&state);
  for (size_t i = 0; i < n; ++i) {
    if (!clustered) {
      for (int a = 0; a < 3; ++a) xyz[3 * i + a] = uniform_random(&state);
      continue;
    }
    const int c = (int)(20.0 * uniform_random(&state));
    for (int a = 0; a < 3; a += 1) { /* Box-Muller, one coordinate at a time */
      const double r = sqrt(-2.0 * log(1.0 - uniform_random(&state))),
                   t = 2.0 * M_PI * uniform_random(&state);
      xyz[3 * i + a] = centres[c][a] + 0.03 * r * cos(t);
    }
  }
  egk_context context = NULL;
  egk_context_create(&context);
  if (egk_context_set_points(context, xyz, xyz + 1, xyz + 2, n, 24, EGK_ARRAY_BORROW) != EGK_OK) return 1;
  egk_fit_options options;
  egk_fit_options_default_v2(&options);
  if (shapes_only) options.refine = 0, options.terms = EGK_TERMS_PLAIN;
  double seconds[99];
  egk_fit_stats stats;
  stats.struct_size = sizeof stats;
  for (int r = 0; r < repeats; ++r) {
    egk_ensemble e = NULL;
    const double start = now();
    if (egk_fit(context, &options, &e) != EGK_OK)
      return fprintf(stderr, "fit: %s\n", egk_last_error_message()), 1;
    seconds[r] = now() - start;
    egk_ensemble_get_stats(e, &stats);
    egk_ensemble_release(e);
  }
  const double median = median_of(seconds, repeats);
  printf(
      "{\"kind\": \"%s\", \"points\": %zu, \"tetrahedra\": %zu, \"threads\": %u, \"seconds\": %.4f, "
      "\"microseconds_per_point\": %.3f, \"triangulate\": %.4f, \"guides\": %.4f, \"fit\": %.4f, "
      "\"terms\": %.4f, \"pipeline\": \"%s\", \"iterations_per_point\": %.2f, \"energy_mean\": %.6g}\n",
      kind, n, stats.tetrahedra, stats.threads, median, 1e6 * median / (double)n, stats.seconds_triangulate,
      stats.seconds_guides, stats.seconds_fit, stats.seconds_terms, shapes_only ? "shapes only" : "default",
      (double)stats.iterations / (double)n, stats.energy_mean);
  egk_context_release(context);
  free(xyz);
  return 0;
}

int main(int argc, char** argv) {
  const char* data = "../shared/data";
  const char* methods = "pca,lm,praxis";
  const char* topologies = "cells,delaunay";
  const char* thread_list = "1,2";
  int repeats = 3;
  const char* pipeline = "default";
  const char* mode = "fit";
  const char* out = ".";
  const char* kind = "uniform";
  size_t grid = 128, scattered_n = 10000;
  for (int k = 1; k + 1 < argc; k += 2) {
    if (strcmp(argv[k], "--mode") == 0)
      mode = argv[k + 1];
    else if (strcmp(argv[k], "--out") == 0)
      out = argv[k + 1];
    else if (strcmp(argv[k], "--grid") == 0)
      grid = (size_t)atol(argv[k + 1]);
    else if (strcmp(argv[k], "--kind") == 0)
      kind = argv[k + 1];
    else if (strcmp(argv[k], "--pipeline") == 0)
      pipeline = argv[k + 1];
    else if (strcmp(argv[k], "--n") == 0)
      scattered_n = (size_t)atol(argv[k + 1]);
    else if (strcmp(argv[k], "--data") == 0)
      data = argv[k + 1];
    else if (strcmp(argv[k], "--repeats") == 0)
      repeats = atoi(argv[k + 1]);
    else if (strcmp(argv[k], "--methods") == 0)
      methods = argv[k + 1];
    else if (strcmp(argv[k], "--topologies") == 0)
      topologies = argv[k + 1];
    else if (strcmp(argv[k], "--threads") == 0)
      thread_list = argv[k + 1];
    else {
      fprintf(stderr, "egk_bench: unknown option %s\n", argv[k]);
      return 2;
    }
  }
  if (repeats < 1 || repeats > 99) repeats = 3;
  if (strcmp(mode, "insitu") == 0) return bench_insitu(data, repeats);
  if (strcmp(mode, "peers") == 0) return bench_peers(data, repeats, out, grid);
  if (strcmp(mode, "scattered") == 0) {
    const int shapes_only = strcmp(pipeline, "shapes") == 0;
    if (!shapes_only && strcmp(pipeline, "default") != 0)
      return fprintf(stderr, "egk_bench: --pipeline default or shapes\n"), 2;
    return bench_scattered(kind, scattered_n, repeats, shapes_only);
  }
  if (strcmp(mode, "fit") != 0) return fprintf(stderr, "egk_bench: unknown --mode %s\n", mode), 2;
  static const char* const method_names[] = {"lm", "praxis", "pca"};
  static const char* const topology_names[] = {"auto", "delaunay", "cells"};
  printf(
      "| dataset | topology | method | threads | median s | min s | max s | mean energy | vs paper | vs 1 "
      "thread |\n");
  printf("|---|---|---|---|---|---|---|---|---|---|\n");
  for (size_t d = 0; d < sizeof kDatasets / sizeof *kDatasets; ++d) {
    egk_context context = read_dataset(data, kDatasets[d].xyz, kDatasets[d].q);
    if (!context) return 1;
    for (int topology = EGK_TOPOLOGY_CELLS; topology >= EGK_TOPOLOGY_DELAUNAY; --topology) {
      if (!listed(topologies, topology_names[topology])) continue;
      for (int method = EGK_METHOD_LM; method <= EGK_METHOD_PCA; ++method) {
        if (!listed(methods, method_names[method])) continue;
        double one_thread_median = 0.0;
        for (unsigned threads = 1; threads <= 64; ++threads) {
          char word[8];
          snprintf(word, sizeof word, "%u", threads);
          if (!listed(thread_list, word)) continue;
          double seconds[99], energy = 0.0;
          for (int r = 0; r < repeats; ++r) {
            egk_fit_options options;
            egk_fit_options_default_v2(&options);
            options.method = (egk_method)method;
            options.topology = (egk_topology)topology;
            options.threads = threads;
            egk_ensemble ensemble = NULL;
            const double start = now();
            if (egk_fit(context, &options, &ensemble) != EGK_OK) {
              fprintf(stderr, "egk_bench: fit failed: %s\n", egk_last_error_message());
              return 1;
            }
            seconds[r] = now() - start;
            egk_fit_stats stats;
            stats.struct_size = sizeof stats;
            egk_ensemble_get_stats(ensemble, &stats);
            energy = stats.energy_mean;
            egk_ensemble_release(ensemble);
          }
          const double median = median_of(seconds, repeats); /* sorts: seconds[0] is the min */
          if (threads == 1) one_thread_median = median;
          char versus_one[32] = "-";
          if (one_thread_median > 0.0 && threads > 1)
            snprintf(versus_one, sizeof versus_one, "%.2fx faster", one_thread_median / median);
          printf("| %s | %s | %s | %u | %.3f | %.3f | %.3f | %.4g | %.0fx faster | %s |\n", kDatasets[d].name,
                 topology_names[topology], method_names[method], threads, median, seconds[0],
                 seconds[repeats - 1], energy, 60.0 * kDatasets[d].paper_minutes / median, versus_one);
          fflush(stdout);
        }
      }
    }
    egk_context_release(context);
  }
  return 0;
}
