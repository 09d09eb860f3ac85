/* egk_ensemble_load with the built-in kernel CSV reader (plugins/read_kernels_csv.cpp).
 *
 * Round trip: a fitted ensemble is exported with egk_export_file (csv) in the four column layouts the
 * exporter writes (19 columns; + amplitude; + coefficient,gx,gy,gz; + both) and loaded back for the same
 * points. The csv exporter writes %.17g, which round-trips every double, so every field the file holds
 * (center, value, rotation, axes, energy, flags, amplitude, coefficient, gradient) must come back bit for
 * bit, and the loaded ensemble must be bit-identical, kernel struct by kernel struct (the quadric
 * included) and in its evaluation, to egk_ensemble_from_kernels of exactly those fields.
 *
 * Hostile files: each is refused with its status and a message naming the cause (and, for the reader's
 * refusals, the file), printable ASCII only, and *out is NULL afterwards. */
#define _GNU_SOURCE
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <cmocka.h>
#include <fcntl.h>
#include <stdint.h>
#include <sys/stat.h>
#include <unistd.h>

#include "test_util.h"

enum { NX = 4, NY = 4, NZ = 4, N = NX * NY * NZ };

static double points[3 * N];

/* A jittered 4x4x4 grid with its cells and a value per point. */
static egk_context grid_context(void) {
  unsigned long long seed = 7;
  for (int k = 0, i = 0; k < NZ; ++k)
    for (int j = 0; j < NY; ++j)
      for (int l = 0; l < NX; ++l, ++i) {
        points[3 * i] = l + 0.2 * (test_random(&seed) - 0.5);
        points[3 * i + 1] = j + 0.2 * (test_random(&seed) - 0.5);
        points[3 * i + 2] = k + 0.2 * (test_random(&seed) - 0.5);
      }
  double values[N];
  for (int i = 0; i < N; ++i) values[i] = points[3 * i] * points[3 * i + 1] + 2 * points[3 * i + 2];
  egk_context context = NULL;
  CHECK_OK(egk_context_create(&context));
  CHECK_OK(
      egk_context_set_points(context, points, points + 1, points + 2, N, 3 * sizeof(double), EGK_ARRAY_COPY));
  CHECK_OK(egk_context_set_values(context, values, N, 0, EGK_ARRAY_COPY));
  CHECK_OK(egk_context_set_structured(context, NX, NY, NZ));
  return context;
}

static const char* tmp_path(const char* name) {
  static char paths[4][700];
  static int next;
  char* path = paths[next++ % 4];
  snprintf(path, sizeof paths[0], "%s/%s", test_tmp_dir(), name);
  return path;
}

static int same_double(double a, double b) {
  return memcmp(&a, &b, sizeof a) == 0;
}

/* The fields a kernel CSV holds, as the file gives them (amplitude 1, coefficient = value and gradient 0
 * where it has no such columns); every other field 0. */
static egk_kernel csv_fields(const egk_kernel* k, int amplitude, int terms) {
  egk_kernel c;
  memset(&c, 0, sizeof c);
  c.struct_size = sizeof c;
  memcpy(c.center, k->center, sizeof c.center);
  c.value = k->value;
  memcpy(c.rotation, k->rotation, sizeof c.rotation);
  memcpy(c.axes, k->axes, sizeof c.axes);
  c.energy = k->energy;
  c.flags = k->flags;
  c.amplitude = amplitude ? k->amplitude : 1.0;
  c.coefficient = terms ? k->coefficient : k->value;
  for (int a = 0; a < 3; ++a) c.gradient[a] = terms ? k->gradient[a] : 0.0;
  return c;
}

static char* read_text(const char* path) {
  FILE* file = fopen(path, "rb");
  assert_non_null(file);
  fseek(file, 0, SEEK_END);
  const long size = ftell(file);
  fseek(file, 0, SEEK_SET);
  char* text = malloc((size_t)size + 1);
  assert_int_equal(fread(text, 1, (size_t)size, file), (size_t)size);
  text[size] = '\0';
  fclose(file);
  return text;
}

/* size bytes of text as the whole file path (no stdio: a NUL byte is written as any other). */
static void write_text(const char* path, const char* text, size_t size) {
  const int fd = open(path, O_WRONLY | O_CREAT | O_TRUNC, 0600);
  assert_true(fd >= 0);
  assert_int_equal(write(fd, text, size), (ssize_t)size);
  assert_int_equal(close(fd), 0);
}

/* Fits with refine and terms, exports to CSV, loads back, compares. */
static void round_trip(int refine, egk_terms terms, const char* name) {
  egk_context context = grid_context();
  egk_fit_options fit;
  CHECK_OK(egk_fit_options_default_v2(&fit));
  fit.threads = 1;
  fit.refine = refine;
  fit.terms = terms;
  egk_ensemble fitted = NULL;
  CHECK_OK(egk_fit(context, &fit, &fitted));
  const char* path = tmp_path(name);
  egk_export_options export_options;
  CHECK_OK(egk_export_options_default_v2(&export_options));
  export_options.format = "csv";
  CHECK_OK(egk_export_file(fitted, path, &export_options));
  /* the columns the exporter wrote */
  char* text = read_text(path);
  const int has_amplitude = strstr(text, ",amplitude") != NULL;
  const int has_terms = strstr(text, ",coefficient,gx,gy,gz") != NULL;
  free(text);
  assert_int_equal(has_amplitude, refine != 0);
  assert_int_equal(has_terms, terms != EGK_TERMS_PLAIN);

  egk_ensemble loaded = NULL;
  CHECK_OK(egk_ensemble_load(context, path, NULL, &fit, &loaded));
  assert_string_equal(egk_last_error_message(), "");
  size_t count = 0;
  CHECK_OK(egk_ensemble_count(loaded, &count));
  assert_int_equal(count, N);

  /* what the CLI built before: egk_ensemble_from_kernels of the file's fields */
  egk_kernel given[N];
  for (size_t i = 0; i < N; ++i) {
    const egk_kernel k = test_kernel(fitted, i);
    given[i] = csv_fields(&k, has_amplitude, has_terms);
  }
  egk_ensemble expected = NULL;
  CHECK_OK(egk_ensemble_from_kernels(context, &fit, given, N, &expected));

  for (size_t i = 0; i < N; ++i) {
    const egk_kernel f = test_kernel(fitted, i), l = test_kernel(loaded, i), e = test_kernel(expected, i);
    for (int a = 0; a < 3; ++a) {
      assert_true(same_double(f.center[a], l.center[a]));
      assert_true(same_double(f.axes[a], l.axes[a]));
      assert_true(same_double(f.gradient[a], l.gradient[a]));
    }
    for (int m = 0; m < 9; ++m) assert_true(same_double(f.rotation[m], l.rotation[m]));
    assert_true(same_double(f.value, l.value));
    assert_true(same_double(f.energy, l.energy));
    assert_true(same_double(f.amplitude, l.amplitude));
    assert_true(same_double(f.coefficient, l.coefficient));
    assert_int_equal(f.flags, l.flags);
    /* the whole struct (the quadric, made from R and the axes, included) as from_kernels makes it */
    assert_memory_equal(&l, &e, sizeof l);
  }
  egk_fit_stats ls, es;
  ls.struct_size = es.struct_size = sizeof ls;
  CHECK_OK(egk_ensemble_get_stats(loaded, &ls));
  CHECK_OK(egk_ensemble_get_stats(expected, &es));
  assert_int_equal(ls.refined, es.refined);
  assert_int_equal(ls.terms, es.terms);
  assert_int_equal(ls.tetrahedra, es.tetrahedra);
  assert_int_equal(ls.refined, refine != 0);

  /* and it evaluates the same, bit for bit */
  egk_eval_options eval;
  CHECK_OK(egk_eval_options_default(&eval));
  eval.grid = 12;
  eval.threads = 1;
  egk_volume lv = NULL, ev = NULL;
  CHECK_OK(egk_evaluate(loaded, &eval, &lv));
  CHECK_OK(egk_evaluate(expected, &eval, &ev));
  static double lf[12 * 12 * 12], ef[12 * 12 * 12];
  CHECK_OK(egk_volume_copy_field(lv, EGK_FIELD_DENSITY, lf, 12 * 12 * 12));
  CHECK_OK(egk_volume_copy_field(ev, EGK_FIELD_DENSITY, ef, 12 * 12 * 12));
  assert_memory_equal(lf, ef, sizeof lf);
  egk_volume_release(lv);
  egk_volume_release(ev);

  egk_ensemble_release(expected);
  egk_ensemble_release(loaded);
  egk_ensemble_release(fitted);
  egk_context_release(context);
}

/* Every layout the exporter writes: 19 columns, + amplitude, + the terms, + both (first-order and
 * interpolating terms). */
static void test_round_trips(void** state) {
  (void)state;
  round_trip(0, EGK_TERMS_PLAIN, "plain.csv");
  round_trip(1, EGK_TERMS_PLAIN, "amplitude.csv");
  round_trip(0, EGK_TERMS_INTERPOLATING, "terms.csv");
  round_trip(1, EGK_TERMS_FIRST_ORDER, "both.csv");
  round_trip(1, EGK_TERMS_INTERPOLATING, "default.csv");
}

/* ---- hostile files ---------------------------------------------------------------------------- */

static egk_context hostile_context;
static char* good_text; /* the 19-column kernel CSV of hostile_context's points */

static int setup_hostile(void** state) {
  (void)state;
  hostile_context = grid_context();
  egk_fit_options fit;
  egk_fit_options_default_v2(&fit);
  fit.threads = 1;
  fit.refine = 0;
  fit.terms = EGK_TERMS_PLAIN;
  egk_ensemble fitted = NULL;
  if (egk_fit(hostile_context, &fit, &fitted) != EGK_OK) return 1;
  const char* path = tmp_path("good.csv");
  if (egk_export_file(fitted, path, NULL) != EGK_OK) return 1;
  egk_ensemble_release(fitted);
  good_text = read_text(path);
  return 0;
}

static int teardown_hostile(void** state) {
  (void)state;
  egk_context_release(hostile_context);
  free(good_text);
  return 0;
}

/* The message: non-empty, printable ASCII, holding `fragment` (and the path, for the reader's own). */
static void check_refused(egk_status status, egk_status expected, egk_ensemble ensemble, const char* fragment,
                          const char* path) {
  const char* message = egk_last_error_message();
  if (status != expected || !strstr(message, fragment) || (path && !strstr(message, path)))
    fail_msg("expected %s with \"%s\", got %s: %s", egk_status_string(expected), fragment,
             egk_status_string(status), message);
  assert_null(ensemble);
  for (const char* c = message; *c; ++c) assert_true((unsigned char)*c >= 0x20 && (unsigned char)*c < 0x7f);
}

/* Loads path for hostile_context with options (NULL = by extension): must be refused as said. */
static void expect_refused(const char* path, const egk_load_options* options, egk_status expected,
                           const char* fragment, int names_path) {
  egk_ensemble ensemble = (egk_ensemble)(uintptr_t)1; /* must become NULL */
  const egk_status status = egk_ensemble_load(hostile_context, path, options, NULL, &ensemble);
  check_refused(status, expected, ensemble, fragment, names_path ? path : NULL);
}

/* good_text with line `line` (1 = the header) replaced by `replacement` (NULL: removed). */
static char* with_line(int line, const char* replacement) {
  const size_t size = strlen(good_text) + (replacement ? strlen(replacement) : 0) + 2;
  char* out = malloc(size);
  const char* begin = good_text;
  for (int n = 1; n < line; ++n) begin = strchr(begin, '\n') + 1;
  const char* end = strchr(begin, '\n') + 1;
  snprintf(out, size, "%.*s%s%s%s", (int)(begin - good_text), good_text, replacement ? replacement : "",
           replacement ? "\n" : "", end);
  return out;
}

/* good_text with field `column` (0-based) of line `line` replaced by `value`. */
static char* with_field(int line, int column, const char* value) {
  const char* begin = good_text;
  for (int n = 1; n < line; ++n) begin = strchr(begin, '\n') + 1;
  const char* end = strchr(begin, '\n');
  char* row = strndup(begin, (size_t)(end - begin));
  char* edited = calloc(strlen(row) + strlen(value) + 2, 1);
  int c = 0;
  for (char* field = row; field; ++c) {
    char* comma = strchr(field, ',');
    if (comma) *comma = '\0';
    strcat(edited, c ? "," : "");
    strcat(edited, c == column ? value : field);
    field = comma ? comma + 1 : NULL;
  }
  char* out = with_line(line, edited);
  free(edited);
  free(row);
  return out;
}

/* Writes text (freed) as name and expects it refused; the reader's own messages name the file, those of
 * the kernels' checks (egk_ensemble_from_kernels: INVALID_ARGUMENT) the kernel. */
static void refuse_text(const char* name, char* text, egk_status expected, const char* fragment) {
  const char* path = tmp_path(name);
  write_text(path, text, strlen(text));
  free(text);
  expect_refused(path, NULL, expected, fragment, expected != EGK_ERROR_INVALID_ARGUMENT);
}

static char* copy(const char* text) {
  return strdup(text);
}

static void test_hostile_header(void** state) {
  (void)state;
  refuse_text("empty.csv", copy(""), EGK_ERROR_FORMAT, "empty file: not a kernel CSV");
  refuse_text("no_header.csv", with_line(1, NULL), EGK_ERROR_FORMAT,
              "line 1: not a kernel CSV: the header must be id,x,y,z,value,a,b,c,");
  refuse_text("garbled_header.csv",
              with_line(1, "id,x,y,z,valeur,a,b,c,r00,r01,r02,r10,r11,r12,r20,r21,r22,energy,flags"),
              EGK_ERROR_FORMAT, "found \"id,x,y,z,valeur,a,b,c,r00,r01,r0...\"");
  refuse_text("extra_header.csv",
              with_line(1, "id,x,y,z,value,a,b,c,r00,r01,r02,r10,r11,r12,r20,r21,r22,energy,flags,extra"),
              EGK_ERROR_FORMAT, "the header must be");
  refuse_text("binary_header.csv", copy("\x01\xff\xfe,x\n"), EGK_ERROR_FORMAT, "found \"\\x01\\xFF\\xFE,x\"");
  char header_only[256];
  snprintf(header_only, sizeof header_only, "%.*s", (int)(strchr(good_text, '\n') - good_text + 1),
           good_text);
  refuse_text("only_header.csv", copy(header_only), EGK_ERROR_FORMAT, "no kernels after the header");
}

static void test_hostile_rows(void** state) {
  (void)state;
  /* column count */
  char* text = with_field(3, 18, "7,5"); /* a 20th field */
  refuse_text("too_many_columns.csv", text, EGK_ERROR_FORMAT,
              "line 3, column 19 (flags): \"7\" is followed by more text (too many columns?)");
  const char* row = "0,0,0,0,0,1,1,1,1,0,0,0,1,0,0,0,1,0"; /* 18 fields */
  refuse_text("too_few_columns.csv", with_line(2, row), EGK_ERROR_FORMAT,
              "line 2, column 18 (energy): \"0\" is not followed by a comma");
  /* one field changed: numbers, the semi-axes (the kernel's sigmas: positive, within [1e-100, 1e100]), the
   * flags, a quadric that is not positive definite (R not a rotation; the axes are positive by the
   * checks before), a kernel off its point */
  static const struct {
    const char* name;
    int line, column;
    const char* value;
    egk_status status;
    const char* fragment;
  } fields[] = {
      {"not_a_number.csv", 2, 1, "abc", EGK_ERROR_FORMAT, "line 2, column 2 (x): \"abc\" is not a number"},
      {"empty_field.csv", 4, 3, "", EGK_ERROR_FORMAT, "line 4, column 4 (z): \"\" is not a number"},
      {"nan.csv", 2, 4, "nan", EGK_ERROR_FORMAT, "line 2, column 5 (value): \"nan\" is not a finite number"},
      {"inf.csv", 5, 9, "-inf", EGK_ERROR_FORMAT, "line 5, column 10 (r01): \"-inf\" is not a finite number"},
      {"overflow.csv", 2, 2, "1e400", EGK_ERROR_FORMAT, "is not a finite number"},
      {"beyond.csv", 2, 17, "1e150", EGK_ERROR_FORMAT,
       "line 2, column 18 (energy): \"1e150\" is beyond +-1e100"},
      {"negative_axis.csv", 2, 5, "-0.5", EGK_ERROR_FORMAT,
       "line 2, column 6 (a): \"-0.5\" is a semi-axis outside [1e-100, 1e100]"},
      {"zero_axis.csv", 3, 7, "0", EGK_ERROR_FORMAT,
       "line 3, column 8 (c): \"0\" is a semi-axis outside [1e-100, 1e100]"},
      {"tiny_axis.csv", 3, 6, "1e-300", EGK_ERROR_FORMAT, "is a semi-axis outside"},
      {"negative_flags.csv", 2, 18, "-1", EGK_ERROR_FORMAT,
       "\"-1\" is not a whole number in [0, 4294967295]"},
      {"huge_flags.csv", 2, 18, "4294967296", EGK_ERROR_FORMAT, "is not a whole number"},
      {"not_orthonormal.csv", 2, 8, "2", EGK_ERROR_INVALID_ARGUMENT, "kernel 0: R is not orthonormal"},
      {"off_its_point.csv", 4, 1, "17", EGK_ERROR_INVALID_ARGUMENT, "kernel 2 is not centred on point"},
  };
  for (size_t f = 0; f < sizeof fields / sizeof fields[0]; ++f)
    refuse_text(fields[f].name, with_field(fields[f].line, fields[f].column, fields[f].value),
                fields[f].status, fields[f].fragment);
  /* a NUL byte, a line beyond the reader's buffer */
  text = with_field(2, 4, "1");
  const size_t length = strlen(text);
  *strchr(strchr(text, '\n') + 1, ',') = '\0';
  const char* path = tmp_path("nul.csv");
  write_text(path, text, length);
  free(text);
  expect_refused(path, NULL, EGK_ERROR_FORMAT, "line 2, column 1: a NUL byte (\\x00): not a kernel CSV", 1);
  char* long_field = malloc(9001);
  memset(long_field, '1', 9000);
  long_field[9000] = '\0';
  refuse_text("long_line.csv", with_field(2, 1, long_field), EGK_ERROR_FORMAT,
              "line 2, column 2: the line is longer than 8191 bytes");
  free(long_field);
}

static void test_hostile_counts(void** state) {
  (void)state;
  /* more rows than points, fewer rows than points */
  const size_t size = strlen(good_text);
  const char* rows = strchr(good_text, '\n') + 1;
  char* twice = malloc(2 * size + 1);
  snprintf(twice, 2 * size + 1, "%s%s", good_text, rows);
  refuse_text("twice.csv", twice, EGK_ERROR_INVALID_ARGUMENT, "128 kernels for 64 points");
  refuse_text("one_short.csv", with_line(N + 1, NULL), EGK_ERROR_INVALID_ARGUMENT,
              "63 kernels for 64 points");
  /* a huge file (sparse, where the file system allows): refused at its first bad byte, not read whole */
  const char* path = tmp_path("huge.csv");
  const int fd = open(path, O_WRONLY | O_CREAT | O_TRUNC, 0600);
  assert_true(fd >= 0);
  const size_t header = (size_t)(rows - good_text);
  assert_int_equal(write(fd, good_text, header), (ssize_t)header);
  const int sparse = ftruncate(fd, (off_t)1 << 40) == 0;
  close(fd);
  if (sparse) expect_refused(path, NULL, EGK_ERROR_FORMAT, "line 2, column 1: a NUL byte", 1);
  unlink(path);
}

static void test_hostile_paths_and_arguments(void** state) {
  (void)state;
  /* a folder, a FIFO, a device, a missing file */
  const char* folder = tmp_path("folder.csv");
  mkdir(folder, 0700);
  expect_refused(folder, NULL, EGK_ERROR_IO, "is a folder, not a file", 1);
  const char* fifo = tmp_path("fifo.csv");
  unlink(fifo);
  assert_int_equal(mkfifo(fifo, 0600), 0);
  expect_refused(fifo, NULL, EGK_ERROR_IO, "not a regular file (a folder, FIFO or device): give a kernel CSV",
                 1);
  unlink(fifo);
  egk_load_options options;
  CHECK_OK(egk_load_options_default(&options));
  options.format = "csv";
  expect_refused("/dev/zero", &options, EGK_ERROR_IO, "not a regular file", 1);
  expect_refused(tmp_path("missing.csv"), NULL, EGK_ERROR_IO, "cannot open: No such file or directory", 1);
  /* no kernel reader */
  expect_refused(tmp_path("kernels"), NULL, EGK_ERROR_NOT_FOUND,
                 "has no extension: name the kernel reader (options.format)", 1);
  expect_refused(tmp_path("kernels.vtk"), NULL, EGK_ERROR_NOT_FOUND,
                 "no kernel reader for the extension '.vtk'", 1);
  options.format = "nonesuch";
  expect_refused(tmp_path("good.csv"), &options, EGK_ERROR_NOT_FOUND,
                 "no kernel reader named 'nonesuch' (known: csv", 0);
  /* the arguments */
  expect_refused(NULL, NULL, EGK_ERROR_NULL_POINTER, "path is NULL", 0);
  options.struct_size = 3;
  expect_refused(tmp_path("good.csv"), &options, EGK_ERROR_STRUCT_SIZE, "options.struct_size is 3", 0);
  egk_fit_options fit;
  CHECK_OK(egk_fit_options_default_v2(&fit));
  fit.struct_size = 5;
  egk_status status;
  egk_ensemble ensemble = (egk_ensemble)(uintptr_t)1;
  status = egk_ensemble_load(hostile_context, tmp_path("good.csv"), NULL, &fit, &ensemble);
  check_refused(status, EGK_ERROR_STRUCT_SIZE, ensemble, "fit_options.struct_size is 5", NULL);
  assert_int_equal(egk_ensemble_load(hostile_context, tmp_path("good.csv"), NULL, NULL, NULL),
                   EGK_ERROR_NULL_POINTER);
  assert_non_null(strstr(egk_last_error_message(), "out_ensemble is NULL"));
  ensemble = (egk_ensemble)(uintptr_t)1;
  status = egk_ensemble_load(NULL, tmp_path("good.csv"), NULL, NULL, &ensemble);
  check_refused(status, EGK_ERROR_NULL_POINTER, ensemble, "context is NULL", NULL);
  egk_context released = NULL;
  CHECK_OK(egk_context_create(&released));
  egk_context_release(released);
  ensemble = (egk_ensemble)(uintptr_t)1;
  status = egk_ensemble_load(released, tmp_path("good.csv"), NULL, NULL, &ensemble);
  check_refused(status, EGK_ERROR_INVALID_ARGUMENT, ensemble, "context is not a live context handle", NULL);
  /* and the good file still loads */
  CHECK_OK(egk_ensemble_load(hostile_context, tmp_path("good.csv"), NULL, NULL, &ensemble));
  egk_ensemble_release(ensemble);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_round_trips),
      cmocka_unit_test_setup_teardown(test_hostile_header, setup_hostile, teardown_hostile),
      cmocka_unit_test_setup_teardown(test_hostile_rows, setup_hostile, teardown_hostile),
      cmocka_unit_test_setup_teardown(test_hostile_counts, setup_hostile, teardown_hostile),
      cmocka_unit_test_setup_teardown(test_hostile_paths_and_arguments, setup_hostile, teardown_hostile),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
