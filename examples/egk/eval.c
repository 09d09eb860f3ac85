/* egk eval: fit (or refit), optionally refine, resample onto a regular grid and report the paper's
 * eq. 10 statistics, leakage, slice images and, with --field, reconstruction errors against an
 * analytic field for this ensemble, linear interpolation, isotropic, PCA and LM kernels. */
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

/* An analytic test field of the position normalised to the points' bounding box, u in [0,1]^3. */
typedef struct analytic_field {
  const char* name; /* wave, ramp or blob */
  bounds box;
  double centre[3]; /* blob: its centre in u, the data point nearest the box centre */
} analytic_field;

#define EVAL_TEST_POINTS 100000 /* held-out points inside the cells */
#define EVAL_TEST_SEED 20061    /* the same points on every run */
#define BLOB_SIGMA 0.08         /* of the box, in u */

static double field_value(const analytic_field* field, const double x[3]) {
  double u[3];
  const bounds* box = &field->box;
  for (int a = 0; a < 3; ++a)
    u[a] = box->hi[a] > box->lo[a] ? (x[a] - box->lo[a]) / (box->hi[a] - box->lo[a]) : 0.0;
  const double pi = 3.14159265358979323846;
  if (strcmp(field->name, "ramp") == 0) return u[0] + 2.0 * u[1] + 3.0 * u[2];
  if (strcmp(field->name, "blob") == 0) {
    double r2 = 0.0;
    for (int a = 0; a < 3; ++a) r2 += (u[a] - field->centre[a]) * (u[a] - field->centre[a]);
    return exp(-r2 / (2.0 * BLOB_SIGMA * BLOB_SIGMA));
  }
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

/* The field named `name` over the ensemble's points; the blob sits on the point nearest the box centre. */
static analytic_field make_field(egk_ensemble ensemble, const char* name) {
  analytic_field field = {name, {{0, 0, 0}, {1, 1, 1}}, {0.5, 0.5, 0.5}};
  size_t count = 0;
  egk_ensemble_count(ensemble, &count);
  field.box = kernel_bounds(ensemble, count);
  double best = INFINITY;
  egk_kernel k;
  k.struct_size = sizeof k;
  for (size_t i = 0; i < count; ++i) {
    egk_ensemble_get_kernel(ensemble, i, &k);
    double u[3], d2 = 0.0;
    for (int a = 0; a < 3; ++a) {
      const double span = field.box.hi[a] - field.box.lo[a];
      u[a] = span > 0.0 ? (k.center[a] - field.box.lo[a]) / span : 0.0;
      d2 += (u[a] - 0.5) * (u[a] - 0.5);
    }
    if (d2 < best) best = d2, memcpy(field.centre, u, sizeof u);
  }
  return field;
}

static egk_status apply_field(egk_ensemble ensemble, const analytic_field* field) {
  size_t count = 0;
  egk_ensemble_count(ensemble, &count);
  double* values = malloc(sizeof(double) * (count ? count : 1));
  if (!values) return EGK_ERROR_OUT_OF_MEMORY;
  egk_kernel k;
  k.struct_size = sizeof k;
  for (size_t i = 0; i < count; ++i) {
    egk_ensemble_get_kernel(ensemble, i, &k);
    values[i] = field_value(field, k.center);
  }
  const egk_status status = egk_ensemble_set_values(ensemble, values, count, 0);
  free(values);
  return status;
}

typedef struct error_stats {
  double rms, max;
} error_stats;

static void add_error(error_stats* e, double got, double exact) {
  const double d = got - exact;
  e->rms += d * d;
  if (fabs(d) > e->max) e->max = fabs(d);
}

/* Error of `field_values` (a volume field) against the analytic field at the inside grid points. */
static error_stats grid_error(const double* field_values, const double* inside, const egk_eval_stats* s,
                              const analytic_field* field) {
  error_stats e = {0.0, 0.0};
  size_t n = 0, v = 0;
  for (size_t k = 0; k < s->dims[2]; ++k)
    for (size_t j = 0; j < s->dims[1]; ++j)
      for (size_t i = 0; i < s->dims[0]; ++i, ++v) {
        if (inside[v] == 0.0) continue;
        const double x[3] = {s->origin[0] + i * s->spacing[0], s->origin[1] + j * s->spacing[1],
                             s->origin[2] + k * s->spacing[2]};
        add_error(&e, field_values[v], field_value(field, x));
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

/* Refinement with options other than the library's defaults (--outside-weight, --cutoff) is a second
 * step after a fit without it; the default refinement is egk_fit's own. */
static int refines_after_fit(const cli_args* args) {
  egk_refine_options defaults;
  egk_refine_options_default(&defaults);
  return args->fit.refine &&
         (args->refine.outside_weight != defaults.outside_weight || args->refine.cutoff != defaults.cutoff);
}

int make_ensemble(egk_context context, cli_args* args, egk_method method, const char* kernels_path,
                  egk_ensemble* out, egk_refine_stats* refine_stats) {
  egk_fit_options fit = args->fit;
  fit.method = method;
  const int refine_after = !kernels_path && refines_after_fit(args);
  if (refine_after) fit.refine = 0;
  progress_state progress = {now_seconds(), isatty(STDERR_FILENO) && (!args->json || isatty(STDOUT_FILENO)),
                             0};
  fit.progress = progress_callback;
  fit.progress_user_data = &progress;
  egk_load_options load;
  egk_load_options_default(&load);
  load.format = "csv"; /* --kernels takes the kernel CSV, whatever the file's name */
  egk_status status =
      kernels_path ? egk_ensemble_load(context, kernels_path, &load, &fit, out) : egk_fit(context, &fit, out);
  if (progress.shown) fputc('\n', stderr);
  if (status != EGK_OK) return report_failure(kernels_path ? "kernels" : "fit", status);
  if (refine_after) {
    status = egk_ensemble_refine(*out, &args->refine, refine_stats);
    if (status != EGK_OK) return report_failure("refine", status);
  } else if (refine_stats) {
    refine_stats->samples = 0; /* no separate refinement step: nothing to report */
  }
  return 0;
}

/* Fits with `method` (or loads the kernels of kernels_path), sets the field, refines if asked, evaluates.
 * 0 or an exit code. */
static int fit_and_evaluate(egk_context context, cli_args* args, egk_method method,
                            const analytic_field* field, const char* kernels_path, evaluation* out) {
  memset(out, 0, sizeof *out);
  out->refine.struct_size = sizeof out->refine;
  const int made = make_ensemble(context, args, method, kernels_path, &out->ensemble, &out->refine);
  if (made != 0) return made;
  egk_status status = EGK_OK;
  if (field) { /* the amplitudes depend on the geometry only; set_values computes the terms again */
    status = apply_field(out->ensemble, field);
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
static error_stats evaluation_error(const evaluation* e, egk_volume_field which,
                                    const analytic_field* field) {
  const egk_eval_stats* s = &e->stats;
  const size_t total = s->dims[0] * s->dims[1] * s->dims[2];
  double* values = malloc(sizeof(double) * total);
  double* inside = malloc(sizeof(double) * total);
  error_stats err = {NAN, NAN};
  if (values && inside) {
    egk_volume_copy_field(e->volume, which, values, total);
    egk_volume_copy_field(e->volume, EGK_FIELD_INSIDE, inside, total);
    err = grid_error(values, inside, s, field);
  }
  free(values);
  free(inside);
  return err;
}

/* Reconstruction errors against the analytic field: at held-out points (EVAL_TEST_POINTS drawn uniformly
 * by volume inside the cells, EVAL_TEST_SEED) and at the inside grid points, for each variant. */
enum { FIELD_ENSEMBLE, FIELD_PLAIN, FIELD_LINEAR, FIELD_ISOTROPIC, FIELD_PCA, FIELD_LM, FIELD_VARIANTS };
static const char* const kVariantNames[FIELD_VARIANTS] = {"ensemble",  "plain", "linear",
                                                          "isotropic", "pca",   "lm"};

typedef struct field_errors {
  error_stats held_out[FIELD_VARIANTS], grid[FIELD_VARIANTS];
  double
      overshoot[FIELD_VARIANTS]; /* largest excess beyond the data's range at the held-out points, / range */
} field_errors;

typedef struct test_points {
  size_t count;
  double* xyz;    /* interleaved */
  double* exact;  /* the analytic field */
  double* linear; /* piecewise-linear interpolation of the values in the cells */
  double lo, hi;  /* the data's range (the values at the points) */
} test_points;

static int make_test_points(egk_ensemble ensemble, const analytic_field* field, test_points* t) {
  memset(t, 0, sizeof *t);
  t->count = EVAL_TEST_POINTS;
  t->xyz = malloc(3 * sizeof(double) * t->count);
  t->exact = malloc(sizeof(double) * t->count);
  t->linear = malloc(sizeof(double) * t->count);
  if (!t->xyz || !t->exact || !t->linear) return report_failure("test points", EGK_ERROR_OUT_OF_MEMORY);
  const egk_status status = egk_ensemble_cell_points(ensemble, t->count, EVAL_TEST_SEED, t->xyz, t->linear);
  if (status != EGK_OK) return report_failure("test points", status);
  for (size_t i = 0; i < t->count; ++i) t->exact[i] = field_value(field, t->xyz + 3 * i);
  size_t count = 0;
  egk_ensemble_count(ensemble, &count);
  t->lo = INFINITY, t->hi = -INFINITY;
  egk_kernel k;
  k.struct_size = sizeof k;
  for (size_t i = 0; i < count; ++i) {
    egk_ensemble_get_kernel(ensemble, i, &k);
    if (k.value < t->lo) t->lo = k.value;
    if (k.value > t->hi) t->hi = k.value;
  }
  return 0;
}

static void release_test_points(test_points* t) {
  free(t->xyz), free(t->exact), free(t->linear);
}

static error_stats held_out_error(const test_points* t, const double* got, double* overshoot) {
  error_stats e = {0.0, 0.0};
  double excess = 0.0;
  for (size_t i = 0; i < t->count; ++i) {
    add_error(&e, got[i], t->exact[i]);
    if (got[i] - t->hi > excess) excess = got[i] - t->hi;
    if (t->lo - got[i] > excess) excess = t->lo - got[i];
  }
  e.rms = sqrt(e.rms / (double)t->count);
  *overshoot = t->hi > t->lo ? excess / (t->hi - t->lo) : 0.0;
  return e;
}

/* The ensemble's field at the test points; 0 or an exit code. */
static int sample_error(egk_ensemble ensemble, const cli_args* args, const test_points* t, error_stats* out,
                        double* overshoot) {
  double* got = malloc(sizeof(double) * t->count);
  if (!got) return report_failure("sample", EGK_ERROR_OUT_OF_MEMORY);
  const egk_status status = egk_ensemble_sample(ensemble, &args->eval, t->xyz, t->xyz + 1, t->xyz + 2,
                                                t->count, 3 * sizeof(double), got, NULL);
  if (status == EGK_OK) *out = held_out_error(t, got, overshoot);
  free(got);
  return status == EGK_OK ? 0 : report_failure("sample", status);
}

static int measure_field(egk_context context, cli_args* args, const analytic_field* field,
                         const evaluation* main_eval, field_errors* errors) {
  test_points t;
  int result = make_test_points(main_eval->ensemble, field, &t);
  if (result == 0) {
    errors->grid[FIELD_ENSEMBLE] = evaluation_error(main_eval, EGK_FIELD_DENSITY, field);
    errors->grid[FIELD_LINEAR] = evaluation_error(main_eval, EGK_FIELD_LINEAR, field);
    result = sample_error(main_eval->ensemble, args, &t, &errors->held_out[FIELD_ENSEMBLE],
                          &errors->overshoot[FIELD_ENSEMBLE]);
    errors->held_out[FIELD_LINEAR] = held_out_error(&t, t.linear, &errors->overshoot[FIELD_LINEAR]);
  }
  /* the same fit with the paper's normalised sum, and isotropic / PCA / LM shapes with the ensemble's terms
   */
  const int variants[4] = {FIELD_PLAIN, FIELD_ISOTROPIC, FIELD_PCA, FIELD_LM};
  for (int v = 0; v < 4 && result == 0; ++v) {
    cli_args other_args = *args;
    egk_method method = args->fit.method;
    if (variants[v] == FIELD_PLAIN) other_args.fit.terms = EGK_TERMS_PLAIN;
    if (variants[v] == FIELD_ISOTROPIC) method = EGK_METHOD_ISOTROPIC;
    if (variants[v] == FIELD_PCA) method = EGK_METHOD_PCA;
    if (variants[v] == FIELD_LM) method = EGK_METHOD_LM;
    evaluation other;
    result = fit_and_evaluate(context, &other_args, method, field, NULL, &other);
    if (result == 0) {
      errors->grid[variants[v]] = evaluation_error(&other, EGK_FIELD_DENSITY, field);
      result = sample_error(other.ensemble, args, &t, &errors->held_out[variants[v]],
                            &errors->overshoot[variants[v]]);
    }
    release_evaluation(&other);
  }
  release_test_points(&t);
  return result;
}

static void print_errors_json(const char* key, const error_stats* e, int use_max) {
  printf(", \"%s\": {", key);
  for (int v = 0; v < FIELD_VARIANTS; ++v)
    printf("%s\"%s\": %.6g", v ? ", " : "", kVariantNames[v], use_max ? e[v].max : e[v].rms);
  printf("}");
}

static void print_field_json(const char* name, const field_errors* errors) {
  printf(", \"field\": \"%s\", \"test_points\": %d, \"test_seed\": %d", name, EVAL_TEST_POINTS,
         EVAL_TEST_SEED);
  print_errors_json("rms_error", errors->held_out, 0);
  print_errors_json("max_error", errors->held_out, 1);
  print_errors_json("grid_rms_error", errors->grid, 0);
  print_errors_json("grid_max_error", errors->grid, 1);
  printf(", \"overshoot\": {");
  for (int v = 0; v < FIELD_VARIANTS; ++v)
    printf("%s\"%s\": %.6g", v ? ", " : "", kVariantNames[v], errors->overshoot[v]);
  printf("}");
}

static void print_field_text(const char* name, const field_errors* errors) {
  printf("field %s, error at %d held-out points inside the cells (RMS / max):\n", name, EVAL_TEST_POINTS);
  for (int v = 0; v < FIELD_VARIANTS; ++v)
    printf("  %-10s %.4g / %.4g%s\n", kVariantNames[v], errors->held_out[v].rms, errors->held_out[v].max,
           v == FIELD_ENSEMBLE ? "  (this ensemble)" : "");
}

int command_eval(cli_args* args) {
  if (!args->input) return usage_error("eval needs an INPUT file", NULL);
  egk_context context = NULL;
  double seconds_read = 0.0;
  const int opened = open_input(args, &context, &seconds_read);
  if (opened != 0) return opened;
  evaluation main_eval;
  int result = fit_and_evaluate(context, args, args->fit.method, NULL, args->kernels_path, &main_eval);
  field_errors errors;
  for (int v = 0; v < FIELD_VARIANTS; ++v) errors.held_out[v] = errors.grid[v] = (error_stats){NAN, NAN};
  for (int v = 0; v < FIELD_VARIANTS; ++v) errors.overshoot[v] = NAN;
  double slice_range[4] = {NAN, NAN, NAN, NAN};
  if (result == 0 && args->field) {
    /* the field needs the bounds, which need the kernels: set the values, then evaluate again */
    const analytic_field field = make_field(main_eval.ensemble, args->field);
    release_evaluation(&main_eval);
    result = fit_and_evaluate(context, args, args->fit.method, &field, args->kernels_path, &main_eval);
    if (result == 0) result = measure_field(context, args, &field, &main_eval, &errors);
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
          "\"has_values\": %s, \"seconds\": {\"fit\": %.6f, \"evaluate\": %.6f}",
          args->input, fit.points, fit.unique_points, fit.tetrahedra, topology_name(fit.topology),
          method_name(fit.method), fit.energy == EGK_ENERGY_PAPER ? "paper" : "default", fit.ghosts,
          fit.refined, s->dims[0], s->dims[1], s->dims[2], args->eval.cutoff, s->inside_points, s->S,
          s->max_weight, s->min_weight, s->mean_weight, s->leakage, args->values_missing ? "false" : "true",
          fit.seconds_total, s->seconds);
      if (main_eval.refine.samples > 0)
        printf(
            ", \"refine\": {\"samples\": %zu, \"iterations\": %d, \"rms_before\": %.6g, \"rms_after\": %.6g, "
            "\"min_amplitude\": %.6g, \"max_amplitude\": %.6g}",
            main_eval.refine.samples, main_eval.refine.iterations, main_eval.refine.rms_before,
            main_eval.refine.rms_after, main_eval.refine.min_amplitude, main_eval.refine.max_amplitude);
      if (args->field) print_field_json(args->field, &errors);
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
      if (args->field) print_field_text(args->field, &errors);
      for (int k = 0; k < args->output_count; ++k) printf("wrote %s\n", args->outputs[k]);
    }
  }
  release_evaluation(&main_eval);
  egk_context_release(context);
  return result;
}
