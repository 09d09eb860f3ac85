/* egk — command-line program over the public C API: fit, eval, render, demo, plugins (see kUsage and
 * docs/cli.md). */
#define _XOPEN_SOURCE 700 /* realpath, SIGXFSZ */
#include <egk/egk.h>
#include <limits.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "cli.h"
#include "demo_data.h"
#include "flags.h"

static const char* const kUsage =
    "usage: egk COMMAND [flags]   (egk COMMAND --help lists a command's flags and defaults)\n"
    "  egk fit INPUT [[--format NAME] -o OUT]... [flags]     fit one kernel per point, export it\n"
    "  egk eval INPUT [flags]                                resample; eq. 10, slices, errors\n"
    "  egk render INPUT [flags] -o IMAGE.png                 X-ray or composited image\n"
    "  egk demo [-o OUT]... [flags]                          fit the embedded demo grid\n"
    "  egk merge PART.vdb... -o OUT.vdb [flags]              sum per-rank VDB files\n"
    "  egk plugins                                           the readers and exporters found\n"
    "  egk help [COMMAND] | egk help --markdown COMMAND | egk --help | egk --version\n"
    "Manual: docs/cli.md (installed: share/doc/egk/cli.md).\n";

static const char* const kPluginsUsage =
    "usage: egk plugins  list the readers and exporters found\n"
    "  Each reader, exporter and kernel reader with its kind, name, extensions, description and file\n"
    "  (EGK_PLUGIN_PATH folders first, then the library's egk/plugins folder; EGK_PLUGIN_DEBUG=1 traces\n"
    "  the search). It takes no flags.\n";

int usage_error(const char* message, const char* detail) {
  fprintf(stderr, "egk: %s%s%s\n(egk --help lists the commands, egk COMMAND --help their flags)\n", message,
          detail ? " " : "", detail ? detail : "");
  return 2;
}

int report_failure(const char* what, egk_status status) {
  fprintf(stderr, "egk: %s failed: %s (%s)\n", what, egk_last_error_message(), egk_status_string(status));
  return 1;
}

double now_seconds(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* ---- progress bar on stderr (fits and exports that take over a second, only on a terminal) ---- */
int progress_callback(void* user, egk_phase phase, double fraction) {
  progress_state* state = (progress_state*)user;
  static const char* const names[] = {"triangulate", "guides", "fit", "export"};
  if (!state->enabled || now_seconds() - state->start < 1.0) return 0;
  const int width = 40, filled = (int)(fraction * width + 0.5);
  fprintf(stderr, "\r%-11s [", (unsigned)phase < 4 ? names[phase] : "");
  for (int k = 0; k < width; ++k) fputc(k < filled ? '#' : '.', stderr);
  fprintf(stderr, "] %3d%%", (int)(100.0 * fraction + 0.5));
  state->shown = 1;
  return 0;
}

/* ---- output ------------------------------------------------------------------------------ */
const char* method_name(egk_method m) {
  static const char* const names[] = {"lm", "praxis", "pca", "isotropic"};
  return (unsigned)m < 4 ? names[m] : "?";
}
const char* topology_name(egk_topology t) {
  return t == EGK_TOPOLOGY_CELLS ? "cells" : "delaunay";
}

static const char* terms_name(egk_terms t) {
  return t == EGK_TERMS_INTERPOLATING ? "interpolating"
         : t == EGK_TERMS_FIRST_ORDER ? "first-order"
                                      : "plain";
}

static void print_summary(egk_ensemble ensemble, const cli_args* args, const char* input_name,
                          double seconds_read, double seconds_export) {
  egk_fit_stats s;
  s.struct_size = sizeof s;
  egk_ensemble_get_stats(ensemble, &s);
  if (args->json) {
    printf(
        "{\"input\": \"%s\", \"points\": %zu, \"unique_points\": %zu, \"tetrahedra\": %zu, "
        "\"topology\": \"%s\", \"method\": \"%s\", \"energy_kind\": \"%s\", \"threads\": %u, "
        "\"seconds\": {\"read\": %.6f, \"triangulate\": %.6f, \"guides\": %.6f, \"fit\": %.6f, "
        "\"terms\": %.6f, \"total\": %.6f, \"export\": %.6f}, \"ghosts\": %zu, \"refined\": %d, "
        "\"terms\": \"%s\", \"sweeps\": %d, \"residual\": {\"before\": %.6g, \"after\": %.6g}, "
        "\"energy\": {\"mean\": %.9g, \"median\": %.9g, \"paper_mean\": %.9g, \"pca_mean\": %.9g}, "
        "\"fallbacks\": %zu, \"degenerate\": %zu, \"bounded\": %zu, "
        "\"boundary\": %zu, \"far_guides\": %zu, \"pulled_in\": %zu, \"flattened\": %zu, "
        "\"oversized\": %zu, \"median_spacing\": %.9g, \"has_values\": %s, \"outputs\": [",
        input_name, s.points, s.unique_points, s.tetrahedra, topology_name(s.topology), method_name(s.method),
        s.energy == EGK_ENERGY_PAPER ? "paper" : "default", s.threads, seconds_read, s.seconds_triangulate,
        s.seconds_guides, s.seconds_fit, s.seconds_terms, s.seconds_total, seconds_export, s.ghosts,
        s.refined, terms_name(s.terms), s.sweeps, s.residual_before, s.residual_after, s.energy_mean,
        s.energy_median, s.paper_energy_mean, s.initial_energy_mean, s.fallbacks, s.degenerate, s.bounded,
        s.boundary, s.far_guides, s.pulled_in, s.flattened, s.oversized, s.median_spacing,
        args->values_missing ? "false" : "true");
    for (int k = 0; k < args->output_count; ++k) printf("%s\"%s\"", k ? ", " : "", args->outputs[k]);
    printf("]}\n");
  } else {
    printf("%s: %zu points (%zu distinct), %zu tetrahedra (%s)\n", input_name, s.points, s.unique_points,
           s.tetrahedra, topology_name(s.topology));
    printf(
        "fit: method %s, energy %s, %u threads: %.3f s (triangulate %.3f, guides %.3f, fit %.3f, "
        "refinement and %s terms %.3f)\n",
        method_name(s.method), s.energy == EGK_ENERGY_PAPER ? "paper" : "default", s.threads, s.seconds_total,
        s.seconds_triangulate, s.seconds_guides, s.seconds_fit, terms_name(s.terms), s.seconds_terms);
    printf(
        "energy: mean %.6g, median %.6g; fallbacks %zu, degenerate %zu, bounded %zu, boundary %zu, "
        "far guides %zu\n",
        s.energy_mean, s.energy_median, s.fallbacks, s.degenerate, s.bounded, s.boundary, s.far_guides);
    printf(
        "size: median nearest-neighbour distance %.6g, largest axis > 3 d8 (8th-neighbour distance): %zu; "
        "guides pulled in %zu, kernels flattened against the hull %zu\n",
        s.median_spacing, s.oversized, s.pulled_in, s.flattened);
    for (int k = 0; k < args->output_count; ++k) printf("wrote %s\n", args->outputs[k]);
  }
}

/* Every output is attempted, each one written whole or not at all (egk_export_file is atomic); each
 * failure is reported, then which outputs were written, and any failure makes the exit code 1. */
int export_outputs(egk_ensemble ensemble, const cli_args* args) {
  int failures = 0, written[MAX_OUTPUTS] = {0};
  for (int k = 0; k < args->output_count; ++k) {
    egk_export_options options = args->export_options;
    options.format = args->output_formats[k];
    progress_state progress = {now_seconds(), isatty(STDERR_FILENO) && (!args->json || isatty(STDOUT_FILENO)),
                               0};
    options.progress = progress_callback;
    options.progress_user_data = &progress;
    const egk_status status = egk_export_file(ensemble, args->outputs[k], &options);
    if (progress.shown) fputc('\n', stderr);
    written[k] = status == EGK_OK;
    if (status != EGK_OK) {
      fprintf(stderr, "egk: export to %s failed: %s (%s)\n", args->outputs[k], egk_last_error_message(),
              egk_status_string(status));
      ++failures;
    }
  }
  if (failures == 0) return 0;
  fprintf(stderr, "egk: %d of %d outputs failed and were left as they were; written:", failures,
          args->output_count);
  for (int k = 0; k < args->output_count; ++k)
    if (written[k]) fprintf(stderr, " %s", args->outputs[k]);
  fprintf(stderr, failures == args->output_count ? " none\n" : "\n");
  return 1;
}

static int fit_and_export(egk_context context, cli_args* args, const char* input_name, double seconds_read) {
  egk_ensemble ensemble = NULL;
  const int made = make_ensemble(context, args, args->fit.method, NULL, &ensemble, NULL);
  if (made != 0) return made;
  const double export_start = now_seconds();
  const int exported = export_outputs(ensemble, args);
  if (exported != 0) {
    egk_ensemble_release(ensemble);
    return exported;
  }
  print_summary(ensemble, args, input_name, seconds_read, now_seconds() - export_start);
  egk_ensemble_release(ensemble);
  return 0;
}

/* Whether the input is read as PLOT3D: --input-format plot3d, or an extension the plot3d reader lists
 * (egk plugins). */
static int plot3d_input(const cli_args* args) {
  if (args->input_format) return strcmp(args->input_format, "plot3d") == 0;
  const char* slash = strrchr(args->input, '/');
  const char* dot = strrchr(slash ? slash : args->input, '.');
  size_t count = 0;
  if (!dot || egk_plugin_count(&count) != EGK_OK) return 0;
  for (size_t i = 0; i < count; ++i) {
    egk_plugin_info info;
    info.struct_size = sizeof info;
    if (egk_plugin_get_info(i, &info) != EGK_OK || info.kind != EGK_PLUGIN_READER ||
        strcmp(info.name, "plot3d") != 0)
      continue;
    for (const char* e = info.extensions; *e;) { /* "bin;xyz;..." */
      const size_t length = strcspn(e, ";");
      if (length == strlen(dot + 1) && strncasecmp(e, dot + 1, length) == 0) return 1;
      e += length + (e[length] == ';');
    }
  }
  return 0;
}

int open_input(cli_args* args, egk_context* out_context, double* seconds) {
  egk_context context = NULL;
  egk_status status = egk_context_create(&context);
  if (status != EGK_OK) return report_failure("context", status);
  egk_read_options read;
  egk_read_options_default_v2(&read);
  read.format = args->input_format;
  read.aux_path = args->q_path;
  read.variable = args->variable;
  read.step = args->step;
  read.cell_data = args->cell_data;
  const double start = now_seconds();
  status = egk_read_file(context, args->input, &read);
  if (status != EGK_OK) {
    egk_context_release(context);
    return report_failure("read", status);
  }
  *seconds = now_seconds() - start;
  int has_values = 1;
  egk_context_get_info(context, NULL, &has_values, NULL);
  /* Values matter unless --kernels brings its own or eval --field replaces them. */
  args->values_missing = !has_values && !args->kernels_path && !args->field;
  if (args->values_missing)
    fprintf(stderr, "egk: warning: %s gives no values%s: every value is 0\n", args->input,
            !args->q_path && plot3d_input(args) ? " (a PLOT3D grid needs its q file: --q QFILE)" : "");
  *out_context = context;
  return 0;
}

static int command_fit(cli_args* args) {
  if (!args->input) return usage_error("fit needs an INPUT file", NULL);
  if (args->output_count == 0 && !args->json) return usage_error("fit needs -o OUT (or --json)", NULL);
  egk_context context = NULL;
  double seconds_read = 0.0;
  const int opened = open_input(args, &context, &seconds_read);
  if (opened != 0) return opened;
  const int result = fit_and_export(context, args, args->input, seconds_read);
  egk_context_release(context);
  return result;
}

static int command_demo(cli_args* args) {
  enum { n = EGK_DEMO_NX * EGK_DEMO_NY * EGK_DEMO_NZ };
  double* buffer = (double*)malloc(4 * n * sizeof(double));
  if (!buffer) return report_failure("demo", EGK_ERROR_OUT_OF_MEMORY);
  egk_demo_grid(buffer, buffer + n, buffer + 2 * n, buffer + 3 * n);
  if (args->output_count == 0) args->outputs[args->output_count++] = "egk_demo_kernels.csv";
  egk_context context = NULL;
  egk_status status = egk_context_create(&context);
  if (status == EGK_OK)
    status = egk_context_set_points(context, buffer, buffer + n, buffer + 2 * n, n, 0, EGK_ARRAY_BORROW);
  if (status == EGK_OK) status = egk_context_set_values(context, buffer + 3 * n, n, 0, EGK_ARRAY_BORROW);
  if (status == EGK_OK) status = egk_context_set_structured(context, EGK_DEMO_NX, EGK_DEMO_NY, EGK_DEMO_NZ);
  int result = status == EGK_OK ? fit_and_export(context, args, "demo (twisted half annulus 40x32x32)", 0.0)
                                : report_failure("demo", status);
  egk_context_release(context);
  free(buffer);
  return result;
}

static int command_plugins(void) {
  size_t count = 0;
  egk_status status = egk_plugin_count(&count);
  if (status != EGK_OK) return report_failure("plugins", status);
  printf("%-9s %-12s %-18s %s\n", "kind", "name", "extensions", "description");
  for (size_t i = 0; i < count; ++i) {
    egk_plugin_info info;
    info.struct_size = sizeof info;
    if (egk_plugin_get_info(i, &info) != EGK_OK) continue;
    const char* kind = info.kind == EGK_PLUGIN_READER     ? "reader"
                       : info.kind == EGK_PLUGIN_EXPORTER ? "exporter"
                                                          : "kernels"; /* a kernel reader (--kernels) */
    printf("%-9s %-12s %-18s %s\n    %s\n", kind, info.name, info.extensions, info.description, info.path);
  }
  if (count == 0) printf("(none found: set EGK_PLUGIN_PATH, or EGK_PLUGIN_DEBUG=1 to trace the search)\n");
  return 0;
}

/* egk merge: sums the per-part files (e.g. one per MPI rank) into one. */
static int command_merge(const cli_args* args) {
  if (args->input_count < 1) return usage_error("merge needs input files", NULL);
  if (args->output_count != 1) return usage_error("merge needs exactly one -o OUT", NULL);
  egk_export_options options = args->export_options;
  options.format = args->output_formats[0];
  const double start = now_seconds();
  const egk_status status =
      egk_merge_files(args->inputs, (size_t)args->input_count, args->outputs[0], &options);
  if (status != EGK_OK) return report_failure("merge", status);
  if (args->json)
    printf("{\"inputs\": %d, \"output\": \"%s\", \"seconds\": %.6f}\n", args->input_count, args->outputs[0],
           now_seconds() - start);
  else
    printf("merged %d files into %s\n", args->input_count, args->outputs[0]);
  return 0;
}

/* ---- files: no output may be an input, name another output, or be unwritable ------------------- */
static int same_existing_file(const char* a, const char* b) {
  struct stat sa, sb;
  return stat(a, &sa) == 0 && stat(b, &sb) == 0 && sa.st_dev == sb.st_dev && sa.st_ino == sb.st_ino;
}

/* The same name for two outputs that may not exist yet: their folders resolved, then the names. */
static int same_output_name(const char* a, const char* b) {
  char folders[2][PATH_MAX], resolved[2][PATH_MAX];
  const char* names[2] = {a, b};
  for (int k = 0; k < 2; ++k) {
    const char* slash = strrchr(names[k], '/');
    const size_t length = slash ? (size_t)(slash - names[k]) : 0;
    snprintf(folders[k], sizeof folders[k], "%.*s", (int)length, names[k]);
    if (!realpath(slash ? (length ? folders[k] : "/") : ".", resolved[k])) return strcmp(a, b) == 0;
    const size_t used = strlen(resolved[k]);
    snprintf(resolved[k] + used, sizeof resolved[k] - used, "/%s", slash ? slash + 1 : names[k]);
  }
  return strcmp(resolved[0], resolved[1]) == 0;
}

/* Checked before any work, so that a bad output costs nothing and never destroys an input. */
static int check_files(const cli_args* args) {
  const char* inputs[MAX_INPUTS + 3];
  int input_count = 0;
  for (int k = 0; k < args->input_count; ++k) inputs[input_count++] = args->inputs[k];
  if (args->q_path) inputs[input_count++] = args->q_path;
  if (args->kernels_path) inputs[input_count++] = args->kernels_path;
  if (args->render.transfer) inputs[input_count++] = args->render.transfer; /* a --tf FILE */
  const char* outputs[MAX_OUTPUTS + 2];
  int output_count = 0;
  for (int k = 0; k < args->output_count; ++k) outputs[output_count++] = args->outputs[k];
  if (args->png_weight) outputs[output_count++] = args->png_weight;
  if (args->png_density) outputs[output_count++] = args->png_density;
  for (int o = 0; o < output_count; ++o) {
    for (int i = 0; i < input_count; ++i)
      if (strcmp(outputs[o], inputs[i]) == 0 || same_existing_file(outputs[o], inputs[i])) {
        fprintf(stderr, "egk: the output %s is the input %s: egk never overwrites an input\n", outputs[o],
                inputs[i]);
        return 2;
      }
    for (int p = 0; p < o; ++p)
      if (same_output_name(outputs[o], outputs[p]) || same_existing_file(outputs[o], outputs[p])) {
        fprintf(stderr, "egk: %s is named twice as an output\n", outputs[o]);
        return 2;
      }
    const egk_status status = egk_check_output(outputs[o]);
    if (status != EGK_OK) {
      fprintf(stderr, "egk: cannot write %s: %s (%s)\n", outputs[o], egk_last_error_message(),
              egk_status_string(status));
      return 1;
    }
  }
  return 0;
}

int main(int argc, char** argv) {
  /* A write past the file size limit then fails with EFBIG, and the output is left as it was, instead of
   * the process being killed half-way with a temporary file behind. */
  signal(SIGXFSZ, SIG_IGN);
  if (argc < 2) return usage_error("no command", NULL);
  if (strcmp(argv[1], "help") == 0 && argc == 4 && strcmp(argv[2], "--markdown") == 0 &&
      command_bit(argv[3])) {
    print_command_markdown(stdout, command_bit(argv[3]));
    return 0;
  }
  if (strcmp(argv[1], "--help") == 0 || strcmp(argv[1], "-h") == 0 || strcmp(argv[1], "help") == 0) {
    if (argc > 2 && command_bit(argv[2])) {
      print_command_help(stdout, command_bit(argv[2]));
      return 0;
    }
    if (argc > 2 && strcmp(argv[2], "plugins") == 0) {
      fputs(kPluginsUsage, stdout);
      return 0;
    }
    if (argc > 2 && strcmp(argv[2], "--markdown") == 0)
      return usage_error("help --markdown needs a command with flags: fit, eval, render, demo or merge,",
                         argc > 3 ? argv[3] : "got none");
    if (argc > 2) return usage_error("no command named", argv[2]);
    fputs(kUsage, stdout);
    return 0;
  }
  if (strcmp(argv[1], "--version") == 0) {
    printf("egk %s\n", egk_version_string());
    return 0;
  }
  if (strcmp(argv[1], "plugins") == 0) {
    if (argc > 2 && (strcmp(argv[2], "--help") == 0 || strcmp(argv[2], "-h") == 0)) {
      fputs(kPluginsUsage, stdout);
      return 0;
    }
    if (argc > 2) return usage_error("plugins takes no arguments, got", argv[2]);
    return command_plugins();
  }
  cli_args args;
  const int parse = parse_args(argc, argv, &args);
  if (parse != 0) return parse < 0 ? 0 : parse;
  const int checked = check_options(&args);
  if (checked != 0) return checked;
  const int files = check_files(&args);
  if (files != 0) return files;
  switch (args.command_bit) {
    case CMD_FIT:
      return command_fit(&args);
    case CMD_DEMO:
      return command_demo(&args);
    case CMD_EVAL:
      return command_eval(&args);
    case CMD_RENDER:
      return command_render(&args);
    default:
      return command_merge(&args);
  }
}
