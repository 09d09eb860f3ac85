/* Shared parts of the egk program. */
#ifndef EGK_CLI_H
#define EGK_CLI_H
#include <egk/egk.h>
#include <stddef.h>

#define MAX_OUTPUTS 8
#define MAX_INPUTS 4096 /* egk merge */

typedef struct cli_args {
  const char* command;
  unsigned command_bit; /* CMD_* of flags.h */
  const char* input;
  const char* inputs[MAX_INPUTS]; /* every positional argument (egk merge takes many) */
  int input_count;
  const char* q_path;
  const char* input_format; /* --input-format: the reader */
  const char* variable;
  int step;                /* --step: time step (0-based, -1 = the last) */
  egk_cell_data cell_data; /* --cell-data */
  const char* outputs[MAX_OUTPUTS];
  const char* output_formats[MAX_OUTPUTS]; /* the --format just before each -o (NULL: by extension) */
  const char* format;                      /* a --format waiting for its -o */
  int output_count;
  int json;
  /* the library's option structs, from its defaults, changed by the flags */
  egk_fit_options fit;
  egk_export_options export_options;
  egk_refine_options refine;
  egk_eval_options eval;
  egk_render_options render;
  int faithful;          /* --faithful: the paper's method for the fit fields below not set explicitly */
  unsigned explicit_fit; /* EXPLICIT_* bits: fit fields set by their own flag */
  /* eval */
  const char* field;
  const char* kernels_path;
  int has_slice, slice_axis;
  double slice_at;
  const char* png_weight;
  const char* png_density;
  /* render */
  egk_image_channel channel;
  const char* composite_flag; /* the first composite-only flag given (--tf, --sheets) */
  const char* xray_flag;      /* the first X-ray-only flag given (--channel) */
  const char* refine_flag;    /* the first flag that needs refinement (--outside-weight) */
  int values_missing;         /* the input gave no values (a PLOT3D grid without --q): all are 0 */
  int colorbar;               /* render --colorbar: the X-ray PNG gets a colour bar beside the image */
  /* export flags given, each with the output formats it acts on ("vdb", "glb", "glb ply vtk vtu") */
  const char* export_flags[16];
  const char* export_flag_formats[16];
  int export_flag_count;
} cli_args;

enum {
  EXPLICIT_METHOD = 1,
  EXPLICIT_ENERGY = 2,
  EXPLICIT_GHOSTS = 4,
  EXPLICIT_REFINE = 8,
  EXPLICIT_TERMS = 16,
  EXPLICIT_COMPACT = 32
};

typedef struct progress_state {
  double start;
  int enabled;
  int shown;
} progress_state;

int usage_error(const char* message, const char* detail);
int report_failure(const char* what, egk_status status);
double now_seconds(void);
int progress_callback(void* user, egk_phase phase, double fraction);
const char* method_name(egk_method m);
const char* topology_name(egk_topology t);

/* Reads args->input (and --q, --input-format, --variable) into a new context; 0 or an exit code. */
int open_input(cli_args* args, egk_context* out_context, double* seconds);

/* Writes the ensemble to every -o output with its --format and the export options; 0 or an exit code. */
int export_outputs(egk_ensemble ensemble, const cli_args* args);

/* egk eval (eval.c) */
int command_eval(cli_args* args);
/* Fits (or, given kernels_path, loads that kernel CSV for the context's points: egk_ensemble_load) and
 * refines if args->refine; 0 or an exit code. refine_stats may be NULL. */
int make_ensemble(egk_context context, cli_args* args, egk_method method, const char* kernels_path,
                  egk_ensemble* out, egk_refine_stats* refine_stats);

/* egk render (render.c) */
int command_render(cli_args* args);

#endif
