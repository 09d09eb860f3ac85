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
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "cli.h"
#include "demo_data.h"

static const char* const kUsage =
    "usage:\n"
    "  egk fit INPUT [--q QFILE] [--input-format NAME] [--variable V] [--method lm|praxis|pca|isotropic]\n"
    "                [--energy default|paper] [--topology auto|delaunay|cells] [--threads N]\n"
    "                [--far-factor F] [--axis-bound B] [--penalty MU] [--restarts K] [--ghosts]\n"
    "                [[--format NAME] -o OUT]... [export options] [--json]\n"
    "  egk eval INPUT [fit options | --kernels K.csv] [--ghosts] [--refine [--outside-weight W]] [--grid N]\n"
    "                [--cutoff C] [--field wave|ramp]\n"
    "                [--slice x|y|z=F --png-weight W.png --png-density D.png] [-o OUT]... [--json]\n"
    "  egk render INPUT [fit options | --kernels K.csv] [--refine] [--ghosts] [--mode xray|composite]\n"
    "                [--size WxH] [--azimuth A] [--elevation E] [--zoom Z]\n"
    "                [--channel value|weight|normalised] [--tf viridis|grey|step:V|FILE] [--sheets N]\n"
    "                -o IMAGE.png [--json]\n"
    "  egk demo [-o OUT]... [--method ...] [--energy ...] [--topology ...] [--threads N] [--json]\n"
    "  egk merge PART.vdb... -o OUT.vdb [--vdb-threshold T] [--json]\n"
    "  egk plugins\n"
    "  egk --version | --help\n"
    "export options: --voxel-size H --vdb-threshold T --inside-only (vdb); --gltf-instancing --sphere RxS\n"
    "                --iso L (glb); --every K --value-range LO:HI --region X0,Y0,Z0:X1,Y1,Z1 (glb ply vtk "
    "vtu)\n"
    "See docs/cli.md.\n";

int usage_error(const char* message, const char* detail) {
  fprintf(stderr, "egk: %s%s%s\n%s", message, detail ? " " : "", detail ? detail : "", kUsage);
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

/* ---- progress bar on stderr (only for long fits, only on a terminal) ----------------------- */
int progress_callback(void* user, egk_phase phase, double fraction) {
  progress_state* state = (progress_state*)user;
  static const char* const names[] = {"triangulate", "guides", "fit"};
  if (!state->enabled || now_seconds() - state->start < 1.0) return 0;
  const int width = 40, filled = (int)(fraction * width + 0.5);
  fprintf(stderr, "\r%-11s [", names[phase]);
  for (int k = 0; k < width; ++k) fputc(k < filled ? '#' : '.', stderr);
  fprintf(stderr, "] %3d%%", (int)(100.0 * fraction + 0.5));
  state->shown = 1;
  return 0;
}

/* ---- argument parsing -------------------------------------------------------------------- */
static int parse_choice(const char* value, const char* const* names, int count, int* out) {
  for (int k = 0; k < count; ++k)
    if (strcmp(value, names[k]) == 0) {
      *out = k;
      return 1;
    }
  return 0;
}

/* A finite number and nothing else: "nan", "inf" and overflowing numbers are refused. */
static int parse_number(const char* value, double* out) {
  char* end = NULL;
  *out = strtod(value, &end);
  return end != value && *end == '\0' && isfinite(*out);
}

/* "A:B" (n = 1) or "A0,A1,A2:B0,B1,B2" (n = 3): numbers with lo[i] <= hi[i]. */
static int parse_range(const char* text, int n, double* lo, double* hi) {
  const char* p = text;
  for (int side = 0; side < 2; ++side)
    for (int i = 0; i < n; ++i) {
      char* end = NULL;
      const double v = strtod(p, &end);
      const char expected = i + 1 < n ? ',' : side == 0 ? ':' : '\0';
      if (end == p || *end != expected || !isfinite(v)) return 0;
      (side == 0 ? lo : hi)[i] = v;
      p = end + (expected != '\0');
    }
  for (int i = 0; i < n; ++i)
    if (lo[i] > hi[i]) return 0;
  return 1;
}

static int parse_args(int argc, char** argv, cli_args* args) {
  static const char* const methods[] = {"lm", "praxis", "pca", "isotropic"};
  static const char* const energies[] = {"default", "paper"};
  static const char* const topologies[] = {"auto", "delaunay", "cells"};
  memset(args, 0, sizeof *args);
  egk_fit_options_default(&args->fit);
  egk_export_options* ex = &args->export_options;
  egk_export_options_default(ex);
  args->grid = 64;
  args->cutoff = 1e-3;
  args->azimuth = args->elevation = NAN;
  args->command = argv[1];
  for (int k = 2; k < argc; ++k) {
    const char* flag = argv[k];
    const int has_value = k + 1 < argc;
    const char* value = has_value ? argv[k + 1] : NULL;
    int choice = 0;
    double number = 0.0;
#define NEED_VALUE()                                               \
  if (!has_value) return usage_error("missing value after", flag); \
  ++k
    if (strcmp(flag, "--json") == 0) {
      args->json = 1;
    } else if (strcmp(flag, "-o") == 0 || strcmp(flag, "--output") == 0) {
      NEED_VALUE();
      if (args->output_count == MAX_OUTPUTS) return usage_error("too many outputs", NULL);
      args->output_formats[args->output_count] = args->format;
      args->format = NULL; /* --format names the next -o only */
      args->outputs[args->output_count++] = value;
    } else if (strcmp(flag, "--q") == 0) {
      NEED_VALUE();
      args->q_path = value;
    } else if (strcmp(flag, "--format") == 0) {
      NEED_VALUE();
      if (args->format) return usage_error("two --format before one -o:", value);
      args->format = value;
    } else if (strcmp(flag, "--input-format") == 0) {
      NEED_VALUE();
      args->input_format = value;
    } else if (strcmp(flag, "--voxel-size") == 0) {
      NEED_VALUE();
      if (!parse_number(value, &ex->voxel_size) || !(ex->voxel_size > 0))
        return usage_error("--voxel-size needs a number > 0, got", value);
    } else if (strcmp(flag, "--vdb-threshold") == 0) {
      NEED_VALUE();
      if (!parse_number(value, &ex->threshold) || !(ex->threshold >= 0))
        return usage_error("--vdb-threshold needs a number >= 0, got", value);
    } else if (strcmp(flag, "--inside-only") == 0) {
      ex->inside_only = 1;
    } else if (strcmp(flag, "--gltf-instancing") == 0) {
      ex->gltf_instancing = 1;
    } else if (strcmp(flag, "--sphere") == 0) {
      NEED_VALUE();
      char tail = 0;
      if (sscanf(value, "%dx%d%c", &ex->sphere_rings, &ex->sphere_segments, &tail) != 2 ||
          ex->sphere_rings < 2 || ex->sphere_rings > 64 || ex->sphere_segments < 3 ||
          ex->sphere_segments > 128)
        return usage_error("--sphere needs RINGSxSEGMENTS (2..64 x 3..128), got", value);
    } else if (strcmp(flag, "--iso") == 0) {
      NEED_VALUE();
      if (!parse_number(value, &ex->iso_level) || !(ex->iso_level > 0 && ex->iso_level < 1))
        return usage_error("--iso needs a level in (0, 1), got", value);
    } else if (strcmp(flag, "--every") == 0) {
      NEED_VALUE();
      if (!parse_number(value, &number) || number < 1 || number > 1e15 || number != (double)(size_t)number)
        return usage_error("--every needs a whole number >= 1, got", value);
      ex->every = (size_t)number;
    } else if (strcmp(flag, "--value-range") == 0) {
      NEED_VALUE();
      if (!parse_range(value, 1, &ex->value_min, &ex->value_max))
        return usage_error("--value-range needs LO:HI with LO <= HI, got", value);
    } else if (strcmp(flag, "--region") == 0) {
      NEED_VALUE();
      if (!parse_range(value, 3, ex->region_min, ex->region_max))
        return usage_error("--region needs X0,Y0,Z0:X1,Y1,Z1 with each low <= high, got", value);
    } else if (strcmp(flag, "--variable") == 0) {
      NEED_VALUE();
      args->variable = value;
    } else if (strcmp(flag, "--method") == 0) {
      NEED_VALUE();
      if (!parse_choice(value, methods, 4, &choice)) return usage_error("unknown --method", value);
      args->fit.method = (egk_method)choice;
    } else if (strcmp(flag, "--energy") == 0) {
      NEED_VALUE();
      if (!parse_choice(value, energies, 2, &choice)) return usage_error("unknown --energy", value);
      args->fit.energy = (egk_energy)choice;
    } else if (strcmp(flag, "--topology") == 0) {
      NEED_VALUE();
      if (!parse_choice(value, topologies, 3, &choice)) return usage_error("unknown --topology", value);
      args->fit.topology = (egk_topology)choice;
    } else if (strcmp(flag, "--threads") == 0) {
      NEED_VALUE();
      if (!parse_number(value, &number) || number < 0 || number > 4096 || number != (unsigned)number)
        return usage_error("--threads needs a whole number from 0 to 4096, got", value);
      args->fit.threads = (unsigned)number;
    } else if (strcmp(flag, "--far-factor") == 0) {
      NEED_VALUE();
      if (!parse_number(value, &args->fit.far_factor))
        return usage_error("--far-factor needs a number, got", value);
    } else if (strcmp(flag, "--axis-bound") == 0) {
      NEED_VALUE();
      if (!parse_number(value, &args->fit.axis_bound))
        return usage_error("--axis-bound needs a number, got", value);
    } else if (strcmp(flag, "--ghosts") == 0) {
      args->fit.ghosts = 1;
    } else if (strcmp(flag, "--refine") == 0) {
      args->refine = 1;
    } else if (strcmp(flag, "--outside-weight") == 0) {
      NEED_VALUE();
      if (!parse_number(value, &args->outside_weight) || !(args->outside_weight >= 0))
        return usage_error("--outside-weight needs a number >= 0, got", value);
    } else if (strcmp(flag, "--grid") == 0) {
      NEED_VALUE();
      if (!parse_number(value, &number) || number < 2 || number > 4096 || number != (size_t)number)
        return usage_error("--grid needs a whole number from 2 to 4096, got", value);
      args->grid = (size_t)number;
    } else if (strcmp(flag, "--cutoff") == 0) {
      NEED_VALUE();
      if (!parse_number(value, &args->cutoff) || !(args->cutoff > 0 && args->cutoff < 1))
        return usage_error("--cutoff needs a number in (0, 1), got", value);
    } else if (strcmp(flag, "--mode") == 0) {
      NEED_VALUE();
      if (strcmp(value, "xray") != 0 && strcmp(value, "composite") != 0)
        return usage_error("--mode is xray or composite, got", value);
      args->composite = strcmp(value, "composite") == 0;
    } else if (strcmp(flag, "--perspective") == 0) {
      NEED_VALUE();
      if (!parse_number(value, &args->fov) || !(args->fov > 0 && args->fov < 179))
        return usage_error("--perspective needs a field of view in degrees in (0, 179), got", value);
    } else if (strcmp(flag, "--sheets") == 0) {
      NEED_VALUE();
      if (!parse_number(value, &number) || number < 1 || number > 100000 || number != (int)number)
        return usage_error("--sheets needs a whole number from 1 to 100000, got", value);
      args->sheets = (int)number;
    } else if (strcmp(flag, "--tf") == 0) {
      NEED_VALUE();
      args->transfer = value;
    } else if (strcmp(flag, "--size") == 0) {
      NEED_VALUE();
      if (sscanf(value, "%ux%u", &args->width, &args->height) != 2 || args->width < 1 || args->height < 1 ||
          args->width > 16384 || args->height > 16384)
        return usage_error("--size needs WxH (1 to 16384), got", value);
    } else if (strcmp(flag, "--azimuth") == 0) {
      NEED_VALUE();
      if (!parse_number(value, &args->azimuth)) return usage_error("--azimuth needs a number, got", value);
    } else if (strcmp(flag, "--elevation") == 0) {
      NEED_VALUE();
      if (!parse_number(value, &args->elevation))
        return usage_error("--elevation needs a number, got", value);
    } else if (strcmp(flag, "--zoom") == 0) {
      NEED_VALUE();
      if (!parse_number(value, &args->zoom) || !(args->zoom > 0))
        return usage_error("--zoom needs a number > 0, got", value);
    } else if (strcmp(flag, "--channel") == 0) {
      NEED_VALUE();
      args->channel = value;
    } else if (strcmp(flag, "--kernels") == 0) {
      NEED_VALUE();
      args->kernels_path = value;
    } else if (strcmp(flag, "--field") == 0) {
      NEED_VALUE();
      args->field = value;
    } else if (strcmp(flag, "--slice") == 0) {
      NEED_VALUE();
      if (!((value[0] == 'x' || value[0] == 'y' || value[0] == 'z') && value[1] == '=') ||
          !parse_number(value + 2, &args->slice_at) || args->slice_at < 0 || args->slice_at > 1)
        return usage_error("--slice needs AXIS=F with AXIS x, y or z and F in [0, 1], got", value);
      args->slice_axis = value[0] - 'x';
      args->has_slice = 1;
    } else if (strcmp(flag, "--png-weight") == 0) {
      NEED_VALUE();
      args->png_weight = value;
    } else if (strcmp(flag, "--png-density") == 0) {
      NEED_VALUE();
      args->png_density = value;
    } else if (strcmp(flag, "--restarts") == 0) {
      NEED_VALUE();
      if (!parse_number(value, &number) || number != (int)number)
        return usage_error("--restarts needs a whole number, got", value);
      args->fit.restarts = (int)number;
    } else if (strcmp(flag, "--penalty") == 0) {
      NEED_VALUE();
      if (!parse_number(value, &args->fit.penalty))
        return usage_error("--penalty needs a number, got", value);
    } else if (flag[0] == '-' && flag[1] != '\0') {
      return usage_error("unknown option", flag);
    } else if (args->input_count < MAX_INPUTS && (!args->input || strcmp(args->command, "merge") == 0)) {
      if (!args->input) args->input = flag;
      args->inputs[args->input_count++] = flag;
    } else {
      return usage_error("unexpected argument", flag);
    }
#undef NEED_VALUE
  }
  if (args->format)
    return usage_error("--format names the exporter of the next -o, but none follows:", args->format);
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

/* Kernels whose largest semi-axis exceeds twice their largest guide distance. */
static size_t count_oversized(egk_ensemble ensemble, size_t count) {
  size_t oversized = 0;
  egk_kernel k;
  k.struct_size = sizeof k;
  for (size_t i = 0; i < count; ++i)
    if (egk_ensemble_get_kernel(ensemble, i, &k) == EGK_OK && !(k.flags & EGK_KERNEL_DUPLICATE) &&
        k.axes[0] > 2.0 * k.guide_radius)
      ++oversized;
  return oversized;
}

static void print_summary(egk_ensemble ensemble, const cli_args* args, const char* input_name,
                          double seconds_read, double seconds_export) {
  egk_fit_stats s;
  s.struct_size = sizeof s;
  egk_ensemble_get_stats(ensemble, &s);
  const size_t oversized = count_oversized(ensemble, s.points);
  if (args->json) {
    printf(
        "{\"input\": \"%s\", \"points\": %zu, \"unique_points\": %zu, \"tetrahedra\": %zu, "
        "\"topology\": \"%s\", \"method\": \"%s\", \"energy_kind\": \"%s\", \"threads\": %u, "
        "\"seconds\": {\"read\": %.6f, \"triangulate\": %.6f, \"guides\": %.6f, \"fit\": %.6f, "
        "\"total\": %.6f, \"export\": %.6f}, "
        "\"energy\": {\"mean\": %.9g, \"median\": %.9g, \"paper_mean\": %.9g, \"pca_mean\": %.9g}, "
        "\"fallbacks\": %zu, \"degenerate\": %zu, \"bounded\": %zu, "
        "\"boundary\": %zu, \"far_guides\": %zu, \"oversized\": %zu, \"outputs\": [",
        input_name, s.points, s.unique_points, s.tetrahedra, topology_name(s.topology), method_name(s.method),
        s.energy == EGK_ENERGY_PAPER ? "paper" : "default", s.threads, seconds_read, s.seconds_triangulate,
        s.seconds_guides, s.seconds_fit, s.seconds_total, seconds_export, s.energy_mean, s.energy_median,
        s.paper_energy_mean, s.initial_energy_mean, s.fallbacks, s.degenerate, s.bounded, s.boundary,
        s.far_guides, oversized);
    for (int k = 0; k < args->output_count; ++k) printf("%s\"%s\"", k ? ", " : "", args->outputs[k]);
    printf("]}\n");
  } else {
    printf("%s: %zu points (%zu distinct), %zu tetrahedra (%s)\n", input_name, s.points, s.unique_points,
           s.tetrahedra, topology_name(s.topology));
    printf("fit: method %s, energy %s, %u threads: %.3f s (triangulate %.3f, guides %.3f, fit %.3f)\n",
           method_name(s.method), s.energy == EGK_ENERGY_PAPER ? "paper" : "default", s.threads,
           s.seconds_total, s.seconds_triangulate, s.seconds_guides, s.seconds_fit);
    printf(
        "energy: mean %.6g, median %.6g; fallbacks %zu, degenerate %zu, bounded %zu, boundary %zu, "
        "far guides %zu, largest axis > 2x guide radius: %zu\n",
        s.energy_mean, s.energy_median, s.fallbacks, s.degenerate, s.bounded, s.boundary, s.far_guides,
        oversized);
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
    options.cutoff = args->cutoff;
    options.threads = args->fit.threads;
    const egk_status status = egk_export_file(ensemble, args->outputs[k], &options);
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
  progress_state progress = {now_seconds(), isatty(STDERR_FILENO) && (!args->json || isatty(STDOUT_FILENO)),
                             0};
  args->fit.progress = progress_callback;
  args->fit.progress_user_data = &progress;
  egk_ensemble ensemble = NULL;
  egk_status status = egk_fit(context, &args->fit, &ensemble);
  if (progress.shown) fputc('\n', stderr);
  if (status != EGK_OK) return report_failure("fit", status);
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

int open_input(cli_args* args, egk_context* out_context, double* seconds) {
  egk_context context = NULL;
  egk_status status = egk_context_create(&context);
  if (status != EGK_OK) return report_failure("context", status);
  egk_read_options read;
  egk_read_options_default(&read);
  read.format = args->input_format;
  read.aux_path = args->q_path;
  read.variable = args->variable;
  const double start = now_seconds();
  status = egk_read_file(context, args->input, &read);
  if (status != EGK_OK) {
    egk_context_release(context);
    return report_failure("read", status);
  }
  *seconds = now_seconds() - start;
  *out_context = context;
  return 0;
}

int open_input_and_kernels(cli_args* args, egk_context* out_context, egk_kernel** out_kernels,
                           size_t* count) {
  double seconds_read = 0.0;
  const int opened = open_input(args, out_context, &seconds_read);
  if (opened != 0) return opened;
  *out_kernels = NULL;
  *count = 0;
  if (args->kernels_path && !(*out_kernels = read_kernel_csv(args->kernels_path, count))) {
    egk_context_release(*out_context);
    *out_context = NULL;
    return 1;
  }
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
    printf("%-9s %-12s %-18s %s\n    %s\n", info.kind == EGK_PLUGIN_READER ? "reader" : "exporter", info.name,
           info.extensions, info.description, info.path);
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
  if (args->transfer) inputs[input_count++] = args->transfer; /* a --tf FILE (names match no file) */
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
  if (strcmp(argv[1], "--help") == 0 || strcmp(argv[1], "-h") == 0 || strcmp(argv[1], "help") == 0) {
    fputs(kUsage, stdout);
    return 0;
  }
  if (strcmp(argv[1], "--version") == 0) {
    printf("egk %s\n", egk_version_string());
    return 0;
  }
  cli_args args;
  const int parse = parse_args(argc, argv, &args);
  if (parse != 0) return parse;
  const int files = check_files(&args);
  if (files != 0) return files;
  if (strcmp(args.command, "fit") == 0) return command_fit(&args);
  if (strcmp(args.command, "demo") == 0) return command_demo(&args);
  if (strcmp(args.command, "plugins") == 0) return command_plugins();
  if (strcmp(args.command, "eval") == 0) return command_eval(&args);
  if (strcmp(args.command, "render") == 0) return command_render(&args);
  if (strcmp(args.command, "merge") == 0) return command_merge(&args);
  return usage_error("unknown command", args.command);
}
