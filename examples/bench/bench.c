/* egk_bench — fit-time benchmark over the public C API (not a test).
 *
 *   egk_bench [--data DIR] [--repeats N] [--methods lm,praxis] [--topologies cells,delaunay]
 *             [--threads 1,2]
 *
 * For each dataset (Blunt Fin, Combustion), topology, method and thread count it fits --repeats
 * times and prints one Markdown row: the median, min and max wall time of egk_fit (triangulation +
 * guide points + fit; reading the file is excluded), the mean energy, and two ratios: against the
 * paper's Table 1 fitting time, and against the 1-thread run of the same configuration in this run.
 */
#define _POSIX_C_SOURCE 200809L
#include <egk/egk.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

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

int main(int argc, char** argv) {
  const char* data = "../shared/data";
  const char* methods = "lm,praxis";
  const char* topologies = "cells,delaunay";
  const char* thread_list = "1,2";
  int repeats = 3;
  for (int k = 1; k + 1 < argc; k += 2) {
    if (strcmp(argv[k], "--data") == 0)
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
  static const char* const method_names[] = {"lm", "praxis", "pca"};
  static const char* const topology_names[] = {"auto", "delaunay", "cells"};
  printf(
      "| dataset | topology | method | threads | median s | min s | max s | mean energy | vs paper | vs 1 "
      "thread |\n");
  printf("|---|---|---|---|---|---|---|---|---|---|\n");
  for (size_t d = 0; d < sizeof kDatasets / sizeof *kDatasets; ++d) {
    char xyz[2048], q[2048];
    snprintf(xyz, sizeof xyz, "%s/%s", data, kDatasets[d].xyz);
    snprintf(q, sizeof q, "%s/%s", data, kDatasets[d].q);
    egk_context context = NULL;
    egk_read_options read;
    egk_read_options_default(&read);
    read.aux_path = q;
    if (egk_context_create(&context) != EGK_OK || egk_read_file(context, xyz, &read) != EGK_OK) {
      fprintf(stderr, "egk_bench: %s: %s\n", xyz, egk_last_error_message());
      return 1;
    }
    for (int topology = EGK_TOPOLOGY_CELLS; topology >= EGK_TOPOLOGY_DELAUNAY; --topology) {
      if (!listed(topologies, topology_names[topology])) continue;
      for (int method = EGK_METHOD_LM; method <= EGK_METHOD_PRAXIS; ++method) {
        if (!listed(methods, method_names[method])) continue;
        double one_thread_median = 0.0;
        for (unsigned threads = 1; threads <= 64; ++threads) {
          char word[8];
          snprintf(word, sizeof word, "%u", threads);
          if (!listed(thread_list, word)) continue;
          double seconds[99], energy = 0.0;
          for (int r = 0; r < repeats; ++r) {
            egk_fit_options options;
            egk_fit_options_default(&options);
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
          qsort(seconds, (size_t)repeats, sizeof *seconds, compare);
          const double median =
              repeats % 2 ? seconds[repeats / 2] : 0.5 * (seconds[repeats / 2 - 1] + seconds[repeats / 2]);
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
