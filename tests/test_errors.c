/* The bad-input table (docs/errors.md): every row is a case here. Each case feeds one bad input to the
 * public API, checks that nothing was produced (no ensemble, no file, the context unchanged, a
 * pre-existing target untouched) and records the status and message; the last test then checks every
 * row of docs/errors.md against what was recorded: the same status, and the row's message fragment
 * inside the real message. So the table cannot drift from the library, and no row lacks a test.
 *
 * Run with EGK_PLUGIN_PATH naming a folder that holds only a plugin of the wrong ABI version
 * (tests/CMakeLists.txt), and EGK_ERRORS_DOC = docs/errors.md. */
#define _GNU_SOURCE
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <cmocka.h>
#include <dirent.h>
#include <signal.h>
#include <stdint.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include "test_util.h"

/* ---- what the cases saw -------------------------------------------------------------------------- */

typedef struct {
  char id[8];
  egk_status status;
  char message[1024];
} Outcome;

static Outcome outcomes[160];
static int outcome_count;

/* Records the status of the call just made and the thread's last error message. */
static void record(const char* id, egk_status status) {
  assert_true(outcome_count < (int)(sizeof outcomes / sizeof outcomes[0]));
  Outcome* o = &outcomes[outcome_count++];
  snprintf(o->id, sizeof o->id, "%s", id);
  o->status = status;
  snprintf(o->message, sizeof o->message, "%s", egk_last_error_message());
  assert_int_not_equal(status, EGK_OK);
  assert_true(o->message[0] != '\0');
}

static const char* status_name(egk_status status) {
  static const char* const names[] = {"EGK_OK",
                                      "EGK_ERROR_INVALID_ARGUMENT",
                                      "EGK_ERROR_NULL_POINTER",
                                      "EGK_ERROR_STRUCT_SIZE",
                                      "EGK_ERROR_TOO_FEW_POINTS",
                                      "EGK_ERROR_DEGENERATE",
                                      "EGK_ERROR_NONFINITE",
                                      "EGK_ERROR_CANCELLED",
                                      "EGK_ERROR_OUT_OF_MEMORY",
                                      "EGK_ERROR_IO",
                                      "EGK_ERROR_FORMAT",
                                      "EGK_ERROR_PLUGIN",
                                      "EGK_ERROR_NOT_FOUND",
                                      "EGK_ERROR_OUT_OF_RANGE",
                                      "EGK_ERROR_INTERNAL"};
  return (unsigned)status < sizeof names / sizeof names[0] ? names[status] : "?";
}

/* ---- small inputs ------------------------------------------------------------------------------- */

static char tmp_dir[512];

static const char* tmp_path(const char* name) {
  static char paths[8][600];
  static int next;
  char* path = paths[next++ % 8];
  snprintf(path, sizeof paths[0], "%s/%s", tmp_dir, name);
  return path;
}

static void write_bytes(const char* path, const void* data, size_t size) {
  FILE* file = fopen(path, "wb");
  assert_non_null(file);
  assert_int_equal(fwrite(data, 1, size, file), size);
  assert_int_equal(fclose(file), 0);
}

static void write_text(const char* path, const char* text) {
  write_bytes(path, text, strlen(text));
}

/* n = nx*ny*nz points of a jittered grid, xyz interleaved. */
static double* grid_points(int nx, int ny, int nz) {
  double* xyz = malloc(3 * sizeof(double) * nx * ny * nz);
  unsigned long long seed = 7;
  for (int k = 0, i = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int a = 0; a < nx; ++a, ++i) {
        xyz[3 * i] = a + 0.2 * test_random(&seed);
        xyz[3 * i + 1] = j + 0.2 * test_random(&seed);
        xyz[3 * i + 2] = k + 0.2 * test_random(&seed);
      }
  return xyz;
}

static egk_context context_with(const double* xyz, size_t n) {
  egk_context context = NULL;
  CHECK_OK(egk_context_create(&context));
  CHECK_OK(egk_context_set_points(context, xyz, xyz + 1, xyz + 2, n, 3 * sizeof(double), EGK_ARRAY_COPY));
  return context;
}

/* egk_fit must refuse: no ensemble comes back. */
static void expect_fit_refused(const char* id, egk_context context, const egk_fit_options* options) {
  egk_ensemble ensemble = (egk_ensemble)(uintptr_t)1; /* must be overwritten with NULL */
  const egk_status status = egk_fit(context, options, &ensemble);
  record(id, status);
  assert_null(ensemble);
}

static void fit_refused_points(const char* id, const double* xyz, size_t n) {
  egk_context context = context_with(xyz, n);
  expect_fit_refused(id, context, NULL);
  egk_context_release(context);
}

/* egk_read_file must refuse and leave the (empty) context empty. */
static void expect_read_refused(const char* id, const char* path, const char* format, const char* aux) {
  egk_context context = NULL;
  CHECK_OK(egk_context_create(&context));
  egk_read_options options;
  CHECK_OK(egk_read_options_default(&options));
  options.format = format;
  options.aux_path = aux;
  record(id, egk_read_file(context, path, &options));
  size_t points = 99;
  int values = 9, cells = 9;
  CHECK_OK(egk_context_get_info(context, &points, &values, &cells));
  assert_int_equal(points, 0);
  assert_int_equal(values, 0);
  assert_int_equal(cells, 0);
  egk_context_release(context);
}

/* 64 kernels on a jittered 4x4x4 grid with its cells (Delaunay's hull slivers would make kernels too wide
 * for the default VDB voxel). */
static egk_ensemble small_ensemble(void) {
  double* xyz = grid_points(4, 4, 4);
  egk_context context = context_with(xyz, 64);
  CHECK_OK(egk_context_set_structured(context, 4, 4, 4));
  double values[64];
  for (int i = 0; i < 64; ++i) values[i] = xyz[3 * i] + 2 * xyz[3 * i + 2];
  CHECK_OK(egk_context_set_values(context, values, 64, 0, EGK_ARRAY_COPY));
  egk_fit_options options;
  CHECK_OK(egk_fit_options_default_v2(&options));
  options.threads = 1;
  egk_ensemble ensemble = NULL;
  CHECK_OK(egk_fit(context, &options, &ensemble));
  egk_context_release(context);
  free(xyz);
  return ensemble;
}

/* ---- points and values (egk_fit) ---------------------------------------------------------------- */

static void test_points_and_values(void** state) {
  (void)state;
  double* xyz = grid_points(2, 2, 2);
  xyz[3 * 3 + 1] = NAN;
  fit_refused_points("E01", xyz, 8);
  xyz[3 * 3 + 1] = INFINITY;
  fit_refused_points("E02", xyz, 8);
  xyz[3 * 3 + 1] = 1e200;
  fit_refused_points("E03", xyz, 8);
  free(xyz);

  xyz = grid_points(2, 2, 2);
  egk_context context = context_with(xyz, 8);
  const double values[8] = {1, 2, 3, NAN, 5, 6, 7, 8};
  CHECK_OK(egk_context_set_values(context, values, 8, 0, EGK_ARRAY_BORROW));
  expect_fit_refused("E04", context, NULL);
  record("E05", egk_context_set_values(context, values, 7, 0, EGK_ARRAY_BORROW));
  egk_context_release(context);

  double same[3 * 6];
  for (int i = 0; i < 6; ++i) same[3 * i] = 1.5, same[3 * i + 1] = -2.0, same[3 * i + 2] = 0.25;
  fit_refused_points("E06", same, 6);
  fit_refused_points("E07", xyz, 3);
  double tiny[3 * 8];
  for (int i = 0; i < 24; ++i) tiny[i] = 1e-120 * xyz[i];
  fit_refused_points("E45", tiny, 8);

  double plane[3 * 9], line[3 * 6];
  for (int i = 0; i < 9; ++i) plane[3 * i] = i % 3, plane[3 * i + 1] = i / 3, plane[3 * i + 2] = 2.0;
  for (int i = 0; i < 6; ++i) line[3 * i] = i, line[3 * i + 1] = 2.0 * i, line[3 * i + 2] = -1.0 * i;
  fit_refused_points("E08", plane, 9);
  fit_refused_points("E09", line, 6);
  free(xyz);
}

/* ---- cells -------------------------------------------------------------------------------------- */

static void test_cells(void** state) {
  (void)state;
  double* xyz = grid_points(2, 2, 2);
  egk_context context = context_with(xyz, 8);
  egk_fit_options options;
  CHECK_OK(egk_fit_options_default_v2(&options));
  options.topology = EGK_TOPOLOGY_CELLS;
  const int64_t out_of_range[8] = {0, 1, 2, 3, 4, 5, 6, 8};
  record("E10", egk_context_set_tetrahedra(context, out_of_range, 2, EGK_ARRAY_COPY));
  size_t points = 0;
  int cells = 1;
  CHECK_OK(egk_context_get_info(context, &points, NULL, &cells));
  assert_int_equal(cells, 0);                       /* refused: the context has no cells */
  const int64_t flat[8] = {0, 1, 2, 2, 4, 5, 4, 5}; /* repeated vertices: no volume */
  CHECK_OK(egk_context_set_tetrahedra(context, flat, 2, EGK_ARRAY_COPY));
  expect_fit_refused("E11", context, &options);
  record("E12", egk_context_set_structured(context, 2, 2, 3));
  CHECK_OK(egk_context_set_points(context, xyz, xyz + 1, xyz + 2, 8, 3 * sizeof(double), EGK_ARRAY_COPY));
  expect_fit_refused("E13", context, &options); /* cells topology, but no cells */
  egk_context_release(context);
  free(xyz);
}

/* ---- readers ------------------------------------------------------------------------------------ */

static void plot3d_header(unsigned char* out, uint32_t nx, uint32_t ny, uint32_t nz, int big) {
  const uint32_t dims[3] = {nx, ny, nz};
  for (int d = 0; d < 3; ++d)
    for (int b = 0; b < 4; ++b) out[4 * d + b] = (unsigned char)(dims[d] >> (8 * (big ? 3 - b : b)));
}

static void test_plot3d(void** state) {
  (void)state;
  /* A valid 2x2x2 little-endian float grid: 12 header bytes + 3*8 floats. */
  unsigned char grid[12 + 96];
  plot3d_header(grid, 2, 2, 2, 0);
  for (int i = 0; i < 24; ++i) {
    const float f = (float)((i % 8) >> (i / 8) & 1);
    memcpy(grid + 12 + 4 * i, &f, 4);
  }
  char good[600];
  snprintf(good, sizeof good, "%s", tmp_path("good.xyz")); /* tmp_path's buffers are reused */
  write_bytes(good, grid, sizeof grid);
  write_bytes(tmp_path("truncated.xyz"), grid, sizeof grid - 7);
  expect_read_refused("E14", tmp_path("truncated.xyz"), "plot3d", NULL);

  unsigned char huge[64] = {0};
  plot3d_header(huge, 1u << 30, 1u << 30, 1u << 30, 0);
  write_bytes(tmp_path("huge.xyz"), huge, sizeof huge);
  expect_read_refused("E15", tmp_path("huge.xyz"), "plot3d", NULL);

  /* Dimensions that are plausible in neither byte order (0 in one, > 2^30 in the other). */
  unsigned char neither[12 + 96];
  memcpy(neither, grid, sizeof neither);
  neither[0] = 0, neither[1] = 0, neither[2] = 0, neither[3] = 0x50;
  write_bytes(tmp_path("byteorder.xyz"), neither, sizeof neither);
  expect_read_refused("E16", tmp_path("byteorder.xyz"), "plot3d", NULL);

  /* A q file for a 2x2x3 grid beside the 2x2x2 grid. */
  unsigned char q[12 + 4 * 4 + 5 * 12 * 4] = {0};
  plot3d_header(q, 2, 2, 3, 0);
  write_bytes(tmp_path("other.q"), q, sizeof q);
  expect_read_refused("E17", good, "plot3d", tmp_path("other.q"));

  expect_read_refused("E18", tmp_path("does_not_exist.xyz"), "plot3d", NULL);
}

static void test_vtk_and_csv(void** state) {
  (void)state;
  const char* header = "# vtk DataFile Version 3.0\nt\nBINARY\nDATASET UNSTRUCTURED_GRID\nPOINTS 4 float\n";
  /* Little-endian binary data where VTK mandates big endian: the cell indices come out huge. */
  unsigned char file[1024];
  size_t size = strlen(header);
  memcpy(file, header, size);
  const float corners[12] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1};
  for (int i = 0; i < 12; ++i) { /* the points big endian, as they should be */
    uint32_t bits;
    memcpy(&bits, &corners[i], 4);
    for (int b = 0; b < 4; ++b) file[size++] = (unsigned char)(bits >> (8 * (3 - b)));
  }
  const char* cells = "\nCELLS 1 5\n";
  memcpy(file + size, cells, strlen(cells));
  size += strlen(cells);
  const int32_t little[5] = {4, 0, 1, 2, 3};
  memcpy(file + size, little, sizeof little);
  size += sizeof little;
  const char* types = "\nCELL_TYPES 1\n\0\0\0\x0a\n";
  memcpy(file + size, types, 14 + 5);
  size += 14 + 5;
  write_bytes(tmp_path("little.vtk"), file, size);
  expect_read_refused("E19", tmp_path("little.vtk"), "vtk", NULL);

  write_bytes(tmp_path("truncated.vtk"), file, strlen(header) + 20);
  expect_read_refused("E20", tmp_path("truncated.vtk"), "vtk", NULL);
  write_text(tmp_path("huge.vtk"),
             "# vtk DataFile Version 3.0\nt\nASCII\nDATASET POLYDATA\nPOINTS 4000000000000 float\n0 0 0\n");
  expect_read_refused("E21", tmp_path("huge.vtk"), "vtk", NULL);
  write_text(tmp_path("keyword.vtk"),
             "# vtk DataFile Version 3.0\nt\nASCII\nDATASET POLYDATA\nPOINTS 1 float\n0 0 0\nSPLINES 3\n");
  expect_read_refused("E22", tmp_path("keyword.vtk"), "vtk", NULL);
  write_text(tmp_path("offsets.vtk"),
             "# vtk DataFile Version 5.1\nt\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 4 float\n"
             "0 0 0 1 0 0 0 1 0 0 0 1\nCELLS 2 4\nOFFSETS vtktypeint64\n0 5\nCONNECTIVITY vtktypeint64\n"
             "0 1 2 3\nCELL_TYPES 1\n10\n");
  expect_read_refused("E23", tmp_path("offsets.vtk"), "vtk", NULL);

  write_text(tmp_path("word.csv"), "x,y,z,value\n0,0,0,1\n1,0,zero,2\n");
  expect_read_refused("E24", tmp_path("word.csv"), "csv", NULL);
  write_text(tmp_path("nox.csv"), "a,y,z\n0,0,0\n");
  expect_read_refused("E25", tmp_path("nox.csv"), "csv", NULL);
  write_text(tmp_path("short.csv"), "x,y,z,value\n0,0,0,1\n1,0\n");
  expect_read_refused("E26", tmp_path("short.csv"), "csv", NULL);
  write_text(tmp_path("points.unknown"), "x,y,z\n");
  expect_read_refused("E27", tmp_path("points.unknown"), NULL, NULL);
  /* Only the wrong-ABI dummy plugin provides the "dummy" reader: the refusal says why. */
  expect_read_refused("E28", tmp_path("points.dummy"), "dummy", NULL);
}

/* ---- handles, option structs, cancellation ------------------------------------------------------- */

static int cancel_in_fit(void* user, egk_phase phase, double fraction) {
  (void)fraction;
  int* calls = user;
  return phase == EGK_PHASE_FIT && ++*calls >= 2;
}

static void test_api_misuse(void** state) {
  (void)state;
  egk_fit_options options;
  CHECK_OK(egk_fit_options_default_v2(&options));
  egk_ensemble ensemble = NULL;
  record("E29", egk_fit(NULL, &options, &ensemble));
  assert_null(ensemble);
  double* xyz = grid_points(6, 6, 6);
  egk_context context = context_with(xyz, 216);
  record("E30", egk_fit(context, &options, NULL));
  options.struct_size = sizeof options + 8; /* a newer library's struct */
  expect_fit_refused("E31", context, &options);
  CHECK_OK(egk_fit_options_default_v2(&options));
  options.far_factor = -1.0;
  expect_fit_refused("E32", context, &options);

  CHECK_OK(egk_fit_options_default_v2(&options));
  int calls = 0;
  options.progress = cancel_in_fit;
  options.progress_user_data = &calls;
  options.threads = 2;
  expect_fit_refused("E33", context, &options);
  assert_true(calls >= 2);

  egk_ensemble fitted = small_ensemble();
  record("E34", egk_context_get_info((egk_context)(void*)fitted, NULL, NULL, NULL)); /* wrong kind */
  egk_ensemble_release(fitted);
  size_t count = 0;
  record("E35", egk_ensemble_count(fitted, &count)); /* after release */
  egk_context_release(context);
  record("E36", egk_context_set_points(context, xyz, xyz + 1, xyz + 2, 216, 0, EGK_ARRAY_COPY));
  egk_context_release(context); /* a second release is ignored */
  free(xyz);
}

/* ---- exporters ---------------------------------------------------------------------------------- */

static int leftover_temporaries(const char* name) {
  DIR* dir = opendir(tmp_dir);
  assert_non_null(dir);
  int found = 0;
  (void)name; /* egk's temporary files are ".egk-XXXXXX.tmp" whatever the target's name */
  for (struct dirent* entry; (entry = readdir(dir));) found += strncmp(entry->d_name, ".egk-", 5) == 0;
  closedir(dir);
  return found;
}

static int file_is(const char* path, const char* content) {
  char buffer[256] = {0};
  FILE* file = fopen(path, "rb");
  if (!file) return 0;
  const size_t got = fread(buffer, 1, sizeof buffer - 1, file);
  fclose(file);
  return got == strlen(content) && memcmp(buffer, content, got) == 0;
}

static void test_unwritable_path(void** state) {
  (void)state;
  egk_ensemble ensemble = small_ensemble();
  record("E37", egk_export_file(ensemble, tmp_path("no_such_folder/kernels.csv"), NULL));
  egk_export_options options;
  CHECK_OK(egk_export_options_default_v2(&options));
  options.format = "nonesuch";
  record("E38", egk_export_file(ensemble, tmp_path("kernels.any"), &options));
  egk_ensemble_release(ensemble);
}

/* Nothing half-written: with the file size limited to 1 KiB every exporter's write fails part-way; the
 * pre-existing target must keep its old content and no temporary file may be left beside it. Then,
 * without the limit, the same export replaces the target. */
static void test_atomic_exports(void** state) {
  (void)state;
  egk_ensemble ensemble = small_ensemble();
  static const char* const extensions[] = {"csv", "ply", "vtk", "vtu", "glb", "vdb"};
  signal(SIGXFSZ, SIG_IGN); /* writes past the limit fail with EFBIG instead of killing the process */
  struct rlimit saved;
  assert_int_equal(getrlimit(RLIMIT_FSIZE, &saved), 0);
  int tested = 0;
  for (size_t e = 0; e < sizeof extensions / sizeof extensions[0]; ++e) {
    char name[64];
    snprintf(name, sizeof name, "precious.%s", extensions[e]);
    const char* path = tmp_path(name);
    write_text(path, "precious\n");
    egk_export_options options;
    CHECK_OK(egk_export_options_default_v2(&options));
    options.voxel_size = 0.1; /* 10 voxels per grid spacing (the default, box / 256, is for big data) */
    struct rlimit small = saved;
    small.rlim_cur = 1024;
    assert_int_equal(setrlimit(RLIMIT_FSIZE, &small), 0);
    const egk_status status = egk_export_file(ensemble, path, &options);
    assert_int_equal(setrlimit(RLIMIT_FSIZE, &saved), 0);
    if (status == EGK_ERROR_NOT_FOUND) {
      print_message("no %s exporter in this build\n", extensions[e]);
      fail(); /* every exporter is built by setup.sh: a missing one is a failure, not a skip */
    }
    if (status == EGK_OK) fail_msg("%s: export reported success under a 1 KiB file size limit", name);
    char id[8];
    snprintf(id, sizeof id, "E%d", 39 + (int)e);
    record(id, status);
    if (!file_is(path, "precious\n")) fail_msg("%s: the pre-existing target was changed", name);
    if (leftover_temporaries(name) != 0) fail_msg("%s: a temporary file was left behind", name);
    CHECK_OK(egk_export_file(ensemble, path, &options));
    if (file_is(path, "precious\n")) fail_msg("%s: the successful export did not replace the target", name);
    assert_int_equal(leftover_temporaries(name), 0);
    ++tested;
  }
  assert_int_equal(tested, 6);
  signal(SIGXFSZ, SIG_DFL);
  egk_ensemble_release(ensemble);
}

/* ---- sizes that do not fit, descriptors that lie, magnitudes ------------------------------------- */

static void test_size_overflow(void** state) {
  (void)state;
  double xyz[3 * 8] = {0};
  egk_context context = NULL;
  CHECK_OK(egk_context_create(&context));
  /* 3 * count wraps: the copy would write far out of bounds */
  record("E46", egk_context_set_points(context, xyz, xyz + 1, xyz + 2, SIZE_MAX / 3 + 2, 0, EGK_ARRAY_COPY));
  /* count * stride beyond the address space (borrowed: never read) */
  record("E47", egk_context_set_points(context, xyz, xyz + 1, xyz + 2, (size_t)1 << 40, (size_t)1 << 30,
                                       EGK_ARRAY_BORROW));
  size_t points = 99;
  CHECK_OK(egk_context_get_info(context, &points, NULL, NULL));
  assert_int_equal(points, 0); /* refused calls left the context as it was */
  CHECK_OK(egk_context_set_points(context, xyz, xyz + 1, xyz + 2, 8, 3 * sizeof(double), EGK_ARRAY_BORROW));
  const int64_t cells[4] = {0, 1, 2, 3};
  /* 4 * tet_count wraps: the index check would look at 0 indices and keep 2^62 tetrahedra */
  record("E48", egk_context_set_tetrahedra(context, cells, (size_t)1 << 62, EGK_ARRAY_COPY));
  const double values[8] = {0};
  record("E49", egk_context_set_values(context, values, 8, (SIZE_MAX / 4) & ~(size_t)7, EGK_ARRAY_COPY));
  int has_values = 9, has_cells = 9;
  CHECK_OK(egk_context_get_info(context, &points, &has_values, &has_cells));
  assert_int_equal(points, 8);
  assert_int_equal(has_values, 0);
  assert_int_equal(has_cells, 0);
  egk_ensemble ensemble = (egk_ensemble)(uintptr_t)1;
  egk_kernel kernel;
  memset(&kernel, 0, sizeof kernel);
  kernel.struct_size = sizeof kernel;
  record("E50", egk_ensemble_from_kernels(context, NULL, &kernel, SIZE_MAX / 8, &ensemble));
  assert_null(ensemble);
  egk_context_release(context);
}

/* Plugins whose descriptors lie sit on the plugin path (tests/CMakeLists.txt): listing and lookups go on,
 * and a failed lookup names each refused plugin and why. */
static void test_plugin_descriptors(void** state) {
  (void)state;
  size_t count = 99;
  CHECK_OK(egk_plugin_count(&count));
  for (size_t i = 0; i < count; ++i) {
    egk_plugin_info info;
    info.struct_size = sizeof info;
    CHECK_OK(egk_plugin_get_info(i, &info));
    assert_null(strstr(info.path, "dummy_nullreaders"));
    assert_null(strstr(info.path, "dummy_hugecount"));
  }
  write_text(tmp_path("points.lying"), "x,y,z\n");
  expect_read_refused("E51", tmp_path("points.lying"), "lying", NULL);
  expect_read_refused("E52", tmp_path("points.lying"), "lying", NULL);
}

/* The kernels of a jittered 4x4x4 grid, with its points in a context. */
static egk_context grid_context_and_kernels(egk_kernel** kernels) {
  double* xyz = grid_points(4, 4, 4);
  egk_context context = context_with(xyz, 64);
  free(xyz);
  egk_ensemble ensemble = small_ensemble();
  *kernels = malloc(64 * sizeof **kernels);
  for (size_t i = 0; i < 64; ++i) (*kernels)[i] = test_kernel(ensemble, i);
  egk_ensemble_release(ensemble);
  return context;
}

static void test_kernel_magnitudes(void** state) {
  (void)state;
  egk_kernel* kernels = NULL;
  egk_context context = grid_context_and_kernels(&kernels);
  egk_ensemble ensemble = NULL;
  CHECK_OK(egk_ensemble_from_kernels(context, NULL, kernels, 64, &ensemble)); /* as fitted: accepted */
  egk_ensemble_release(ensemble);
  const double saved = kernels[5].axes[0];
  kernels[5].axes[0] = 1e300; /* its quadric entry 1e-600 is 0: the kernel would fill everything */
  ensemble = (egk_ensemble)(uintptr_t)1;
  record("E53", egk_ensemble_from_kernels(context, NULL, kernels, 64, &ensemble));
  assert_null(ensemble);
  kernels[5].axes[0] = saved;
  kernels[9].axes[2] = 1e-300; /* 1/a^2 = inf */
  ensemble = (egk_ensemble)(uintptr_t)1;
  record("E54", egk_ensemble_from_kernels(context, NULL, kernels, 64, &ensemble));
  assert_null(ensemble);
  free(kernels);
  egk_context_release(context);
  /* the status text fits both its uses: a bad index and a magnitude beyond the documented limit */
  assert_non_null(strstr(egk_status_string(EGK_ERROR_OUT_OF_RANGE), "magnitude"));
}

/* ---- paths: what egk reads and what it may replace ---------------------------------------------- */

static egk_ensemble grid_ensemble_and_vdb(const char* vdb_path) {
  egk_ensemble ensemble = small_ensemble();
  egk_export_options options;
  CHECK_OK(egk_export_options_default_v2(&options));
  options.voxel_size = 0.25;
  if (vdb_path) CHECK_OK(egk_export_file(ensemble, vdb_path, &options));
  return ensemble;
}

static void test_paths(void** state) {
  (void)state;
  write_text(tmp_path("no_extension"), "x,y,z\n0,0,0\n");
  expect_read_refused("E55", tmp_path("no_extension"), NULL, NULL);
  mkdir(tmp_path("a_folder.csv"), 0777);
  expect_read_refused("E56", tmp_path("a_folder.csv"), NULL, NULL);

  egk_ensemble ensemble = grid_ensemble_and_vdb(tmp_path("part.vdb"));
  unlink(tmp_path("dangling.csv"));
  assert_int_equal(symlink(tmp_path("missing/target.csv"), tmp_path("dangling.csv")), 0);
  record("E57", egk_export_file(ensemble, tmp_path("dangling.csv"), NULL));
  unlink(tmp_path("fifo.csv"));
  assert_int_equal(mkfifo(tmp_path("fifo.csv"), 0666), 0);
  record("E58", egk_export_file(ensemble, tmp_path("fifo.csv"), NULL));
  mkdir(tmp_path("folder.csv"), 0777);
  record("E59", egk_export_file(ensemble, tmp_path("folder.csv"), NULL));
  write_text(tmp_path("readonly.csv"), "precious\n");
  assert_int_equal(chmod(tmp_path("readonly.csv"), 0444), 0);
  record("E60", egk_export_file(ensemble, tmp_path("readonly.csv"), NULL));
  assert_true(file_is(tmp_path("readonly.csv"), "precious\n"));
  record("E61", egk_check_output("/dev/null")); /* a device is never replaced (nor written) */

  /* merging a file into itself would read what it is replacing */
  struct stat before, after;
  assert_int_equal(stat(tmp_path("part.vdb"), &before), 0);
  const char* const parts[2] = {tmp_path("part.vdb"), tmp_path("part.vdb")};
  record("E62", egk_merge_files(parts, 2, tmp_path("part.vdb"), NULL));
  assert_int_equal(stat(tmp_path("part.vdb"), &after), 0);
  assert_true(before.st_ino == after.st_ino && before.st_mtime == after.st_mtime);
  /* a control byte in a name is shown as \x01, never written raw into a message */
  egk_export_options options;
  CHECK_OK(egk_export_options_default_v2(&options));
  options.format = "nonesuch\x01";
  record("E63", egk_export_file(ensemble, tmp_path("kernels.csv"), &options));
  assert_int_equal(leftover_temporaries(NULL), 0);
  egk_ensemble_release(ensemble);
}

/* Writing through a link replaces the link's target and keeps the link; a replaced file keeps its mode;
 * a name of 255 bytes (the longest most file systems allow) works. */
static void test_output_rules(void** state) {
  (void)state;
  egk_ensemble ensemble = small_ensemble();
  write_text(tmp_path("target.csv"), "old\n");
  unlink(tmp_path("link.csv"));
  assert_int_equal(symlink("target.csv", tmp_path("link.csv")), 0);
  CHECK_OK(egk_export_file(ensemble, tmp_path("link.csv"), NULL));
  struct stat link_status;
  assert_int_equal(lstat(tmp_path("link.csv"), &link_status), 0);
  assert_true(S_ISLNK(link_status.st_mode));
  assert_false(file_is(tmp_path("target.csv"), "old\n"));

  write_text(tmp_path("mode.csv"), "old\n");
  assert_int_equal(chmod(tmp_path("mode.csv"), 0640), 0);
  CHECK_OK(egk_export_file(ensemble, tmp_path("mode.csv"), NULL));
  struct stat mode_status;
  assert_int_equal(stat(tmp_path("mode.csv"), &mode_status), 0);
  assert_int_equal(mode_status.st_mode & 07777, 0640);
  assert_false(file_is(tmp_path("mode.csv"), "old\n"));

  for (size_t length = 245; length <= 255; length += 5) {
    char name[256];
    memset(name, 'k', length - 4);
    memcpy(name + length - 4, ".csv", 5);
    CHECK_OK(egk_export_file(ensemble, tmp_path(name), NULL));
    struct stat written;
    assert_int_equal(stat(tmp_path(name), &written), 0);
    assert_true(written.st_size > 100);
    unlink(tmp_path(name));
  }
  assert_int_equal(leftover_temporaries(NULL), 0);
  egk_ensemble_release(ensemble);
}

/* ---- callbacks that call back ------------------------------------------------------------------- */

typedef struct {
  egk_ensemble warm;
  egk_context context;
  int calls;
} ReleasingCallback;

/* Releases the warm-start ensemble and the context on its first call, while egk_fit still runs. */
static int release_mid_fit(void* user, egk_phase phase, double fraction) {
  (void)phase;
  (void)fraction;
  ReleasingCallback* r = user;
  if (r->calls++ == 0) {
    egk_ensemble_release(r->warm);
    egk_context_release(r->context);
  }
  return 0;
}

static void test_release_in_progress(void** state) {
  (void)state;
  double* xyz = grid_points(4, 4, 4);
  egk_fit_options options;
  CHECK_OK(egk_fit_options_default_v2(&options));
  options.threads = 1;
  egk_ensemble warm = small_ensemble();
  options.warm_start = warm;
  egk_context context = context_with(xyz, 64);
  CHECK_OK(egk_context_set_structured(context, 4, 4, 4));
  egk_ensemble reference = NULL;
  CHECK_OK(egk_fit(context, &options, &reference)); /* the same fit, nothing released */
  ReleasingCallback releasing = {warm, context, 0};
  options.progress = release_mid_fit;
  options.progress_user_data = &releasing;
  egk_ensemble fitted = NULL;
  CHECK_OK(egk_fit(context, &options, &fitted));
  assert_true(releasing.calls > 0);
  for (size_t i = 0; i < 64; ++i) {
    const egk_kernel a = test_kernel(reference, i), b = test_kernel(fitted, i);
    assert_memory_equal(a.axes, b.axes, sizeof a.axes);
    assert_memory_equal(a.rotation, b.rotation, sizeof a.rotation);
  }
  egk_ensemble_release(fitted);
  egk_ensemble_release(reference);
  free(xyz);
}

static int error_callback_calls;
/* Fails again from inside the callback: the callback must not be re-entered. */
static void failing_error_callback(void* user, egk_status status, const char* message) {
  (void)user;
  (void)status;
  (void)message;
  ++error_callback_calls;
  size_t count = 0;
  egk_ensemble_count(NULL, &count);
}

static void test_error_callback_reentry(void** state) {
  (void)state;
  CHECK_OK(egk_set_error_callback(failing_error_callback, NULL));
  error_callback_calls = 0;
  egk_context context = NULL;
  assert_int_equal(egk_context_get_info(context, NULL, NULL, NULL), EGK_ERROR_NULL_POINTER);
  assert_int_equal(error_callback_calls, 1);
  /* the failing call's message survives what the callback did */
  assert_string_equal(egk_last_error_message(), "context is NULL");
  assert_int_equal(egk_ensemble_count(NULL, NULL), EGK_ERROR_NULL_POINTER);
  assert_int_equal(error_callback_calls, 2);
  CHECK_OK(egk_set_error_callback(NULL, NULL));
}

static void test_render_work(void** state) {
  (void)state;
  egk_ensemble ensemble = small_ensemble();
  egk_render_options options;
  CHECK_OK(egk_render_options_default_v2(&options));
  options.mode = EGK_RENDER_COMPOSITE;
  options.sheets = 100000;
  egk_image image = (egk_image)(uintptr_t)1;
  record("E64", egk_render(ensemble, &options, &image));
  assert_null(image);
  egk_ensemble_release(ensemble);
}

/* ---- numeric guards ----------------------------------------------------------------------------- */

/* The guard every emitted kernel keeps (docs/errors.md, docs/fitting.md): finite, R orthonormal with
 * det +1 (so Q = R diag(1/a^2) R^T is SPD), and semi-axes within [1e-3 r, axis_bound r] of its largest
 * guide distance r, or, for a DEGENERATE kernel, a sphere of at most r (of the fallback radius if r = 0).
 * Returns the number of kernels that break it. */
static int guard_failures(egk_ensemble ensemble, double axis_bound, size_t* degenerate) {
  size_t count = 0;
  CHECK_OK(egk_ensemble_count(ensemble, &count));
  int failures = 0;
  *degenerate = 0;
  for (size_t i = 0; i < count; ++i) {
    const egk_kernel k = test_kernel(ensemble, i);
    int ok = isfinite(k.energy) && isfinite(k.guide_radius);
    for (int j = 0; j < 9; ++j) ok = ok && isfinite(k.rotation[j]) && isfinite(k.quadric[j]);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) {
        double dot = 0.0;
        for (int j = 0; j < 3; ++j) dot += k.rotation[3 * j + r] * k.rotation[3 * j + c];
        ok = ok && fabs(dot - (r == c)) < 1e-9;
      }
    const double* R = k.rotation;
    const double det = R[0] * (R[4] * R[8] - R[5] * R[7]) - R[1] * (R[3] * R[8] - R[5] * R[6]) +
                       R[2] * (R[3] * R[7] - R[4] * R[6]);
    ok = ok && fabs(det - 1.0) < 1e-9;
    const double r = k.guide_radius;
    for (int j = 0; j < 3; ++j) {
      ok = ok && isfinite(k.axes[j]) && k.axes[j] > 0.0;
      if (k.flags & EGK_KERNEL_DEGENERATE)
        ok = ok && (r == 0.0 || k.axes[j] <= r * (1 + 1e-12)) && k.axes[j] == k.axes[0];
      else
        ok = ok && k.axes[j] >= 1e-3 * r * (1 - 1e-9) && k.axes[j] <= axis_bound * r * (1 + 1e-9);
    }
    *degenerate += (k.flags & EGK_KERNEL_DEGENERATE) != 0;
    if (!ok && ++failures <= 3)
      print_message("kernel %zu breaks the guard: axes %g %g %g r %g flags %u det %g\n", i, k.axes[0],
                    k.axes[1], k.axes[2], r, k.flags, det);
  }
  return failures;
}

static void test_numeric_guards(void** state) {
  (void)state;
  /* Two tetrahedra sharing a face: the face's points have 2 guides (on a plane through the point), the
   * apexes one (one tetrahedron only). Both are documented fallbacks: DEGENERATE spheres, never NaN. */
  const double xyz[15] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0.3, 0.3, 1, 0.3, 0.3, -1};
  const int64_t tets[8] = {0, 1, 2, 3, 0, 1, 2, 4};
  egk_context context = context_with(xyz, 5);
  CHECK_OK(egk_context_set_tetrahedra(context, tets, 2, EGK_ARRAY_COPY));
  egk_fit_options options;
  CHECK_OK(egk_fit_options_default_v2(&options));
  options.topology = EGK_TOPOLOGY_CELLS;
  options.ghosts = 0; /* ghosts would close these cells: the guards are for the kernels of bare ones */
  egk_ensemble ensemble = NULL;
  CHECK_OK(egk_fit(context, &options, &ensemble));
  size_t degenerate = 0;
  assert_int_equal(guard_failures(ensemble, options.axis_bound, &degenerate), 0);
  assert_int_equal(degenerate, 5);
  egk_ensemble_release(ensemble);
  egk_context_release(context);

  /* Scattered points at extreme scales (2^-300 ~ 1e-90, 2^300 ~ 1e90) and anisotropy, with LM, PRAXIS and
   * PCA: every kernel keeps the guard, and the fit is scale-equivariant: at 2^+-300 every kernel is the
   * unit-scale kernel with its semi-axes times exactly 2^+-300 and the same rotation and flags (egk
   * multiplies the points by the power of two that brings the largest |coordinate| into [0.5, 1), here
   * exactly back to the unit points; without that, 2^300 gave 400 degenerate kernels of radius 0). */
  const double p300 = ldexp(1.0, 300), m300 = ldexp(1.0, -300);
  const double scales[5][3] = {
      {1, 1, 1}, {m300, m300, m300}, {p300, p300, p300}, {1, 1, 1e-7}, {1e6, 1e-6, 1}};
  enum { n = 400 };
  static double points[3 * n];
  static egk_kernel unit[3][n];
  for (int s = 0; s < 5; ++s) {
    unsigned long long seed = 99;
    for (int i = 0; i < n; ++i)
      for (int d = 0; d < 3; ++d) points[3 * i + d] = scales[s][d] * 1.9 * (test_random(&seed) - 0.5);
    context = context_with(points, n);
    for (int method = EGK_METHOD_LM; method <= EGK_METHOD_PCA; ++method) {
      CHECK_OK(egk_fit_options_default_v2(&options));
      options.method = (egk_method)method;
      options.max_iterations = method == EGK_METHOD_PRAXIS ? 20 : 100;
      CHECK_OK(egk_fit(context, &options, &ensemble));
      const int failures = guard_failures(ensemble, options.axis_bound, &degenerate);
      int unequal = 0;
      for (size_t i = 0; i < n; ++i) {
        const egk_kernel k = test_kernel(ensemble, i);
        if (s == 0) unit[method][i] = k;
        if (s != 1 && s != 2) continue;
        const egk_kernel* u = &unit[method][i];
        int same = k.flags == u->flags && memcmp(k.rotation, u->rotation, sizeof k.rotation) == 0;
        for (int j = 0; j < 3; ++j) same = same && k.axes[j] == u->axes[j] * scales[s][0];
        unequal += !same;
      }
      print_message(
          "scale %g %g %g, method %d: %d guard failures, %zu degenerate of %d, %d not equivariant\n",
          scales[s][0], scales[s][1], scales[s][2], method, failures, degenerate, n, unequal);
      assert_int_equal(failures, 0);
      assert_int_equal(unequal, 0);
      egk_ensemble_release(ensemble);
    }
    egk_context_release(context);
  }
}

/* ---- VDB budget and merge inputs ---------------------------------------------------------------- */

/* The source tree, from EGK_ERRORS_DOC (SOURCE/docs/errors.md). */
static const char* source_path(const char* relative) {
  static char path[1024];
  const char* doc = getenv("EGK_ERRORS_DOC");
  assert_non_null(doc);
  const char* docs = strstr(doc, "/docs/errors.md");
  assert_non_null(docs);
  snprintf(path, sizeof path, "%.*s/%s", (int)(docs - doc), doc, relative);
  return path;
}

/* A merge regression input of the fuzz target (a 2-byte little-endian length L, L bytes of the first
 * part, the rest the second part), merged: must be refused with no output. */
static void merge_refused(const char* id, const char* regression) {
  char name[256];
  snprintf(name, sizeof name, "tests/fuzz/regressions/merge/%s", regression);
  FILE* file = fopen(source_path(name), "rb");
  assert_non_null(file);
  static unsigned char bytes[1 << 17];
  const size_t size = fread(bytes, 1, sizeof bytes, file);
  fclose(file);
  assert_true(size >= 2);
  const size_t declared = (size_t)bytes[0] | (size_t)bytes[1] << 8;
  const size_t first = declared < size - 2 ? declared : size - 2, second = size - 2 - first;
  const char* parts[2] = {tmp_path("merge_part0.vdb"), tmp_path("merge_part1.vdb")};
  write_bytes(parts[0], bytes + 2, first);
  if (second > 0) write_bytes(parts[1], bytes + 2 + first, second);
  unlink(tmp_path("merged.vdb"));
  record(id, egk_merge_files(parts, second > 0 ? 2 : 1, tmp_path("merged.vdb"), NULL));
  assert_int_equal(access(tmp_path("merged.vdb"), F_OK), -1);
  assert_int_equal(leftover_temporaries(NULL), 0);
}

static void test_vdb_limits(void** state) {
  (void)state;
  /* 5 collinear points and 2 off the line: needle kernels; box / 256 voxels would mean 3e9 visits */
  double xyz[3 * 7];
  for (int t = 0; t < 5; ++t) xyz[3 * t] = t, xyz[3 * t + 1] = 2.0 * t, xyz[3 * t + 2] = 3.0 * t;
  const double off[6] = {0.3, 0, 1, 2, 1, 0};
  memcpy(xyz + 15, off, sizeof off);
  egk_context context = context_with(xyz, 7);
  egk_ensemble ensemble = NULL;
  CHECK_OK(egk_fit(context, NULL, &ensemble));
  egk_export_options options;
  CHECK_OK(egk_export_options_default_v2(&options));
  options.voxel_size = 12.0 / 256.0; /* the longest side (z, 12) / 256: the default rule before its cap */
  record("E90", egk_export_file(ensemble, tmp_path("needles.vdb"), &options));
  assert_int_equal(access(tmp_path("needles.vdb"), F_OK), -1);
  egk_ensemble_release(ensemble);
  egk_context_release(context);

  merge_refused("E91", "metadata_name_4gib");
  merge_refused("E92", "leaf_chunk_larger_than_node");
  merge_refused("E93", "transform_nan_voxel_size");
  merge_refused("E94", "kernel_count_overflow");
  merge_refused("E95", "root_children_beyond_file");
  unlink(tmp_path("part_fifo.vdb"));
  assert_int_equal(mkfifo(tmp_path("part_fifo.vdb"), 0666), 0);
  const char* fifo[1] = {tmp_path("part_fifo.vdb")};
  record("E96", egk_merge_files(fifo, 1, tmp_path("merged.vdb"), NULL));
}

#include "errors_readers.inc"

/* ---- the table ---------------------------------------------------------------------------------- */

/* Rows of docs/errors.md: | ID | bad input | call | STATUS | `message fragment` | */
static void test_table_matches(void** state) {
  (void)state;
  const char* doc = getenv("EGK_ERRORS_DOC");
  assert_non_null(doc);
  FILE* file = fopen(doc, "r");
  assert_non_null(file);
  char line[2048];
  int rows = 0, failures = 0;
  int seen[160] = {0};
  while (fgets(line, sizeof line, file)) {
    if (strncmp(line, "| E", 3) != 0) continue;
    char id[8] = {0}, status[64] = {0};
    if (sscanf(line, "| %7s |", id) != 1) continue;
    /* the status is the 4th column, the fragment the text between the first pair of backticks after it */
    const char* column = line;
    for (int c = 0; c < 3 && column; ++c) column = strchr(column + 1, '|');
    assert_non_null(column);
    sscanf(column + 1, " %63[A-Z_]", status);
    column = strchr(column + 1, '|');
    assert_non_null(column);
    const char* open = strchr(column + 1, '`');
    const char* close = open ? strchr(open + 1, '`') : NULL;
    assert_non_null(close);
    char fragment[512] = {0};
    memcpy(fragment, open + 1, (size_t)(close - open - 1));
    ++rows;
    int found = 0;
    for (int k = 0; k < outcome_count; ++k) {
      if (strcmp(outcomes[k].id, id) != 0) continue;
      found = 1;
      seen[k] = 1;
      if (strcmp(status_name(outcomes[k].status), status) != 0 || !strstr(outcomes[k].message, fragment)) {
        print_message("%s: the table says %s `%s`, the library gave %s \"%s\"\n", id, status, fragment,
                      status_name(outcomes[k].status), outcomes[k].message);
        ++failures;
      }
    }
    if (!found) print_message("%s: no case records this row\n", id), ++failures;
  }
  fclose(file);
  for (int k = 0; k < outcome_count; ++k)
    if (!seen[k])
      print_message("%s (%s \"%s\") is not in the table\n", outcomes[k].id, status_name(outcomes[k].status),
                    outcomes[k].message),
          ++failures;
  print_message("%d rows, %d cases recorded, %d mismatches\n", rows, outcome_count, failures);
  assert_true(rows >= 25);
  assert_int_equal(failures, 0);
}

int main(void) {
  snprintf(tmp_dir, sizeof tmp_dir, "%s/errors", test_tmp_dir());
  mkdir(tmp_dir, 0777);
  DIR* dir = opendir(tmp_dir); /* start empty: an interrupted earlier run may have left files */
  for (struct dirent* entry; dir && (entry = readdir(dir));)
    if (strcmp(entry->d_name, ".") != 0 && strcmp(entry->d_name, "..") != 0) {
      const char* path = tmp_path(entry->d_name);
      chmod(path, 0666);
      if (unlink(path) != 0) rmdir(path);
    }
  if (dir) closedir(dir);
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_points_and_values),
      cmocka_unit_test(test_cells),
      cmocka_unit_test(test_plot3d),
      cmocka_unit_test(test_vtk_and_csv),
      cmocka_unit_test(test_api_misuse),
      cmocka_unit_test(test_unwritable_path),
      cmocka_unit_test(test_atomic_exports),
      cmocka_unit_test(test_numeric_guards),
      cmocka_unit_test(test_size_overflow),
      cmocka_unit_test(test_plugin_descriptors),
      cmocka_unit_test(test_kernel_magnitudes),
      cmocka_unit_test(test_paths),
      cmocka_unit_test(test_output_rules),
      cmocka_unit_test(test_release_in_progress),
      cmocka_unit_test(test_error_callback_reentry),
      cmocka_unit_test(test_render_work),
      cmocka_unit_test(test_reader_bad_inputs),
      cmocka_unit_test(test_reader_multiblock_and_cell_data),
      cmocka_unit_test(test_vdb_limits),
      cmocka_unit_test(test_table_matches),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
