/* The egk program's flags: one table says which commands take each flag, what it means and its default;
 * parsing, `egk COMMAND --help` and docs/cli.md (checked against it by tests/cli_help_check.sh) all come
 * from it. Values are parsed for their syntax only (a finite number, a whole number, a choice); their
 * ranges are the library's, checked by egk_*_options_check before any work, with its messages. */
#define _XOPEN_SOURCE 700
#include "flags.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- value syntax ------------------------------------------------------------------------------ */

static int bad_value(const char* flag, const char* needs, const char* value) {
  fprintf(stderr, "egk: %s needs %s, got '%s'\n", flag, needs, value);
  return 2;
}

/* A finite number and nothing else: "nan", "inf" and overflowing numbers are refused. */
static int parse_number(const char* value, double* out) {
  char* end = NULL;
  *out = strtod(value, &end);
  return end != value && *end == '\0' && isfinite(*out);
}

/* A whole number >= 0 (within 2^53, so that a double holds it exactly). */
static int parse_count(const char* value, size_t* out) {
  double number = 0.0;
  if (!parse_number(value, &number) || number < 0 || number > 9007199254740992.0 || number != floor(number))
    return 0;
  *out = (size_t)number;
  return 1;
}

static int parse_int(const char* value, int* out) {
  double number = 0.0;
  if (!parse_number(value, &number) || number < -2147483648.0 || number > 2147483647.0 ||
      number != floor(number))
    return 0;
  *out = (int)number;
  return 1;
}

static int parse_unsigned(const char* value, unsigned* out) {
  size_t count = 0;
  if (!parse_count(value, &count) || count > 4294967295u) return 0;
  *out = (unsigned)count;
  return 1;
}

/* "A:B" (n = 1) or "A0,A1,A2:B0,B1,B2" (n = 3): finite numbers (the library checks lo <= hi). */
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
  return 1;
}

/* "AxB": two whole numbers. */
static int parse_pair(const char* text, unsigned* a, unsigned* b) {
  const char* x = strchr(text, 'x');
  if (!x || x == text) return 0;
  char first[32];
  if ((size_t)(x - text) >= sizeof first) return 0;
  memcpy(first, text, (size_t)(x - text));
  first[x - text] = '\0';
  return parse_unsigned(first, a) && parse_unsigned(x + 1, b);
}

static int parse_choice(const char* value, const char* const* names, int count, int* out) {
  for (int k = 0; k < count; ++k)
    if (strcmp(value, names[k]) == 0) {
      *out = k;
      return 1;
    }
  return 0;
}

/* ---- what each flag does ----------------------------------------------------------------------- */

#define NUMBER(target, needs) return parse_number(value, &(target)) ? 0 : bad_value(flag, needs, value)

/* An export flag acts only on some formats: noted, so that one given without such an output is refused. */
static void note_export_flag(cli_args* a, const char* flag, const char* formats) {
  for (int k = 0; k < a->export_flag_count; ++k)
    if (strcmp(a->export_flags[k], flag) == 0) return;
  if (a->export_flag_count == (int)(sizeof a->export_flags / sizeof a->export_flags[0])) return;
  a->export_flags[a->export_flag_count] = flag;
  a->export_flag_formats[a->export_flag_count++] = formats;
}
#define VDB_FLAG note_export_flag(a, flag, "vdb")
#define GLB_FLAG note_export_flag(a, flag, "glb")
#define THINNING_FLAG note_export_flag(a, flag, "glb ply vtk vtu")

static int set_output(cli_args* a, const char* flag, const char* value) {
  if (a->output_count == MAX_OUTPUTS) {
    fprintf(stderr, "egk: more than %d outputs\n", MAX_OUTPUTS);
    return 2;
  }
  (void)flag;
  a->output_formats[a->output_count] = a->format;
  a->format = NULL; /* --format names the next -o only */
  a->outputs[a->output_count++] = value;
  return 0;
}
static int set_format(cli_args* a, const char* flag, const char* value) {
  (void)flag;
  if (a->format) {
    fprintf(stderr, "egk: two --format before one -o: %s, %s\n", a->format, value);
    return 2;
  }
  a->format = value;
  return 0;
}
static int set_json(cli_args* a, const char* flag, const char* value) {
  (void)flag, (void)value;
  a->json = 1;
  return 0;
}
static int set_q(cli_args* a, const char* flag, const char* value) {
  (void)flag;
  a->q_path = value;
  return 0;
}
static int set_input_format(cli_args* a, const char* flag, const char* value) {
  (void)flag;
  a->input_format = value;
  return 0;
}
static int set_variable(cli_args* a, const char* flag, const char* value) {
  (void)flag;
  a->variable = value;
  return 0;
}
static int set_step(cli_args* a, const char* flag, const char* value) {
  if (strcmp(value, "last") == 0) return a->step = -1, 0;
  if (!parse_int(value, &a->step)) return bad_value(flag, "a time step index (0, 1, ...) or last", value);
  return 0;
}
static int set_cell_data(cli_args* a, const char* flag, const char* value) {
  static const char* const names[] = {"average", "centers"};
  int choice = 0;
  if (!parse_choice(value, names, 2, &choice)) return bad_value(flag, "average or centers", value);
  a->cell_data = (egk_cell_data)choice;
  return 0;
}
static int set_method(cli_args* a, const char* flag, const char* value) {
  static const char* const names[] = {"lm", "praxis", "pca", "isotropic"};
  int choice = 0;
  if (!parse_choice(value, names, 4, &choice)) return bad_value(flag, "lm, praxis, pca or isotropic", value);
  a->fit.method = (egk_method)choice;
  a->explicit_fit |= EXPLICIT_METHOD;
  return 0;
}
static int set_energy(cli_args* a, const char* flag, const char* value) {
  static const char* const names[] = {"default", "paper"};
  int choice = 0;
  if (!parse_choice(value, names, 2, &choice)) return bad_value(flag, "default or paper", value);
  a->fit.energy = (egk_energy)choice;
  a->explicit_fit |= EXPLICIT_ENERGY;
  return 0;
}
static int set_topology(cli_args* a, const char* flag, const char* value) {
  static const char* const names[] = {"auto", "delaunay", "cells"};
  int choice = 0;
  if (!parse_choice(value, names, 3, &choice)) return bad_value(flag, "auto, delaunay or cells", value);
  a->fit.topology = (egk_topology)choice;
  return 0;
}
static int set_threads(cli_args* a, const char* flag, const char* value) {
  return parse_unsigned(value, &a->fit.threads) ? 0
                                                : bad_value(flag, "a whole number (0 = all cores)", value);
}
static int set_far_factor(cli_args* a, const char* flag, const char* value) {
  NUMBER(a->fit.far_factor, "a number");
}
static int set_axis_bound(cli_args* a, const char* flag, const char* value) {
  NUMBER(a->fit.axis_bound, "a number");
}
static int set_penalty(cli_args* a, const char* flag, const char* value) {
  NUMBER(a->fit.penalty, "a number");
}
static int set_restarts(cli_args* a, const char* flag, const char* value) {
  return parse_int(value, &a->fit.restarts) ? 0 : bad_value(flag, "a whole number", value);
}
static int set_no_ghosts(cli_args* a, const char* flag, const char* value) {
  (void)flag, (void)value;
  a->fit.ghosts = 0;
  a->explicit_fit |= EXPLICIT_GHOSTS;
  return 0;
}
static int set_no_refine(cli_args* a, const char* flag, const char* value) {
  (void)flag, (void)value;
  a->fit.refine = 0;
  a->explicit_fit |= EXPLICIT_REFINE;
  return 0;
}
static int set_no_compact(cli_args* a, const char* flag, const char* value) {
  (void)flag, (void)value;
  a->fit.compact = 0;
  a->explicit_fit |= EXPLICIT_COMPACT;
  return 0;
}
static int set_terms(cli_args* a, const char* flag, const char* value) {
  static const char* const names[] = {"plain", "first-order", "interpolating"};
  int choice = 0;
  if (!parse_choice(value, names, 3, &choice))
    return bad_value(flag, "plain, first-order or interpolating", value);
  a->fit.terms = (egk_terms)choice;
  a->explicit_fit |= EXPLICIT_TERMS;
  return 0;
}
static int set_faithful(cli_args* a, const char* flag, const char* value) {
  (void)flag, (void)value;
  a->faithful = 1;
  return 0;
}
static int set_voxel_size(cli_args* a, const char* flag, const char* value) {
  VDB_FLAG;
  NUMBER(a->export_options.voxel_size, "a number");
}
static int set_vdb_threshold(cli_args* a, const char* flag, const char* value) {
  VDB_FLAG;
  NUMBER(a->export_options.threshold, "a number");
}
static int set_no_inside_only(cli_args* a, const char* flag, const char* value) {
  (void)value;
  VDB_FLAG;
  a->export_options.inside_only = 0;
  return 0;
}
static int set_gltf_instancing(cli_args* a, const char* flag, const char* value) {
  (void)value;
  GLB_FLAG;
  a->export_options.gltf_instancing = 1;
  return 0;
}
static int set_gltf_splats(cli_args* a, const char* flag, const char* value) {
  (void)value;
  GLB_FLAG;
  a->export_options.gltf_splats = 1;
  return 0;
}
static int set_sphere(cli_args* a, const char* flag, const char* value) {
  GLB_FLAG;
  unsigned rings = 0, segments = 0;
  if (!parse_pair(value, &rings, &segments) || rings > 1000000 || segments > 1000000)
    return bad_value(flag, "RINGSxSEGMENTS", value);
  a->export_options.sphere_rings = (int)rings;
  a->export_options.sphere_segments = (int)segments;
  return 0;
}
static int set_iso(cli_args* a, const char* flag, const char* value) {
  GLB_FLAG;
  NUMBER(a->export_options.iso_level, "a number");
}
static int set_every(cli_args* a, const char* flag, const char* value) {
  THINNING_FLAG;
  if (!parse_count(value, &a->export_options.every) || a->export_options.every < 1)
    return bad_value(flag, "a whole number >= 1", value);
  return 0;
}
static int set_value_range(cli_args* a, const char* flag, const char* value) {
  THINNING_FLAG;
  egk_export_options* x = &a->export_options;
  return parse_range(value, 1, &x->value_min, &x->value_max)
             ? 0
             : bad_value(flag, "LO:HI (finite numbers)", value);
}
static int set_region(cli_args* a, const char* flag, const char* value) {
  THINNING_FLAG;
  egk_export_options* x = &a->export_options;
  return parse_range(value, 3, x->region_min, x->region_max)
             ? 0
             : bad_value(flag, "X0,Y0,Z0:X1,Y1,Z1 (finite numbers)", value);
}
static int set_cutoff(cli_args* a, const char* flag, const char* value) {
  double cutoff = 0.0;
  if (!parse_number(value, &cutoff)) return bad_value(flag, "a number", value);
  a->eval.cutoff = a->refine.cutoff = a->export_options.cutoff = cutoff;
  return 0;
}
static int set_kernels(cli_args* a, const char* flag, const char* value) {
  (void)flag;
  a->kernels_path = value;
  return 0;
}
static int set_grid(cli_args* a, const char* flag, const char* value) {
  return parse_count(value, &a->eval.grid) ? 0 : bad_value(flag, "a whole number", value);
}
static int set_outside_weight(cli_args* a, const char* flag, const char* value) {
  if (!a->refine_flag) a->refine_flag = flag;
  NUMBER(a->refine.outside_weight, "a number");
}
static int set_field(cli_args* a, const char* flag, const char* value) {
  if (strcmp(value, "wave") != 0 && strcmp(value, "ramp") != 0 && strcmp(value, "blob") != 0)
    return bad_value(flag, "wave, ramp or blob", value);
  a->field = value;
  return 0;
}
static int set_slice(cli_args* a, const char* flag, const char* value) {
  if (!((value[0] == 'x' || value[0] == 'y' || value[0] == 'z') && value[1] == '=') ||
      !parse_number(value + 2, &a->slice_at) || a->slice_at < 0 || a->slice_at > 1)
    return bad_value(flag, "AXIS=F with AXIS x, y or z and F in [0, 1]", value);
  a->slice_axis = value[0] - 'x';
  a->has_slice = 1;
  return 0;
}
static int set_png_weight(cli_args* a, const char* flag, const char* value) {
  (void)flag;
  a->png_weight = value;
  return 0;
}
static int set_png_density(cli_args* a, const char* flag, const char* value) {
  (void)flag;
  a->png_density = value;
  return 0;
}
static int set_mode(cli_args* a, const char* flag, const char* value) {
  static const char* const names[] = {"xray", "composite"};
  int choice = 0;
  if (!parse_choice(value, names, 2, &choice)) return bad_value(flag, "xray or composite", value);
  a->render.mode = choice ? EGK_RENDER_COMPOSITE : EGK_RENDER_XRAY;
  return 0;
}
static int set_size(cli_args* a, const char* flag, const char* value) {
  return parse_pair(value, &a->render.width, &a->render.height) ? 0 : bad_value(flag, "WxH", value);
}
static int set_azimuth(cli_args* a, const char* flag, const char* value) {
  NUMBER(a->render.azimuth, "a number");
}
static int set_elevation(cli_args* a, const char* flag, const char* value) {
  NUMBER(a->render.elevation, "a number");
}
static int set_zoom(cli_args* a, const char* flag, const char* value) {
  NUMBER(a->render.zoom, "a number");
}
static int set_perspective(cli_args* a, const char* flag, const char* value) {
  if (!parse_number(value, &a->render.fov) || a->render.fov == 0.0)
    return bad_value(flag, "a field of view in degrees", value);
  return 0;
}
static int set_channel(cli_args* a, const char* flag, const char* value) {
  static const char* const names[] = {"weight", "value", "normalised"};
  int choice = 0;
  if (!parse_choice(value, names, 3, &choice)) return bad_value(flag, "value, weight or normalised", value);
  a->channel = (egk_image_channel)choice;
  if (!a->xray_flag) a->xray_flag = flag;
  return 0;
}
static int set_no_clip(cli_args* a, const char* flag, const char* value) {
  (void)value;
  a->render.clip = 0;
  if (!a->xray_flag) a->xray_flag = flag;
  return 0;
}
static int set_colorbar(cli_args* a, const char* flag, const char* value) {
  (void)value;
  a->colorbar = 1;
  if (!a->xray_flag) a->xray_flag = flag;
  return 0;
}
static int set_tf(cli_args* a, const char* flag, const char* value) {
  if (!a->composite_flag) a->composite_flag = flag;
  a->render.transfer = value;
  return 0;
}
static int set_sheets(cli_args* a, const char* flag, const char* value) {
  if (!a->composite_flag) a->composite_flag = flag;
  return parse_int(value, &a->render.sheets) ? 0 : bad_value(flag, "a whole number", value);
}

/* ---- the table ---------------------------------------------------------------------------------- */

enum { FIT = CMD_FIT, EVAL = CMD_EVAL, RENDER = CMD_RENDER, DEMO = CMD_DEMO, MERGE = CMD_MERGE };
#define FITTING (FIT | EVAL | RENDER | DEMO)
#define EXPORTING (FIT | EVAL | DEMO)

static const flag_spec kFlags[] = {
    {"--q", "QFILE", FIT | EVAL | RENDER, "input",
     "second file for the reader: the PLOT3D solution (q) file giving the values", "none: values 0", set_q},
    {"--input-format", "NAME", FIT | EVAL | RENDER, "input", "reader by name (see egk plugins)",
     "by extension", set_input_format},
    {"--variable", "V", FIT | EVAL | RENDER, "input",
     "which scalar: PLOT3D density, momentum_x, momentum_y, momentum_z, energy or 0-4; CSV a column name or "
     "index",
     "PLOT3D density; CSV column value", set_variable},
    {"--step", "N", FIT | EVAL | RENDER, "input",
     "time step of a file that holds several (Exodus II): 0-based, or last; other files hold one and refuse "
     "any step but 0",
     "0: the first", set_step},
    {"--cell-data", "HOW", FIT | EVAL | RENDER, "input",
     "a field the file gives on its cells: average (each point gets the volume-weighted mean of its cells) "
     "or centers (one kernel per cell, at its centre; refused for a file whose field is at its points)",
     "average", set_cell_data},
    {"--kernels", "K.csv", EVAL | RENDER, "input",
     "use these kernels (a kernel CSV of egk fit) instead of fitting; INPUT still gives the points and the "
     "mesh",
     "fit", set_kernels},
    {"--method", "lm|praxis|pca|isotropic", FITTING, "fit",
     "lm Levenberg-Marquardt, praxis NLopt's PRAXIS (the paper's method), pca the initial guess only, "
     "isotropic spheres of the RMS guide distance",
     NULL, set_method},
    {"--energy", "default|paper", FITTING, "fit",
     "default: eq. 6 plus a log-axis penalty towards the PCA shape; paper: eq. 6 alone", NULL, set_energy},
    {"--topology", "auto|delaunay|cells", FITTING, "fit",
     "delaunay (CGAL), cells (the file's cells, hexahedra split into 5 tetrahedra), auto = cells when the "
     "input "
     "has them",
     NULL, set_topology},
    {"--threads", "N", FITTING | MERGE, "fit", "worker threads, 0 = all cores; results do not depend on N",
     NULL, set_threads},
    {"--far-factor", "F", FITTING, "fit",
     "a circumcenter farther than F x the tetrahedron's longest edge at the point is replaced by the "
     "opposite "
     "face's",
     NULL, set_far_factor},
    {"--axis-bound", "B", FITTING, "fit", "semi-axes within [0.001, B] x the point's largest guide distance",
     NULL, set_axis_bound},
    {"--penalty", "MU", FITTING, "fit", "weight of the default energy's penalty", NULL, set_penalty},
    {"--restarts", "K", FITTING, "fit",
     "LM, where the fit stays poor: the algebraic start, then up to K (0-6) rotated starts; 0 = no search",
     NULL, set_restarts},
    {"--no-ghosts", NULL, FITTING, "fit",
     "no ghost splats (by default mirrored tetrahedra across the boundary shape the boundary points' guide "
     "points)",
     "ghosts", set_no_ghosts},
    {"--no-refine", NULL, FITTING, "fit",
     "no partition-of-unity amplitudes after the fit (all amplitudes 1, as the paper)", "refine",
     set_no_refine},
    {"--no-compact", NULL, FITTING, "fit",
     "Delaunay topology: the paper's guide points and shapes (by default guides lie within 1.5 d8 of the "
     "point, d8 its 8th-nearest-neighbour distance, the semi-axes are grown by 1.3 to at most 3 d8, and "
     "kernels leave the convex hull by at most min(d8/2, the median nearest-neighbour distance))",
     "compact", set_no_compact},
    {"--outside-weight", "W", FITTING, "fit",
     "refinement: weight of the target-0 samples just outside the boundary (less leakage, larger S)", NULL,
     set_outside_weight},
    {"--terms", "plain|first-order|interpolating", FITTING, "fit",
     "the kernels' first-order terms: plain = the paper's normalised sum of values, first-order = gradients "
     "from the mesh neighbours, interpolating = gradients and coefficients that meet the data at the points",
     NULL, set_terms},
    {"--faithful", NULL, FITTING, "fit",
     "the paper's method as written: --method praxis --energy paper --no-ghosts --no-refine --no-compact "
     "--terms plain "
     "(flags given explicitly still apply)",
     "off", set_faithful},
    {"-o", "OUT", EXPORTING | MERGE, "output",
     "output file, repeatable; format by extension: .csv kernels, .ply 3D Gaussian splats, .vtk/.vtu "
     "ParaView, "
     ".vdb OpenVDB, .glb glTF ellipsoids (or splats: --gltf-splats)",
     "none", set_output},
    {"--output", "OUT", EXPORTING | MERGE, "output", "the same as -o", "none", set_output},
    {"--format", "NAME", EXPORTING | MERGE, "output", "exporter of the next -o only (see egk plugins)",
     "by extension", set_format},
    {"--voxel-size", "H", EXPORTING, "export",
     "vdb: voxel edge length; one whose splat would exceed the work budget is refused",
     "longest side of the kernel centres' box / 256, grown by steps of 2^(1/16) where the splat would exceed "
     "its "
     "budget",
     set_voxel_size},
    {"--vdb-threshold", "T", EXPORTING | MERGE, "export", "vdb: voxels are active where the weight exceeds T",
     NULL, set_vdb_threshold},
    {"--no-inside-only", NULL, EXPORTING, "export",
     "vdb: voxels outside the mesh are active too, wherever the weight exceeds the threshold (by default "
     "only voxels inside the mesh are, so that the volume looks like the data)",
     "inside only", set_no_inside_only},
    {"--gltf-instancing", NULL, EXPORTING, "export",
     "glb: one unit sphere per kernel through EXT_mesh_gpu_instancing, 16 value classes", "merged mesh",
     set_gltf_instancing},
    {"--gltf-splats", NULL, EXPORTING, "export",
     "glb: the kernels as 3D Gaussian splats, one POINTS primitive through KHR_gaussian_splatting (a loader "
     "without it draws coloured points)",
     "ellipsoid meshes", set_gltf_splats},
    {"--sphere", "RxS", EXPORTING, "export", "glb: UV-sphere resolution, R rings (2-64) x S segments (3-128)",
     NULL, set_sphere},
    {"--iso", "L", EXPORTING, "export", "glb: draw the iso-surface g = L, L in (0, 1)", NULL, set_iso},
    {"--every", "K", EXPORTING, "export", "glb ply vtk vtu: keep kernels 0, K, 2K, ... (input order)", "1",
     set_every},
    {"--value-range", "LO:HI", EXPORTING, "export", "glb ply vtk vtu: keep kernels with LO <= value <= HI",
     "all", set_value_range},
    {"--region", "X0,Y0,Z0:X1,Y1,Z1", EXPORTING, "export",
     "glb ply vtk vtu: keep kernels whose centre lies in the box", "everywhere", set_region},
    {"--cutoff", "C", EXPORTING, "export",
     "kernels truncated where g < C (vdb; eval: the resampler; the refinement too)", NULL, set_cutoff},
    {"--grid", "N", EVAL, "eval", "N points per axis spanning the bounding box of the points", NULL,
     set_grid},
    {"--field", "wave|ramp|blob", EVAL, "eval",
     "replace the values by an analytic field (blob: a narrow Gaussian, sigma 0.08 of the box) and report "
     "the "
     "errors at 100000 held-out points inside the cells and at the grid points: this ensemble, its plain "
     "normalised sum, linear interpolation, isotropic, PCA and LM kernels",
     "none", set_field},
    {"--slice", "AXIS=F", EVAL, "eval", "the grid slice at fraction F in [0, 1] along x, y or z", "none",
     set_slice},
    {"--png-weight", "W.png", EVAL, "eval", "write that slice's weight image (needs --slice)", "none",
     set_png_weight},
    {"--png-density", "D.png", EVAL, "eval", "write that slice's normalised density image (needs --slice)",
     "none", set_png_density},
    {"--mode", "xray|composite", RENDER, "render", "whole-kernel footprints, or sheet-buffer compositing",
     NULL, set_mode},
    {"--size", "WxH", RENDER, "render", "image size in pixels (1-16384 each)", NULL, set_size},
    {"--azimuth", "A", RENDER, "render", "orbit camera: degrees around +z from +x", NULL, set_azimuth},
    {"--elevation", "E", RENDER, "render", "orbit camera: degrees towards +z", NULL, set_elevation},
    {"--zoom", "Z", RENDER, "render", "1 = the bounding sphere fills the shorter side", NULL, set_zoom},
    {"--perspective", "FOV", RENDER, "render",
     "perspective camera with this field of view, degrees across the shorter side, in (0, 179)",
     "orthographic", set_perspective},
    {"--channel", "value|weight|normalised", RENDER, "render",
     "X-ray: value (the field integrated along the ray: inside the mesh, normalised in depth; with "
     "--no-clip or without a mesh sum f F), weight (sum F) or normalised (the field's mean along the ray)",
     "value", set_channel},
    {"--no-clip", NULL, RENDER, "render",
     "X-ray: integrate along the whole ray (by default only inside the mesh: the boundary faces clip "
     "each pixel's ray)",
     "clip", set_no_clip},
    {"--colorbar", NULL, RENDER, "render",
     "X-ray: add a colour bar labelled with the range beside the image (the PNG grows by 120 x 40 pixels)",
     "off: exactly --size pixels", set_colorbar},
    {"--tf", "viridis|grey|step:V|FILE", RENDER, "render",
     "composite: transfer function preset or file (a regular file of at most 1 MiB)", "viridis", set_tf},
    {"--sheets", "N", RENDER, "render",
     "composite: number of sheets, 1-100000 (refused where the estimated work exceeds 2^32 pixel-sheet "
     "updates)",
     NULL, set_sheets},
    {"-o", "IMAGE.png", RENDER, "output",
     "X-ray: the channel through viridis, its range in the PNG's text chunks egk:min and egk:max; "
     "composite: RGBA; either exactly --size pixels",
     "required", set_output},
    {"--json", NULL, EXPORTING | RENDER | MERGE, "output",
     "print one JSON object instead of the text summary", "off", set_json},
};

const flag_spec* flag_table(size_t* count) {
  *count = sizeof kFlags / sizeof kFlags[0];
  return kFlags;
}

static const flag_spec* find_flag(const char* name, unsigned command, int* known_elsewhere) {
  *known_elsewhere = 0;
  for (size_t k = 0; k < sizeof kFlags / sizeof kFlags[0]; ++k)
    if (strcmp(kFlags[k].name, name) == 0) {
      if (kFlags[k].commands & command) return &kFlags[k];
      *known_elsewhere = 1;
    }
  return NULL;
}

/* ---- parsing ------------------------------------------------------------------------------------ */

static const struct {
  const char* name;
  unsigned bit;
  const char* usage;
} kCommands[] = {
    {"fit", CMD_FIT, "egk fit INPUT [flags]  fit one kernel per point and export it"},
    {"eval", CMD_EVAL, "egk eval INPUT [flags]  fit (or read --kernels), resample, report eq. 10 and errors"},
    {"render", CMD_RENDER, "egk render INPUT [flags] -o IMAGE.png  X-ray or composited image of the kernels"},
    {"demo", CMD_DEMO,
     "egk demo [flags]  fit the embedded 40x32x32 demo grid (-o default egk_demo_kernels.csv)"},
    {"merge", CMD_MERGE, "egk merge PART.vdb... -o OUT.vdb [flags]  sum per-rank VDB files into one"},
};

unsigned command_bit(const char* name) {
  for (size_t k = 0; k < sizeof kCommands / sizeof kCommands[0]; ++k)
    if (strcmp(kCommands[k].name, name) == 0) return kCommands[k].bit;
  return 0;
}

void init_args(cli_args* args, const char* command);

/* A flag's default as the library's _default() functions give it (init_args), so that the help cannot
 * drift from the library; the table's text for the rest (words such as "none", "by extension"). */
static const char* default_of(const flag_spec* f, char* buffer, size_t size) {
  static const char* const methods[] = {"lm", "praxis", "pca", "isotropic"};
  static const char* const energies[] = {"default", "paper"};
  static const char* const topologies[] = {"auto", "delaunay", "cells"};
  static const char* const terms[] = {"plain", "first-order", "interpolating"};
  static const char* const modes[] = {"xray", "composite"};
  cli_args d;
  init_args(&d, "fit");
  if (f->apply == set_method && (unsigned)d.fit.method < 4) return methods[d.fit.method];
  if (f->apply == set_energy && (unsigned)d.fit.energy < 2) return energies[d.fit.energy];
  if (f->apply == set_topology && (unsigned)d.fit.topology < 3) return topologies[d.fit.topology];
  if (f->apply == set_terms && (unsigned)d.fit.terms < 3) return terms[d.fit.terms];
  if (f->apply == set_mode && (unsigned)d.render.mode < 2) return modes[d.render.mode];
  if (f->apply == set_threads)
    snprintf(buffer, size, "%u", d.fit.threads);
  else if (f->apply == set_far_factor)
    snprintf(buffer, size, "%g", d.fit.far_factor);
  else if (f->apply == set_axis_bound)
    snprintf(buffer, size, "%g", d.fit.axis_bound);
  else if (f->apply == set_penalty)
    snprintf(buffer, size, "%g", d.fit.penalty);
  else if (f->apply == set_restarts)
    snprintf(buffer, size, "%d", d.fit.restarts);
  else if (f->apply == set_outside_weight)
    snprintf(buffer, size, "%g", d.refine.outside_weight);
  else if (f->apply == set_vdb_threshold)
    snprintf(buffer, size, "%g", d.export_options.threshold);
  else if (f->apply == set_sphere)
    snprintf(buffer, size, "%dx%d", d.export_options.sphere_rings, d.export_options.sphere_segments);
  else if (f->apply == set_iso)
    snprintf(buffer, size, "%g", d.export_options.iso_level);
  else if (f->apply == set_cutoff)
    snprintf(buffer, size, "%g", d.eval.cutoff);
  else if (f->apply == set_grid)
    snprintf(buffer, size, "%zu", (size_t)d.eval.grid);
  else if (f->apply == set_size)
    snprintf(buffer, size, "%ux%u", d.render.width, d.render.height);
  else if (f->apply == set_azimuth)
    snprintf(buffer, size, "%g", d.render.azimuth);
  else if (f->apply == set_elevation)
    snprintf(buffer, size, "%g", d.render.elevation);
  else if (f->apply == set_zoom)
    snprintf(buffer, size, "%g", d.render.zoom);
  else if (f->apply == set_sheets)
    snprintf(buffer, size, "%d", d.render.sheets);
  else
    return f->default_text ? f->default_text : "?"; /* an enum value without a name */
  return buffer;
}

void print_command_help(FILE* out, unsigned command) {
  for (size_t c = 0; c < sizeof kCommands / sizeof kCommands[0]; ++c)
    if (kCommands[c].bit == command) fprintf(out, "usage: %s\n", kCommands[c].usage);
  const char* group = "";
  for (size_t k = 0; k < sizeof kFlags / sizeof kFlags[0]; ++k) {
    const flag_spec* f = &kFlags[k];
    if (!(f->commands & command)) continue;
    if (strcmp(group, f->group) != 0) fprintf(out, "%s flags:\n", group = f->group);
    char left[64];
    snprintf(left, sizeof left, "%s%s%s", f->name, f->value_name ? " " : "",
             f->value_name ? f->value_name : "");
    char buffer[64];
    fprintf(out, "  %-30s %s [default: %s]\n", left, f->help, default_of(f, buffer, sizeof buffer));
  }
}

/* The same table as markdown, for docs/cli.md (tests/cli_help_check.sh compares them). */
void print_command_markdown(FILE* out, unsigned command) {
  fprintf(out, "| flag | meaning | default |\n|---|---|---|\n");
  for (size_t k = 0; k < sizeof kFlags / sizeof kFlags[0]; ++k) {
    const flag_spec* f = &kFlags[k];
    if (!(f->commands & command)) continue;
    fprintf(out, "| `%s", f->name);
    if (f->value_name) fputc(' ', out);
    for (const char* c = f->value_name ? f->value_name : ""; *c; ++c) /* '|' would end the cell */
      *c == '|' ? fputs("\\|", out) : fputc(*c, out);
    char buffer[64];
    fprintf(out, "` | %s | %s |\n", f->help, default_of(f, buffer, sizeof buffer));
  }
}

void init_args(cli_args* args, const char* command) {
  memset(args, 0, sizeof *args);
  args->command = command;
  args->command_bit = command_bit(command);
  egk_fit_options_default_v2(&args->fit);
  egk_export_options_default_v2(&args->export_options);
  egk_eval_options_default(&args->eval);
  egk_refine_options_default(&args->refine);
  egk_render_options_default_v2(&args->render);
  args->channel = EGK_IMAGE_VALUE;
}

/* Flags that became the default: refused with what to use instead. */
static int retired_flag(const char* word) {
  const char* instead = NULL;
  if (strcmp(word, "--ghosts") == 0) instead = "ghost splats are the default (--no-ghosts turns them off)";
  if (strcmp(word, "--refine") == 0) instead = "refinement is the default (--no-refine turns it off)";
  if (strcmp(word, "--inside-only") == 0)
    instead = "vdb voxels are inside the mesh by default (--no-inside-only turns it off)";
  if (!instead) return 0;
  fprintf(stderr, "egk: %s is no flag any more: %s\n", word, instead);
  return 1;
}

/* --faithful: the paper's method for every fit field not set by its own flag. */
static void apply_faithful(cli_args* a) {
  if (!(a->explicit_fit & EXPLICIT_METHOD)) a->fit.method = EGK_METHOD_PRAXIS;
  if (!(a->explicit_fit & EXPLICIT_ENERGY)) a->fit.energy = EGK_ENERGY_PAPER;
  if (!(a->explicit_fit & EXPLICIT_GHOSTS)) a->fit.ghosts = 0;
  if (!(a->explicit_fit & EXPLICIT_REFINE)) a->fit.refine = 0;
  if (!(a->explicit_fit & EXPLICIT_TERMS)) a->fit.terms = EGK_TERMS_PLAIN;
  if (!(a->explicit_fit & EXPLICIT_COMPACT)) a->fit.compact = 0;
}

int parse_args(int argc, char** argv, cli_args* args) {
  init_args(args, argv[1]);
  if (!args->command_bit) {
    fprintf(stderr, "egk: unknown command '%s' (egk --help lists them)\n", argv[1]);
    return 2;
  }
  for (int k = 2; k < argc; ++k) {
    const char* word = argv[k];
    if (strcmp(word, "--help") == 0 || strcmp(word, "-h") == 0) {
      print_command_help(stdout, args->command_bit);
      return -1;
    }
    if (word[0] == '-' && word[1] != '\0') {
      int elsewhere = 0;
      const flag_spec* flag = find_flag(word, args->command_bit, &elsewhere);
      if (!flag && retired_flag(word)) return 2;
      if (!flag) {
        fprintf(stderr, "egk: %s is %s of 'egk %s' (egk %s --help lists its flags)\n", word,
                elsewhere ? "not a flag" : "no flag", args->command, args->command);
        return 2;
      }
      const char* value = NULL;
      if (flag->value_name) {
        if (k + 1 >= argc) {
          fprintf(stderr, "egk: %s needs a value (%s)\n", word, flag->value_name);
          return 2;
        }
        value = argv[++k];
      }
      const int applied = flag->apply(args, word, value);
      if (applied != 0) return applied;
    } else if (args->input_count < MAX_INPUTS && (!args->input || args->command_bit == CMD_MERGE)) {
      if (!args->input) args->input = word;
      args->inputs[args->input_count++] = word;
    } else {
      fprintf(stderr, "egk: unexpected argument '%s'\n", word);
      return 2;
    }
  }
  if (args->format) {
    fprintf(stderr, "egk: --format %s names the exporter of the next -o, but none follows\n", args->format);
    return 2;
  }
  if (args->faithful) apply_faithful(args);
  return 0;
}

/* The format of output k: its --format, else its extension (lower case). */
static void output_format(const cli_args* args, int k, char* format, size_t size) {
  const char* name = args->output_formats[k];
  if (!name) {
    const char* slash = strrchr(args->outputs[k], '/');
    const char* dot = strrchr(slash ? slash : args->outputs[k], '.');
    name = dot ? dot + 1 : "";
  }
  size_t n = 0;
  for (; name[n] && n + 1 < size; ++n)
    format[n] = (char)(name[n] >= 'A' && name[n] <= 'Z' ? name[n] + 32 : name[n]);
  format[n] = '\0';
}

/* Whether some output (-o; egk merge's output is a vdb) has one of the space-separated formats. An output
 * of another exporter (a plugin's own, which may take any field) or of no format (refused later with its
 * own message) counts as taking every flag. */
static int some_output_in(const cli_args* args, const char* formats) {
  static const char* const built_in = " csv ply vtk vtu glb vdb ";
  if (args->command_bit == CMD_MERGE) return strstr(formats, "vdb") != NULL;
  for (int k = 0; k < args->output_count; ++k) {
    char format[32], padded[40];
    output_format(args, k, format, sizeof format);
    snprintf(padded, sizeof padded, " %s ", format);
    if (!format[0] || !strstr(built_in, padded)) return 1;
    const size_t length = strlen(format);
    for (const char* p = formats; length > 0 && (p = strstr(p, format)) != NULL; p += length)
      if ((p == formats || p[-1] == ' ') && (p[length] == ' ' || p[length] == '\0')) return 1;
  }
  return 0;
}

static const char* export_needs(const char* formats) {
  return strcmp(formats, "vdb") == 0   ? "a .vdb output"
         : strcmp(formats, "glb") == 0 ? "a .glb output"
                                       : "a .glb, .ply, .vtk or .vtu output";
}

/* A flag that would not act with the others given is refused (exit 2). */
static int check_combinations(const cli_args* args) {
  const int composite = args->render.mode == EGK_RENDER_COMPOSITE;
  const char* idle = NULL;
  const char* needs = NULL;
  if (args->composite_flag && !composite) idle = args->composite_flag, needs = "--mode composite";
  if (args->xray_flag && composite) idle = args->xray_flag, needs = "--mode xray";
  if (args->refine_flag && !args->fit.refine)
    idle = args->refine_flag, needs = "refinement (not --no-refine)";
  if (args->refine_flag && args->kernels_path) idle = args->refine_flag, needs = "a fit (not --kernels)";
  if ((args->png_weight || args->png_density) && !args->has_slice)
    idle = args->png_weight ? "--png-weight" : "--png-density", needs = "--slice";
  for (int k = 0; !idle && k < args->export_flag_count; ++k)
    if (!some_output_in(args, args->export_flag_formats[k]))
      idle = args->export_flags[k], needs = export_needs(args->export_flag_formats[k]);
  for (int k = 0; !idle && args->export_options.gltf_splats && k < args->export_flag_count; ++k)
    if (strcmp(args->export_flags[k], "--sphere") == 0 || strcmp(args->export_flags[k], "--iso") == 0)
      idle = args->export_flags[k], needs = "ellipsoid meshes (not --gltf-splats)";
  if (!idle) return 0;
  fprintf(stderr, "egk %s: %s acts only with %s\n", args->command, idle, needs);
  return 2;
}

/* The library's checks of every option this command will use, before any work: its message, exit 2. */
int check_options(cli_args* args) {
  if (check_combinations(args) != 0) return 2;
  const unsigned c = args->command_bit;
  egk_status status = EGK_OK;
  args->eval.threads = args->refine.threads = args->render.threads = args->export_options.threads =
      args->fit.threads;
  if (c & (FITTING)) status = egk_fit_options_check(&args->fit);
  if (status == EGK_OK && (c & FITTING) && args->fit.refine) status = egk_refine_options_check(&args->refine);
  if (status == EGK_OK && (c & EVAL)) status = egk_eval_options_check(&args->eval);
  if (status == EGK_OK && (c & RENDER)) status = egk_render_options_check(&args->render);
  if (status == EGK_OK && (c & (EXPORTING | MERGE))) status = egk_export_options_check(&args->export_options);
  if (status == EGK_OK) return 0;
  fprintf(stderr, "egk %s: %s\n", args->command, egk_last_error_message());
  return 2;
}
