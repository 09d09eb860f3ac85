/* egk eval: fit (or refit), optionally refine, resample onto a regular grid and report the paper's
 * eq. 10 statistics, leakage, slice images and, with --field, reconstruction errors against an
 * analytic field for this ensemble, linear interpolation, isotropic and PCA-only kernels. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "cli.h"
#include "png_slice.h"

typedef struct bounds {
  double lo[3], hi[3];
} bounds;

/* Analytic test fields of the position normalised to the bounding box, u in [0,1]^3. */
static double field_value(const char* name, const bounds* box, const double x[3]) {
  double u[3];
  for (int a = 0; a < 3; ++a)
    u[a] = box->hi[a] > box->lo[a] ? (x[a] - box->lo[a]) / (box->hi[a] - box->lo[a]) : 0.0;
  const double pi = 3.14159265358979323846;
  if (strcmp(name, "ramp") == 0) return u[0] + 2.0 * u[1] + 3.0 * u[2];
  return sin(2.0 * pi * (u[0] + 0.5 * u[1])) * cos(pi * u[2]); /* wave */
}

static bounds kernel_bounds(egk_ensemble ensemble, size_t count) {
  bounds box = {{INFINITY, INFINITY, INFINITY}, {-INFINITY, -INFINITY, -INFINITY}};
  egk_kernel k;
  k.struct_size = sizeof k;
  for (size_t i = 0; i < count; ++i) {
    egk_ensemble_get_kernel(ensemble, i, &k);
    for (int a = 0; a < 3; ++a) {
      if (k.center[a] < box.lo[a]) box.lo[a] = k.center[a];
      if (k.center[a] > box.hi[a]) box.hi[a] = k.center[a];
    }
  }
  return box;
}

static egk_status apply_field(egk_ensemble ensemble, const char* field, const bounds* box) {
  size_t count = 0;
  egk_ensemble_count(ensemble, &count);
  double* values = malloc(sizeof(double) * (count ? count : 1));
  if (!values) return EGK_ERROR_OUT_OF_MEMORY;
  egk_kernel k;
  k.struct_size = sizeof k;
  for (size_t i = 0; i < count; ++i) {
    egk_ensemble_get_kernel(ensemble, i, &k);
    values[i] = field_value(field, box, k.center);
  }
  const egk_status status = egk_ensemble_set_values(ensemble, values, count, 0);
  free(values);
  return status;
}

typedef struct error_stats {
  double rms, max;
} error_stats;

/* Error of `field_values` (a volume field) against the analytic field at the inside grid points. */
static error_stats grid_error(const double* field_values, const double* inside, const egk_eval_stats* s,
                              const char* field, const bounds* box) {
  error_stats e = {0.0, 0.0};
  size_t n = 0, v = 0;
  for (size_t k = 0; k < s->dims[2]; ++k)
    for (size_t j = 0; j < s->dims[1]; ++j)
      for (size_t i = 0; i < s->dims[0]; ++i, ++v) {
        if (inside[v] == 0.0) continue;
        const double x[3] = {s->origin[0] + i * s->spacing[0], s->origin[1] + j * s->spacing[1],
                             s->origin[2] + k * s->spacing[2]};
        const double d = field_values[v] - field_value(field, box, x);
        e.rms += d * d;
        if (fabs(d) > e.max) e.max = fabs(d);
        ++n;
      }
  e.rms = n ? sqrt(e.rms / n) : 0.0;
  return e;
}

typedef struct evaluation {
  egk_ensemble ensemble;
  egk_volume volume;
  egk_eval_stats stats;
  egk_refine_stats refine;
} evaluation;

int make_ensemble(egk_context context, cli_args* args, egk_method method, const egk_kernel* given,
                  size_t given_count, egk_ensemble* out, egk_refine_stats* refine_stats) {
  egk_fit_options fit = args->fit;
  fit.method = method;
  progress_state progress = {now_seconds(), isatty(STDERR_FILENO) && (!args->json || isatty(STDOUT_FILENO)),
                             0};
  fit.progress = progress_callback;
  fit.progress_user_data = &progress;
  egk_status status =
      given ? egk_ensemble_from_kernels(context, &fit, given, given_count, out) : egk_fit(context, &fit, out);
  if (progress.shown) fputc('\n', stderr);
  if (status != EGK_OK) return report_failure(given ? "kernels" : "fit", status);
  if (args->do_refine) {
    status = egk_ensemble_refine(*out, &args->refine, refine_stats);
    if (status != EGK_OK) return report_failure("refine", status);
  }
  return 0;
}

/* Fits with `method` (or takes the `given` kernels), sets the field, refines if asked, evaluates.
 * 0 or an exit code. */
static int fit_and_evaluate(egk_context context, cli_args* args, egk_method method, const bounds* box_or_null,
                            const egk_kernel* given, size_t given_count, evaluation* out) {
  memset(out, 0, sizeof *out);
  out->refine.struct_size = sizeof out->refine;
  const int made = make_ensemble(context, args, method, given, given_count, &out->ensemble, &out->refine);
  if (made != 0) return made;
  egk_status status = EGK_OK;
  if (args->field && box_or_null) { /* the amplitudes depend on the geometry only: refine first is fine */
    status = apply_field(out->ensemble, args->field, box_or_null);
    if (status != EGK_OK) return report_failure("set values", status);
  }
  status = egk_evaluate(out->ensemble, &args->eval, &out->volume);
  if (status != EGK_OK) return report_failure("evaluate", status);
  out->stats.struct_size = sizeof out->stats;
  egk_volume_get_stats(out->volume, &out->stats);
  return 0;
}

static void release_evaluation(evaluation* e) {
  egk_volume_release(e->volume);
  egk_ensemble_release(e->ensemble);
}

/* Copies one slice of a volume field (axis, index) into a width x height image (row 0 = low end). */
static void extract_slice(const double* field, const egk_eval_stats* s, int axis, size_t at, double* out,
                          int* w, int* h) {
  const int u = axis == 0 ? 1 : 0, v = axis == 2 ? 1 : 2;
  *w = (int)s->dims[u];
  *h = (int)s->dims[v];
  for (size_t b = 0; b < s->dims[v]; ++b)
    for (size_t a = 0; a < s->dims[u]; ++a) {
      size_t ijk[3];
      ijk[axis] = at, ijk[u] = a, ijk[v] = b;
      out[b * s->dims[u] + a] = field[ijk[0] + s->dims[0] * (ijk[1] + s->dims[1] * ijk[2])];
    }
}

static int write_slices(const evaluation* e, const cli_args* args, double* slice_range) {
  const egk_eval_stats* s = &e->stats;
  const size_t total = s->dims[0] * s->dims[1] * s->dims[2];
  double* weight = malloc(sizeof(double) * total);
  double* density = malloc(sizeof(double) * total);
  double* inside = malloc(sizeof(double) * total);
  const size_t longest = s->dims[0] > s->dims[1] ? (s->dims[0] > s->dims[2] ? s->dims[0] : s->dims[2])
                                                 : (s->dims[1] > s->dims[2] ? s->dims[1] : s->dims[2]);
  double* image = malloc(sizeof(double) * longest * longest);
  double* image_inside = malloc(sizeof(double) * longest * longest);
  unsigned char* mask = malloc(longest * longest);
  int result = 0;
  if (!weight || !density || !inside || !image || !image_inside || !mask) {
    result = report_failure("slice", EGK_ERROR_OUT_OF_MEMORY);
    goto done;
  }
  egk_volume_copy_field(e->volume, EGK_FIELD_WEIGHT, weight, total);
  egk_volume_copy_field(e->volume, EGK_FIELD_DENSITY, density, total);
  egk_volume_copy_field(e->volume, EGK_FIELD_INSIDE, inside, total);
  const size_t at = (size_t)lround(args->slice_at * (double)(s->dims[args->slice_axis] - 1));
  int w = 0, h = 0;
  extract_slice(inside, s, args->slice_axis, at, image_inside, &w, &h);
  const char* paths[2] = {args->png_weight, args->png_density};
  const double* fields[2] = {weight, density};
  const char* names[2] = {"weight", "density"};
  for (int f = 0; f < 2; ++f) {
    if (!paths[f]) continue;
    extract_slice(fields[f], s, args->slice_axis, at, image, &w, &h);
    double lo = INFINITY, hi = -INFINITY;
    for (int p = 0; p < w * h; ++p) {
      /* the weight everywhere, the density inside the mesh only */
      mask[p] = (unsigned char)(f == 0 || image_inside[p] != 0.0);
      if (!mask[p]) continue;
      if (image[p] < lo) lo = image[p];
      if (image[p] > hi) hi = image[p];
    }
    if (!(lo <= hi)) lo = 0.0, hi = 1.0;
    slice_range[2 * f] = lo, slice_range[2 * f + 1] = hi;
    char message[512];
    if (egk_write_slice_png(paths[f], image, mask, w, h, lo, hi, names[f], message, sizeof message) != 0) {
      fprintf(stderr, "egk: %s\n", message);
      result = 1;
      goto done;
    }
  }
done:
  free(weight), free(density), free(inside), free(image), free(image_inside), free(mask);
  return result;
}

/* RMS/max error of one evaluation's density (or its linear field) against the analytic field. */
static error_stats evaluation_error(const evaluation* e, egk_volume_field which, const cli_args* args,
                                    const bounds* box) {
  const egk_eval_stats* s = &e->stats;
  const size_t total = s->dims[0] * s->dims[1] * s->dims[2];
  double* values = malloc(sizeof(double) * total);
  double* inside = malloc(sizeof(double) * total);
  error_stats err = {NAN, NAN};
  if (values && inside) {
    egk_volume_copy_field(e->volume, which, values, total);
    egk_volume_copy_field(e->volume, EGK_FIELD_INSIDE, inside, total);
    err = grid_error(values, inside, s, args->field, box);
  }
  free(values);
  free(inside);
  return err;
}

int command_eval(cli_args* args) {
  if (!args->input) return usage_error("eval needs an INPUT file", NULL);
  egk_context context = NULL;
  size_t given_count = 0;
  egk_kernel* given = NULL;
  const int opened = open_input_and_kernels(args, &context, &given, &given_count);
  if (opened != 0) return opened;
  evaluation main_eval;
  int result = fit_and_evaluate(context, args, args->fit.method, NULL, given, given_count, &main_eval);
  size_t count = 0;
  bounds box = {{0, 0, 0}, {1, 1, 1}};
  error_stats errors[4] = {{NAN, NAN}, {NAN, NAN}, {NAN, NAN}, {NAN, NAN}};
  double slice_range[4] = {NAN, NAN, NAN, NAN};
  if (result == 0 && args->field) {
    /* the field needs the bounds, which need the kernels: set the values, then evaluate again */
    egk_ensemble_count(main_eval.ensemble, &count);
    box = kernel_bounds(main_eval.ensemble, count);
    release_evaluation(&main_eval);
    result = fit_and_evaluate(context, args, args->fit.method, &box, given, given_count, &main_eval);
    if (result == 0) {
      errors[0] = evaluation_error(&main_eval, EGK_FIELD_DENSITY, args, &box);
      errors[1] = evaluation_error(&main_eval, EGK_FIELD_LINEAR, args, &box);
      const egk_method baselines[2] = {EGK_METHOD_ISOTROPIC, EGK_METHOD_PCA};
      for (int b = 0; b < 2 && result == 0; ++b) {
        evaluation other;
        result = fit_and_evaluate(context, args, baselines[b], &box, NULL, 0, &other);
        if (result == 0) errors[2 + b] = evaluation_error(&other, EGK_FIELD_DENSITY, args, &box);
        release_evaluation(&other);
      }
    }
  }
  if (result == 0 && args->has_slice) result = write_slices(&main_eval, args, slice_range);
  if (result == 0) result = export_outputs(main_eval.ensemble, args); /* the ensemble as evaluated */
  if (result == 0) {
    const egk_eval_stats* s = &main_eval.stats;
    egk_fit_stats fit;
    fit.struct_size = sizeof fit;
    egk_ensemble_get_stats(main_eval.ensemble, &fit);
    if (args->json) {
      printf(
          "{\"input\": \"%s\", \"points\": %zu, \"unique_points\": %zu, \"tetrahedra\": %zu, \"topology\": "
          "\"%s\", "
          "\"method\": \"%s\", \"energy_kind\": \"%s\", \"ghosts\": %zu, \"refined\": %d, "
          "\"grid\": [%zu, %zu, %zu], \"cutoff\": %g, \"inside_points\": %zu, \"S\": %.6g, \"max_weight\": "
          "%.6g, "
          "\"min_weight\": %.6g, \"mean_weight\": %.6g, \"leakage\": %.6g, "
          "\"seconds\": {\"fit\": %.6f, \"evaluate\": %.6f}",
          args->input, fit.points, fit.unique_points, fit.tetrahedra, topology_name(fit.topology),
          method_name(fit.method), fit.energy == EGK_ENERGY_PAPER ? "paper" : "default", fit.ghosts,
          fit.refined, s->dims[0], s->dims[1], s->dims[2], args->eval.cutoff, s->inside_points, s->S,
          s->max_weight, s->min_weight, s->mean_weight, s->leakage, fit.seconds_total, s->seconds);
      if (args->do_refine)
        printf(
            ", \"refine\": {\"samples\": %zu, \"iterations\": %d, \"rms_before\": %.6g, \"rms_after\": %.6g, "
            "\"min_amplitude\": %.6g, \"max_amplitude\": %.6g}",
            main_eval.refine.samples, main_eval.refine.iterations, main_eval.refine.rms_before,
            main_eval.refine.rms_after, main_eval.refine.min_amplitude, main_eval.refine.max_amplitude);
      if (args->field)
        printf(
            ", \"field\": \"%s\", \"rms_error\": {\"ensemble\": %.6g, \"linear\": %.6g, \"isotropic\": %.6g, "
            "\"pca\": %.6g}, \"max_error\": {\"ensemble\": %.6g, \"linear\": %.6g, \"isotropic\": %.6g, "
            "\"pca\": %.6g}",
            args->field, errors[0].rms, errors[1].rms, errors[2].rms, errors[3].rms, errors[0].max,
            errors[1].max, errors[2].max, errors[3].max);
      if (args->has_slice)
        printf(
            ", \"slice\": {\"axis\": \"%c\", \"at\": %g, \"weight_range\": [%.9g, %.9g], "
            "\"density_range\": [%.9g, %.9g]}",
            'x' + args->slice_axis, args->slice_at, slice_range[0], slice_range[1], slice_range[2],
            slice_range[3]);
      printf("}\n");
    } else {
      printf("%s: %zu points, %zu tetrahedra (%s), method %s%s%s\n", args->input, fit.points, fit.tetrahedra,
             topology_name(fit.topology), method_name(fit.method), fit.ghosts ? ", ghosts" : "",
             fit.refined ? ", refined" : "");
      printf(
          "grid %zu x %zu x %zu, %zu points inside: S = %.4f, weight max %.4f, min %.4f, mean %.4f, leakage "
          "%.4f\n",
          s->dims[0], s->dims[1], s->dims[2], s->inside_points, s->S, s->max_weight, s->min_weight,
          s->mean_weight, s->leakage);
      if (args->field)
        printf("field %s, RMS error: ensemble %.4g, linear %.4g, isotropic %.4g, pca %.4g\n", args->field,
               errors[0].rms, errors[1].rms, errors[2].rms, errors[3].rms);
      for (int k = 0; k < args->output_count; ++k) printf("wrote %s\n", args->outputs[k]);
    }
  }
  release_evaluation(&main_eval);
  egk_context_release(context);
  free(given);
  return result;
}
