/* egk in situ: a small time-stepping "simulation" on a deforming curvilinear grid that hands its own
 * arrays to egk (no copies: an array of structs, read through byte strides) and, every step,
 *   - replaces the kernels' values (egk_ensemble_set_values: O(n), no refit), and
 *   - every K steps, after its grid moved, refits warm-started from the previous ensemble, reporting the
 *     iterations a cold fit would have needed;
 * and writes OUT/insitu_0000.vdb, insitu_0001.vdb, ...: a numbered sequence that Blender imports as one
 * volume sequence (File > Import > OpenVDB, select all the files: Blender detects the sequence from the
 * numbered names). One voxel size for
 * the whole sequence keeps the frames aligned. Ctrl-C cancels a running fit through the progress callback.
 *
 *   egk_insitu_example OUTDIR [STEPS [K]]          (defaults 12 steps, refit every 4)
 */
#include <egk/egk.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "../common/curvilinear.h"

enum { NX = 24, NY = 20, NZ = 16, N = NX * NY * NZ };

/* The simulation's own state: one struct per grid point. */
typedef struct cell {
  double x, y, z;
  double pressure; /* the field egk shows */
  double temperature;
} cell;

static volatile sig_atomic_t interrupted = 0;
static void on_interrupt(int signal_number) {
  (void)signal_number;
  interrupted = 1;
}

/* Progress: a percentage on stderr; returning non-zero cancels the fit (egk_fit returns
 * EGK_ERROR_CANCELLED and no ensemble). */
static int progress(void* user, egk_phase phase, double fraction) {
  (void)user;
  if (phase == EGK_PHASE_FIT) fprintf(stderr, "\r  fit %3.0f %%", 100.0 * fraction);
  if (phase == EGK_PHASE_FIT && fraction >= 1.0) fputc('\n', stderr);
  return interrupted;
}

static void simulate(cell* cells, double t) {
  double p[3];
  size_t n = 0;
  for (size_t k = 0; k < NZ; ++k)
    for (size_t j = 0; j < NY; ++j)
      for (size_t i = 0; i < NX; ++i, ++n) {
        example_grid_point(i, j, k, 0.15 * t, p); /* the grid deforms slowly with time */
        cells[n].x = p[0], cells[n].y = p[1], cells[n].z = p[2];
        cells[n].pressure = example_field(p, 0.5 * t); /* the field changes faster */
        cells[n].temperature = 300.0 + cells[n].pressure;
      }
}

static int failed(egk_status status, const char* what) {
  if (status == EGK_OK) return 0;
  fprintf(stderr, "egk_insitu_example: %s failed: %s (%s)\n", what, egk_last_error_message(),
          egk_status_string(status));
  return 1;
}

/* Points and values straight from the simulation's array of structs (borrowed: no copy). */
static int hand_over(egk_context context, const cell* cells) {
  const size_t stride = sizeof(cell);
  return failed(egk_context_set_points(context, &cells[0].x, &cells[0].y, &cells[0].z, N, stride,
                                       EGK_ARRAY_BORROW),
                "set_points") ||
         failed(egk_context_set_values(context, &cells[0].pressure, N, stride, EGK_ARRAY_BORROW),
                "set_values") ||
         failed(egk_context_set_structured(context, NX, NY, NZ), "set_structured");
}

static size_t iterations_of(egk_ensemble e) {
  egk_fit_stats s;
  s.struct_size = sizeof s;
  egk_ensemble_get_stats(e, &s);
  return s.iterations;
}

int main(int argc, char** argv) {
  if (argc < 2 || argc > 4) {
    fprintf(stderr, "usage: egk_insitu_example OUTDIR [STEPS [K]]\n");
    return 2;
  }
  const char* out = argv[1];
  const int steps = argc > 2 ? atoi(argv[2]) : 12, every = argc > 3 ? atoi(argv[3]) : 4;
  if (steps < 1 || every < 1) return fprintf(stderr, "STEPS and K must be >= 1\n"), 2;
  signal(SIGINT, on_interrupt);
  static cell cells[N];
  simulate(cells, 0.0);

  egk_context context = NULL;
  egk_ensemble ensemble = NULL;
  if (failed(egk_context_create(&context), "context") || hand_over(context, cells)) return 1;
  egk_fit_options fit;
  egk_fit_options_default_v2(&fit);
  fit.method = EGK_METHOD_LM; /* fitted shapes, so that the refits can start warm from the last ones */
  fit.progress = progress;
  if (failed(egk_fit(context, &fit, &ensemble), "fit")) return 1;
  printf("step 0: cold fit, %zu iterations\n", iterations_of(ensemble));
  egk_export_options vdb;
  egk_export_options_default_v2(&vdb);
  vdb.voxel_size = 0.25; /* one voxel size for the whole sequence */
  size_t warm_total = 0, cold_total = 0;
  for (int step = 0; step < steps; ++step) {
    if (step > 0) {
      simulate(cells, (double)step); /* the simulation advances: new values, moved points */
      if (step % every == 0) {
        /* Refit: the moved points, warm-started from the previous ensemble. A cold fit of the same
         * points is run too, only to report what the warm start saved. */
        if (hand_over(context, cells)) return 1;
        egk_ensemble cold = NULL, warm = NULL;
        egk_fit_options cold_fit = fit;
        cold_fit.progress = NULL;
        if (failed(egk_fit(context, &cold_fit, &cold), "cold fit")) return 1;
        fit.warm_start = ensemble;
        const egk_status status = egk_fit(context, &fit, &warm);
        fit.warm_start = NULL;
        if (failed(status, "warm fit")) return 1;
        const size_t w = iterations_of(warm), c = iterations_of(cold);
        warm_total += w, cold_total += c;
        printf("step %d: warm refit %zu iterations, a cold fit %zu (%.0f %% saved)\n", step, w, c,
               100.0 * (1.0 - (double)w / (double)c));
        egk_ensemble_release(cold);
        egk_ensemble_release(ensemble);
        ensemble = warm;
      } else {
        /* Values only: the kernels stay, their values follow the simulation (strided, no copy). */
        if (failed(egk_ensemble_set_values(ensemble, &cells[0].pressure, N, sizeof(cell)), "set_values"))
          return 1;
        printf("step %d: new values\n", step);
      }
    }
    char path[4096];
    snprintf(path, sizeof path, "%s/insitu_%04d.vdb", out, step);
    if (failed(egk_export_file(ensemble, path, &vdb), "export")) return 1;
  }
  if (cold_total > 0)
    printf(
        "warm refits: %zu iterations in all against %zu cold (%.1f %%); wrote %s/insitu_0000.vdb .. %04d\n",
        warm_total, cold_total, 100.0 * (double)warm_total / (double)cold_total, out, steps - 1);
  egk_ensemble_release(ensemble);
  egk_context_release(context);
  return 0;
}
