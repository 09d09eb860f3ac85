/* Reader and exporter plugins through the C ABI: PLOT3D (both endiannesses, float and double, with
 * and without a q file), CSV points, CSV kernels, and their errors. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <cmocka.h>
#include <malloc.h>
#include <stdint.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "test_util.h"

static char temp_dir[512];

static const char* temp_path(const char* name) {
  static char path[4][1024];
  static int slot = 0;
  slot = (slot + 1) % 4;
  snprintf(path[slot], sizeof path[slot], "%s/%s", temp_dir, name);
  return path[slot];
}

static void put_u32(FILE* f, uint32_t v, int big) {
  unsigned char b[4];
  for (int k = 0; k < 4; ++k) b[k] = (unsigned char)(v >> (big ? 24 - 8 * k : 8 * k));
  fwrite(b, 1, 4, f);
}

static void put_real(FILE* f, double v, int big, int size) {
  unsigned char raw[8], out[8];
  if (size == 4) {
    float x = (float)v;
    memcpy(raw, &x, 4);
  } else {
    memcpy(raw, &v, 8);
  }
  for (int k = 0; k < size; ++k) out[k] = raw[big ? size - 1 - k : k]; /* host is little endian */
  fwrite(out, 1, (size_t)size, f);
}

enum { NX = 4, NY = 3, NZ = 3, N = NX * NY * NZ };

static double grid_coordinate(int axis, int p) {
  const int i = p % NX, j = (p / NX) % NY, k = p / (NX * NY);
  return axis == 0 ? i + 0.125 * j : axis == 1 ? j * 1.5 : k * 0.75 + 0.0625 * i;
}

static void write_plot3d(const char* xyz_path, const char* q_path, int big, int size, size_t trailing) {
  FILE* f = fopen(xyz_path, "wb");
  put_u32(f, NX, big), put_u32(f, NY, big), put_u32(f, NZ, big);
  for (int axis = 0; axis < 3; ++axis)
    for (int p = 0; p < N; ++p) put_real(f, grid_coordinate(axis, p), big, size);
  fclose(f);
  if (!q_path) return;
  f = fopen(q_path, "wb");
  put_u32(f, NX, big), put_u32(f, NY, big), put_u32(f, NZ, big);
  for (int k = 0; k < 4; ++k) put_real(f, 0.5 * k, big, size);
  for (int var = 0; var < 5; ++var)
    for (int p = 0; p < N; ++p) put_real(f, 100.0 * var + p, big, size);
  for (size_t k = 0; k < trailing; ++k) fputc(0, f);
  fclose(f);
}

static egk_ensemble fit_context(egk_context context, egk_method method) {
  egk_fit_options options;
  egk_fit_options_default_v2(&options);
  options.method = method;
  egk_ensemble ensemble = NULL;
  CHECK_OK(egk_fit(context, &options, &ensemble));
  return ensemble;
}

static void test_plot3d_layouts(void** state) {
  (void)state;
  for (int big = 0; big <= 1; ++big)
    for (int size = 4; size <= 8; size += 4) {
      const char* xyz = temp_path("grid.xyz");
      const char* q = temp_path("grid.q");
      write_plot3d(xyz, q, big, size, big ? 20 : 0); /* trailing bytes shorter than an array are ignored */
      egk_context context = NULL;
      CHECK_OK(egk_context_create(&context));
      egk_read_options read;
      egk_read_options_default(&read);
      read.format = "plot3d";
      read.aux_path = q;
      read.variable = "momentum_y"; /* array 2 */
      CHECK_OK(egk_read_file(context, xyz, &read));
      size_t points = 0;
      int has_values = 0, has_cells = 0;
      CHECK_OK(egk_context_get_info(context, &points, &has_values, &has_cells));
      assert_int_equal(points, N);
      assert_true(has_values && has_cells);
      egk_fit_options options;
      egk_fit_options_default_v2(&options);
      options.method = EGK_METHOD_PCA;
      options.topology = EGK_TOPOLOGY_CELLS;
      egk_ensemble ensemble = NULL;
      CHECK_OK(egk_fit(context, &options, &ensemble));
      assert_int_equal(test_stats(ensemble).tetrahedra, 5 * (NX - 1) * (NY - 1) * (NZ - 1));
      for (int p = 0; p < N; ++p) {
        const egk_kernel k = test_kernel(ensemble, (size_t)p);
        for (int axis = 0; axis < 3; ++axis) assert_true(k.center[axis] == grid_coordinate(axis, p));
        assert_true(k.value == 200.0 + p);
      }
      egk_ensemble_release(ensemble);
      egk_context_release(context);
    }
}

static void test_plot3d_errors_leave_context_unchanged(void** state) {
  (void)state;
  const char* xyz = temp_path("bad.xyz");
  const char* q = temp_path("bad.q");
  write_plot3d(xyz, q, 1, 4, 0);
  egk_context context = NULL;
  CHECK_OK(egk_context_create(&context));
  CHECK_OK(egk_read_file(context, xyz, NULL)); /* by extension .xyz */
  size_t points = 0;
  CHECK_OK(egk_context_get_info(context, &points, NULL, NULL));
  assert_int_equal(points, N);

  /* truncate the grid file by 5 bytes */
  FILE* f = fopen(xyz, "r+b");
  assert_int_equal(ftruncate(fileno(f), 12 + 3 * N * 4 - 5), 0);
  fclose(f);
  assert_int_equal(egk_read_file(context, xyz, NULL), EGK_ERROR_FORMAT);
  assert_non_null(strstr(egk_last_error_message(), "match no PLOT3D"));
  CHECK_OK(egk_context_get_info(context, &points, NULL, NULL));
  assert_int_equal(points, N); /* unchanged */

  /* q file of other dimensions */
  write_plot3d(xyz, NULL, 1, 4, 0);
  f = fopen(q, "wb");
  put_u32(f, 2, 1), put_u32(f, 2, 1), put_u32(f, 2, 1);
  for (int k = 0; k < 4 + 5 * 8; ++k) put_real(f, 1.0, 1, 4);
  fclose(f);
  egk_read_options read;
  egk_read_options_default(&read);
  read.aux_path = q;
  assert_int_equal(egk_read_file(context, xyz, &read), EGK_ERROR_FORMAT);
  read.aux_path = NULL;
  read.variable = "density";
  assert_int_equal(egk_read_file(context, xyz, &read), EGK_ERROR_INVALID_ARGUMENT);
  assert_int_equal(egk_read_file(context, temp_path("missing.xyz"), NULL), EGK_ERROR_IO);
  assert_int_equal(egk_read_file(context, temp_path("points.unknown"), NULL), EGK_ERROR_NOT_FOUND);
  read.variable = NULL;
  read.format = "no-such-reader";
  assert_int_equal(egk_read_file(context, xyz, &read), EGK_ERROR_NOT_FOUND);
  read.struct_size = 1;
  assert_int_equal(egk_read_file(context, xyz, &read), EGK_ERROR_STRUCT_SIZE);
  egk_context_release(context);
}

static void write_text(const char* path, const char* text) {
  FILE* f = fopen(path, "w");
  fputs(text, f);
  fclose(f);
}

static void test_csv_reader(void** state) {
  (void)state;
  const char* path = temp_path("points.csv");
  /* columns in another order, spaces, comments, CRLF */
  write_text(path,
             "# a comment\r\n temperature , Z,x ,y\r\n"
             "1.5,0,0,0\r\n2.5,0,1,0\r\n3.5,0,0,1\r\n4.5,1,0,0\r\n\r\n5.5,1,1,1\r\n");
  egk_context context = NULL;
  CHECK_OK(egk_context_create(&context));
  CHECK_OK(egk_read_file(context, path, NULL));
  egk_ensemble ensemble = fit_context(context, EGK_METHOD_PCA);
  size_t count = 0;
  CHECK_OK(egk_ensemble_count(ensemble, &count));
  assert_int_equal(count, 5);
  const egk_kernel second = test_kernel(ensemble, 1), fourth = test_kernel(ensemble, 3);
  assert_true(second.center[0] == 1 && second.center[1] == 0 && second.center[2] == 0 && second.value == 2.5);
  assert_true(fourth.center[0] == 0 && fourth.center[1] == 0 && fourth.center[2] == 1 && fourth.value == 4.5);
  egk_ensemble_release(ensemble);

  write_text(path, "x,y,z\n0,0,0\n1,0,zero\n");
  assert_int_equal(egk_read_file(context, path, NULL), EGK_ERROR_FORMAT);
  assert_non_null(strstr(egk_last_error_message(), "line 3"));
  write_text(path, "x,y,w\n0,0,0\n");
  assert_int_equal(egk_read_file(context, path, NULL), EGK_ERROR_FORMAT);
  assert_non_null(strstr(egk_last_error_message(), "'z'"));
  write_text(path, "x,y,z\n0,0\n");
  assert_int_equal(egk_read_file(context, path, NULL), EGK_ERROR_FORMAT);
  egk_context_release(context);
}

/* CSV text as editors write it: a UTF-8 byte-order mark, CRLF, CR-only (classic Mac OS) and mixed line
 * endings, no final newline: each reads the same 5 points and values; errors give the right line. */
static void test_csv_line_endings_and_bom(void** state) {
  (void)state;
  static const char* const variants[] = {
      "\xEF\xBB\xBFx,y,z,value\n0,0,0,1\n1,0,0,2\n0,1,0,3\n0,0,1,4\n1,1,1,5\n",
      "\xEF\xBB\xBF# comment\r\nx,y,z,value\r\n0,0,0,1\r\n1,0,0,2\r\n0,1,0,3\r\n0,0,1,4\r\n1,1,1,5\r\n",
      "x,y,z,value\r0,0,0,1\r1,0,0,2\r\r0,1,0,3\r0,0,1,4\r1,1,1,5\r",
      "x,y,z,value\r\n0,0,0,1\n1,0,0,2\r0,1,0,3\r\n\r\n0,0,1,4\r1,1,1,5",
  };
  static const double expected[5][4] = {{0, 0, 0, 1}, {1, 0, 0, 2}, {0, 1, 0, 3}, {0, 0, 1, 4}, {1, 1, 1, 5}};
  const char* path = temp_path("endings.csv");
  for (size_t v = 0; v < sizeof variants / sizeof variants[0]; ++v) {
    write_text(path, variants[v]);
    egk_context context = NULL;
    CHECK_OK(egk_context_create(&context));
    CHECK_OK(egk_read_file(context, path, NULL));
    size_t points = 0;
    int has_values = 0;
    CHECK_OK(egk_context_get_info(context, &points, &has_values, NULL));
    assert_int_equal(points, 5);
    assert_true(has_values);
    egk_ensemble ensemble = fit_context(context, EGK_METHOD_PCA);
    for (size_t i = 0; i < 5; ++i) {
      const egk_kernel k = test_kernel(ensemble, i);
      for (int a = 0; a < 3; ++a) assert_true(k.center[a] == expected[i][a]);
      assert_true(k.value == expected[i][3]);
    }
    egk_ensemble_release(ensemble);
    egk_context_release(context);
  }

  /* line numbers count every line ending: CRLF, LF, CR alike */
  static const char* const bad[][2] = {
      {"x,y,z\r\n0,0,0\r\n\r\n1,0,zero\r\n", "line 4, column 'z'"},
      {"x,y,z\n0,0,0\r1,0,zero\r\n", "line 3, column 'z'"},
      {"\xEF\xBB\xBF\r\r#\ra,y,z\r", "line 4: the header has no column 'x' (got 'a,y,z')"},
  };
  egk_context context = NULL;
  CHECK_OK(egk_context_create(&context));
  for (size_t b = 0; b < sizeof bad / sizeof bad[0]; ++b) {
    write_text(path, bad[b][0]);
    assert_int_equal(egk_read_file(context, path, NULL), EGK_ERROR_FORMAT);
    if (!strstr(egk_last_error_message(), bad[b][1]))
      fail_msg("expected '%s' in \"%s\"", bad[b][1], egk_last_error_message());
  }
  egk_context_release(context);
}

static void test_csv_kernel_export(void** state) {
  (void)state;
  /* 300 random points with values */
  double xyz[900], values[300];
  unsigned long long seed = 11;
  for (int i = 0; i < 900; ++i) xyz[i] = test_random(&seed);
  for (int i = 0; i < 300; ++i) values[i] = sin((double)i);
  egk_context context = NULL;
  CHECK_OK(egk_context_create(&context));
  CHECK_OK(egk_context_set_points(context, xyz, xyz + 1, xyz + 2, 300, 24, EGK_ARRAY_BORROW));
  CHECK_OK(egk_context_set_values(context, values, 300, 0, EGK_ARRAY_BORROW));
  egk_ensemble ensemble = fit_context(context, EGK_METHOD_LM);
  const char* path = temp_path("kernels.csv");
  CHECK_OK(egk_export_file(ensemble, path, NULL));

  FILE* f = fopen(path, "r");
  assert_non_null(f);
  char line[4096];
  assert_non_null(fgets(line, sizeof line, f));
  /* the default ensemble is refined and has first-order terms: both column groups */
  assert_string_equal(line,
                      "id,x,y,z,value,a,b,c,r00,r01,r02,r10,r11,r12,r20,r21,r22,energy,flags,amplitude,"
                      "coefficient,gx,gy,gz\n");
  size_t rows = 0, sloped = 0;
  while (fgets(line, sizeof line, f)) {
    double field[24];
    char* cursor = line;
    for (int c = 0; c < 24; ++c) {
      field[c] = strtod(cursor, &cursor);
      if (c < 23) assert_true(*cursor++ == ',');
    }
    assert_true(*cursor == '\n');
    const egk_kernel k = test_kernel(ensemble, rows);
    assert_true(field[0] == (double)rows);
    for (int a = 0; a < 3; ++a) assert_true(field[1 + a] == k.center[a] && field[5 + a] == k.axes[a]);
    assert_true(field[4] == k.value);
    for (int r = 0; r < 9; ++r) assert_true(field[8 + r] == k.rotation[r]); /* %.17g round-trips */
    assert_true(field[17] == k.energy && field[18] == (double)k.flags);
    assert_true(field[19] == k.amplitude && field[20] == k.coefficient);
    for (int a = 0; a < 3; ++a) assert_true(field[21 + a] == k.gradient[a]);
    sloped += k.gradient[0] != 0.0 || k.gradient[1] != 0.0 || k.gradient[2] != 0.0;
    ++rows;
  }
  fclose(f);
  assert_int_equal(rows, 300);
  assert_true(sloped > 250); /* sin(i) of a random order: nearly every plane has a slope */

  /* a failing export (no such folder) reports IO and leaves nothing behind */
  assert_int_equal(egk_export_file(ensemble, "/nonexistent-folder/k.csv", NULL), EGK_ERROR_IO);
  assert_int_equal(egk_export_file(ensemble, temp_path("k.unknown"), NULL), EGK_ERROR_NOT_FOUND);
  egk_ensemble_release(ensemble);
  egk_context_release(context);
}

/* 3DGS PLY: parsed here independently; every kernel's covariance comes back within 1e-5. */
static void test_ply_export(void** state) {
  (void)state;
  double xyz[903], values[301];
  unsigned long long seed = 31;
  for (int i = 0; i < 900; ++i) xyz[i] = test_random(&seed);
  for (int a = 0; a < 3; ++a) xyz[900 + a] = xyz[30 + a]; /* point 300 duplicates point 10: written once */
  for (int i = 0; i < 301; ++i) values[i] = cos((double)i);
  egk_context context = NULL;
  CHECK_OK(egk_context_create(&context));
  CHECK_OK(egk_context_set_points(context, xyz, xyz + 1, xyz + 2, 301, 24, EGK_ARRAY_BORROW));
  CHECK_OK(egk_context_set_values(context, values, 301, 0, EGK_ARRAY_BORROW));
  egk_ensemble ensemble = fit_context(context, EGK_METHOD_LM);
  CHECK_OK(egk_ensemble_refine(ensemble, NULL, NULL));
  const char* path = temp_path("kernels.ply");
  CHECK_OK(egk_export_file(ensemble, path, NULL));

  FILE* f = fopen(path, "rb");
  assert_non_null(f);
  char line[256];
  size_t vertices = 0;
  int properties = 0, index_x = -1, index_opacity = -1, index_scale = -1, index_rot = -1;
  assert_non_null(fgets(line, sizeof line, f));
  assert_string_equal(line, "ply\n");
  assert_non_null(fgets(line, sizeof line, f));
  assert_string_equal(line, "format binary_little_endian 1.0\n");
  while (fgets(line, sizeof line, f) && strcmp(line, "end_header\n") != 0) {
    char name[64];
    if (sscanf(line, "element vertex %zu", &vertices) == 1) continue;
    assert_int_equal(sscanf(line, "property float %63s", name), 1);
    if (strcmp(name, "x") == 0) index_x = properties;
    if (strcmp(name, "opacity") == 0) index_opacity = properties;
    if (strcmp(name, "scale_0") == 0) index_scale = properties;
    if (strcmp(name, "rot_0") == 0) index_rot = properties;
    ++properties;
  }
  assert_int_equal(properties, 62); /* 3 + 3 + 3 + 45 + 1 + 3 + 4 */
  assert_int_equal(index_x, 0);
  assert_int_equal(index_opacity, 54);
  assert_int_equal(index_scale, 55);
  assert_int_equal(index_rot, 58);
  assert_int_equal(vertices, 300);
  float* data = malloc(sizeof(float) * 62 * vertices);
  assert_int_equal(fread(data, sizeof(float), 62 * vertices, f), 62 * vertices);
  assert_int_equal(fgetc(f), EOF);
  fclose(f);
  double worst = 0.0;
  for (size_t n = 0; n < vertices; ++n) {
    const float* p = data + 62 * n;
    const egk_kernel k = test_kernel(ensemble, n); /* the twin is the last point, so order matches */
    for (int a = 0; a < 3; ++a) assert_true(fabs(p[a] - k.center[a]) <= 1e-6);
    double w = p[58], x = p[59], y = p[60], z = p[61];
    const double norm = sqrt(w * w + x * x + y * y + z * z);
    w /= norm, x /= norm, y /= norm, z /= norm;
    const double r[9] = {1 - 2 * (y * y + z * z), 2 * (x * y - w * z),     2 * (x * z + w * y),
                         2 * (x * y + w * z),     1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
                         2 * (x * z - w * y),     2 * (y * z + w * x),     1 - 2 * (x * x + y * y)};
    double scale = 0.0;
    for (int a = 0; a < 3; ++a) scale = fmax(scale, k.axes[a] * k.axes[a] / (2 * log(4.0)));
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) {
        double from_ply = 0.0, expected = 0.0;
        for (int a = 0; a < 3; ++a) {
          const double sigma = exp(p[55 + a]);
          from_ply += r[3 * i + a] * r[3 * j + a] * sigma * sigma;
          expected += k.rotation[3 * i + a] * k.rotation[3 * j + a] * k.axes[a] * k.axes[a] / (2 * log(4.0));
        }
        const double error = fabs(from_ply - expected) / scale;
        if (error > worst) worst = error;
      }
    const double alpha = 1.0 / (1.0 + exp(-p[54]));
    assert_true(alpha > 0.0 && alpha < 1.0);
  }
  print_message("PLY: %zu splats, largest covariance error %.3g (relative to the largest variance)\n",
                vertices, worst);
  assert_true(worst <= 1e-5);
  free(data);

  /* a refused export (released ensemble) leaves a pre-existing target untouched */
  FILE* old = fopen(temp_path("keep.ply"), "w");
  fputs("old", old);
  fclose(old);
  egk_ensemble_release(ensemble);
  assert_int_equal(egk_export_file(ensemble, temp_path("keep.ply"), NULL), EGK_ERROR_INVALID_ARGUMENT);
  old = fopen(temp_path("keep.ply"), "r");
  char kept[8] = {0};
  assert_non_null(fgets(kept, sizeof kept, old));
  fclose(old);
  assert_string_equal(kept, "old");
  egk_context_release(context);
}

/* Legacy VTK: structured grids (ASCII and BINARY), unstructured grids (4.2 and 5.1 cell layouts), the
 * VTK exporter's output read back, and clear errors. */
static void write_structured_vtk(const char* path, int binary) {
  FILE* f = fopen(path, "wb");
  fprintf(
      f, "# vtk DataFile Version 3.0\ngrid\n%s\nDATASET STRUCTURED_GRID\nDIMENSIONS %d %d %d\nPOINTS %d %s\n",
      binary ? "BINARY" : "ASCII", NX, NY, NZ, N, binary ? "float" : "double");
  for (int p = 0; p < N; ++p)
    for (int a = 0; a < 3; ++a) {
      if (binary)
        put_real(f, grid_coordinate(a, p), 1, 4);
      else
        fprintf(f, "%.17g ", grid_coordinate(a, p));
    }
  fprintf(f, "\nPOINT_DATA %d\nVECTORS velocity double\n", N);
  for (int p = 0; p < 3 * N; ++p) binary ? put_real(f, 1.0, 1, 8) : (void)fprintf(f, "1 ");
  fprintf(f, "\nSCALARS temperature float 1\nLOOKUP_TABLE default\n");
  for (int p = 0; p < N; ++p) binary ? put_real(f, 10.0 + p, 1, 4) : (void)fprintf(f, "%d\n", 10 + p);
  fclose(f);
}

static void test_vtk_reader(void** state) {
  (void)state;
  for (int binary = 0; binary <= 1; ++binary) {
    const char* path = temp_path(binary ? "grid_binary.vtk" : "grid_ascii.vtk");
    write_structured_vtk(path, binary);
    egk_context context = NULL;
    CHECK_OK(egk_context_create(&context));
    CHECK_OK(egk_read_file(context, path, NULL));
    egk_fit_options options;
    egk_fit_options_default_v2(&options);
    options.method = EGK_METHOD_PCA;
    options.topology = EGK_TOPOLOGY_CELLS;
    egk_ensemble ensemble = NULL;
    CHECK_OK(egk_fit(context, &options, &ensemble));
    assert_int_equal(test_stats(ensemble).tetrahedra, 5 * (NX - 1) * (NY - 1) * (NZ - 1));
    for (int p = 0; p < N; ++p) {
      const egk_kernel k = test_kernel(ensemble, (size_t)p);
      for (int a = 0; a < 3; ++a)
        assert_true(fabs(k.center[a] - grid_coordinate(a, p)) <= (binary ? 1e-6 : 0.0));
      assert_true(k.value == 10.0 + p);
    }
    egk_ensemble_release(ensemble);
    egk_context_release(context);
  }

  /* unstructured: 8 points, two tetrahedra and a hexahedron (5 tetrahedra), in both cell layouts */
  static const double cube[8][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0},
                                    {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
  for (int layout = 0; layout <= 1; ++layout) {
    const char* path = temp_path("mesh.vtk");
    FILE* f = fopen(path, "w");
    fprintf(f, "# vtk DataFile Version %s\nmesh\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 8 float\n",
            layout ? "5.1" : "4.2");
    for (int p = 0; p < 8; ++p) fprintf(f, "%g %g %g\n", cube[p][0], cube[p][1], cube[p][2]);
    if (layout)
      fprintf(f,
              "CELLS 4 16\nOFFSETS vtktypeint64\n0 4 8 16\nCONNECTIVITY vtktypeint64\n0 1 3 4 1 2 3 6 0 1 2 "
              "3 4 5 6 7\n");
    else
      fprintf(f, "CELLS 3 19\n4 0 1 3 4\n4 1 2 3 6\n8 0 1 2 3 4 5 6 7\n");
    fprintf(f, "CELL_TYPES 3\n10\n10\n12\n");
    fclose(f);
    egk_context context = NULL;
    CHECK_OK(egk_context_create(&context));
    CHECK_OK(egk_read_file(context, path, NULL));
    int has_cells = 0;
    size_t points = 0;
    CHECK_OK(egk_context_get_info(context, &points, NULL, &has_cells));
    assert_int_equal(points, 8);
    assert_true(has_cells);
    egk_fit_options options;
    egk_fit_options_default_v2(&options);
    options.method = EGK_METHOD_PCA;
    egk_ensemble ensemble = NULL;
    CHECK_OK(egk_fit(context, &options, &ensemble));
    assert_int_equal(test_stats(ensemble).tetrahedra, 2 + 5);
    egk_ensemble_release(ensemble);
    egk_context_release(context);
  }

  /* a hexahedral mesh (2 x 1 x 1 hexahedra), a wedge and a pyramid: 5 + 5 + 3 + 2 tetrahedra, and the
   * hexahedra's 10 tetrahedra fill their volume: the inside test counts the box's grid points */
  {
    const char* path = temp_path("hexes.vtk");
    FILE* f = fopen(path, "w");
    fprintf(f, "# vtk DataFile Version 3.0\nhexes\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 18 double\n");
    for (int k = 0; k < 2; ++k)
      for (int j = 0; j < 2; ++j)
        for (int i = 0; i < 3; ++i) fprintf(f, "%d %d %d\n", i, j, k);
    fprintf(f, "5 5 0\n5 5 1\n6 5 0\n6 6 0\n5 6 0\n6 6 1\n");
    /* point (i,j,k) = i + 3 j + 6 k; VTK hexahedron order: bottom 0-1-2-3 round, then the top */
    fprintf(f,
            "CELLS 4 31\n8 0 1 4 3 6 7 10 9\n8 1 2 5 4 7 8 11 10\n6 12 14 15 13 15 17\n5 14 15 16 12 17\n");
    fprintf(f, "CELL_TYPES 4\n12\n12\n13\n14\n");
    fclose(f);
    egk_context mesh = NULL;
    CHECK_OK(egk_context_create(&mesh));
    CHECK_OK(egk_read_file(mesh, path, NULL));
    egk_fit_options options;
    egk_fit_options_default_v2(&options);
    options.method = EGK_METHOD_PCA;
    egk_ensemble ensemble = NULL;
    CHECK_OK(egk_fit(mesh, &options, &ensemble));
    assert_int_equal(test_stats(ensemble).tetrahedra, 5 + 5 + 3 + 2);
    egk_eval_options eval;
    egk_eval_options_default(&eval);
    for (int a = 0; a < 3; ++a)
      eval.dims[a] = a == 0 ? 30 : 20, eval.origin[a] = -0.45, eval.spacing[a] = 0.1;
    egk_volume volume = NULL;
    CHECK_OK(egk_evaluate(ensemble, &eval, &volume));
    egk_eval_stats stats;
    stats.struct_size = sizeof stats;
    CHECK_OK(egk_volume_get_stats(volume, &stats));
    assert_int_equal(stats.inside_points, 20 * 10 * 10); /* x in (0, 2), y, z in (0, 1) at spacing 0.1 */
    egk_volume_release(volume);
    egk_ensemble_release(ensemble);
    egk_context_release(mesh);
  }

  /* the VTK exporter's POLYDATA comes back with its points and values */
  double xyz[300], values[100];
  unsigned long long seed = 77;
  for (int i = 0; i < 300; ++i) xyz[i] = test_random(&seed);
  for (int i = 0; i < 100; ++i) values[i] = 0.5 * i;
  egk_context context = NULL;
  CHECK_OK(egk_context_create(&context));
  CHECK_OK(egk_context_set_points(context, xyz, xyz + 1, xyz + 2, 100, 24, EGK_ARRAY_BORROW));
  CHECK_OK(egk_context_set_values(context, values, 100, 0, EGK_ARRAY_BORROW));
  egk_ensemble ensemble = fit_context(context, EGK_METHOD_LM);
  const char* exported = temp_path("kernels.vtk");
  CHECK_OK(egk_export_file(ensemble, exported, NULL));
  egk_context back = NULL;
  CHECK_OK(egk_context_create(&back));
  egk_read_options read;
  egk_read_options_default(&read);
  read.variable = "value";
  CHECK_OK(egk_read_file(back, exported, &read));
  egk_ensemble again = fit_context(back, EGK_METHOD_PCA);
  for (size_t i = 0; i < 100; ++i) {
    const egk_kernel a = test_kernel(ensemble, i), b = test_kernel(again, i);
    for (int c = 0; c < 3; ++c) assert_true(a.center[c] == b.center[c]);
    assert_true(a.value == b.value);
  }
  /* the tensor's eigenvalues are the semi-axes: its trace is a + b + c */
  FILE* f = fopen(exported, "r");
  char line[512];
  while (fgets(line, sizeof line, f) && strncmp(line, "TENSORS", 7) != 0) {
  }
  double t[9];
  assert_int_equal(fscanf(f, "%lf %lf %lf %lf %lf %lf %lf %lf %lf", &t[0], &t[1], &t[2], &t[3], &t[4], &t[5],
                          &t[6], &t[7], &t[8]),
                   9);
  fclose(f);
  const egk_kernel first = test_kernel(ensemble, 0);
  assert_true(fabs(t[0] + t[4] + t[8] - (first.axes[0] + first.axes[1] + first.axes[2])) < 1e-12);
  /* the .vtu holds the same points, cells and arrays as XML */
  const char* xml = temp_path("kernels.vtu");
  CHECK_OK(egk_export_file(ensemble, xml, NULL));
  f = fopen(xml, "r");
  static char text[1 << 16];
  const size_t got = fread(text, 1, sizeof text - 1, f);
  text[got] = '\0';
  fclose(f);
  assert_non_null(strstr(text, "<Piece NumberOfPoints=\"100\" NumberOfCells=\"100\">"));
  assert_non_null(strstr(text, "Name=\"kernel\" NumberOfComponents=\"9\""));
  assert_non_null(strstr(text, "Name=\"amplitude\""));
  egk_ensemble_release(again);
  egk_ensemble_release(ensemble);
  egk_context_release(back);

  /* clear errors */
  const char* bad = temp_path("bad.vtk");
  f = fopen(bad, "w");
  fprintf(f, "# vtk DataFile Version 3.0\nimage\nASCII\nDATASET STRUCTURED_POINTS\nDIMENSIONS 2 2 2\n");
  fclose(f);
  assert_int_equal(egk_read_file(context, bad, NULL), EGK_ERROR_FORMAT);
  assert_non_null(strstr(egk_last_error_message(), "STRUCTURED_POINTS"));
  write_structured_vtk(bad, 1);
  f = fopen(bad, "r+b");
  assert_int_equal(ftruncate(fileno(f), 200), 0);
  fclose(f);
  assert_int_equal(egk_read_file(context, bad, NULL), EGK_ERROR_FORMAT);
  assert_non_null(strstr(egk_last_error_message(), "runs past the end"));
  read.variable = "pressure";
  write_structured_vtk(bad, 0);
  assert_int_equal(egk_read_file(context, bad, &read), EGK_ERROR_INVALID_ARGUMENT);
  size_t points = 0;
  CHECK_OK(egk_context_get_info(context, &points, NULL, NULL));
  assert_int_equal(points, 100); /* unchanged by the failed reads */
  egk_context_release(context);
}

/* ---- memory bounds ------------------------------------------------------------------------------- */

#if defined(__SANITIZE_ADDRESS__)
#define UNDER_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define UNDER_ASAN 1
#endif
#endif

/* A field of /proc/self/status in KiB ("VmRSS", "VmHWM"), -1 if unknown. */
static long proc_status_kib(const char* name) {
  FILE* file = fopen("/proc/self/status", "r");
  if (!file) return -1;
  char line[256];
  long value = -1;
  while (fgets(line, sizeof line, file))
    if (strncmp(line, name, strlen(name)) == 0 && line[strlen(name)] == ':')
      value = atol(line + strlen(name) + 1);
  fclose(file);
  return value;
}

typedef struct {
  long growth_kib; /* peak resident memory above the resident memory before the read; -1 if unknown */
  egk_status status;
} ReadMemory;

/* Reads path (and aux) in a child process that first returns its free heap to the system and resets its
 * peak (/proc/self/clear_refs), so that neither earlier peaks nor reused free pages hide the reader's. */
static ReadMemory read_in_child(const char* path, const char* aux) {
  int channel[2];
  assert_int_equal(pipe(channel), 0);
  const pid_t child = fork();
  assert_true(child >= 0);
  if (child == 0) {
    close(channel[0]);
    /* The parent's earlier frees raise glibc's dynamic mmap threshold; fix it at its default, so that
     * large blocks are mapped (and returned on free) whatever ran before the fork. */
    mallopt(M_MMAP_THRESHOLD, 128 * 1024);
    malloc_trim(0);
    FILE* reset = fopen("/proc/self/clear_refs", "w");
    const int peak_reset = reset && fputs("5", reset) >= 0 && fclose(reset) == 0;
    const long before = proc_status_kib("VmRSS");
    ReadMemory result = {-1, EGK_ERROR_INTERNAL};
    egk_context context = NULL;
    egk_read_options options;
    egk_read_options_default(&options);
    options.aux_path = aux;
    if (egk_context_create(&context) == EGK_OK) result.status = egk_read_file(context, path, &options);
    if (peak_reset && before >= 0) result.growth_kib = proc_status_kib("VmHWM") - before;
    _exit(write(channel[1], &result, sizeof result) == (ssize_t)sizeof result ? 0 : 1);
  }
  close(channel[1]);
  ReadMemory result = {-1, EGK_ERROR_INTERNAL};
  const int got = read(channel[0], &result, sizeof result) == (ssize_t)sizeof result;
  close(channel[0]);
  int status = 0;
  assert_int_equal(waitpid(child, &status, 0), child);
  assert_true(got && WIFEXITED(status) && WEXITSTATUS(status) == 0);
  return result;
}

static long long file_size(const char* path) {
  struct stat info;
  assert_int_equal(stat(path, &info), 0);
  return (long long)info.st_size;
}

/* Reading path (+ aux) gives `expected` and grows the peak memory by less than `bound` times the size of
 * the files (the bounds the readers' comments state). */
static void check_memory_bound(const char* what, const char* path, const char* aux, egk_status expected,
                               double bound) {
  const long long size = file_size(path) + (aux ? file_size(aux) : 0);
  const ReadMemory read = read_in_child(path, aux);
  const double ratio = read.growth_kib * 1024.0 / (double)size;
  print_message("%s: %lld KiB of files, peak memory +%ld KiB = %.2fx the files (bound %gx)\n", what,
                size >> 10, read.growth_kib, ratio, bound);
  assert_int_equal(read.status, expected);
#ifdef UNDER_ASAN
  return; /* ASan's quarantine keeps freed memory resident: the ratios mean nothing there */
#endif
  assert_true(read.growth_kib >= 0);
  assert_true(ratio < bound);
}

static void put_be32(FILE* f, uint32_t v) {
  put_u32(f, v, 1);
}

/* Peak memory of reading is a small multiple of the input's size, for valid files and for files that
 * declare far more than they hold (refused without allocating for the declared counts). */
static void test_reader_memory_bounds(void** state) {
  (void)state;
  if (test_under_valgrind()) {
    print_message("memory bounds: skipped under valgrind (its own memory hides the readers')\n");
    return;
  }
  unsigned long long seed = 5;
  const char* path = temp_path("memory_points.vtk");
  FILE* f = fopen(path, "w");
  enum { kPoints = 300000 };
  fprintf(f, "# vtk DataFile Version 3.0\nt\nASCII\nDATASET POLYDATA\nPOINTS %d double\n", kPoints);
  for (int i = 0; i < kPoints; ++i)
    fprintf(f, "%.6f %.6f %.6f\n", test_random(&seed), test_random(&seed), test_random(&seed));
  fprintf(f, "POINT_DATA %d\nSCALARS v float 1\nLOOKUP_TABLE default\n", kPoints);
  for (int i = 0; i < kPoints; ++i) fprintf(f, "%.4f\n", test_random(&seed));
  fclose(f);
  check_memory_bound("VTK ASCII points", path, NULL, EGK_OK, 3.0);

  path = temp_path("memory_points_binary.vtk");
  f = fopen(path, "wb");
  fprintf(f, "# vtk DataFile Version 3.0\nt\nBINARY\nDATASET POLYDATA\nPOINTS %d float\n", kPoints);
  for (int i = 0; i < 3 * kPoints; ++i) put_real(f, test_random(&seed), 1, 4);
  fclose(f);
  check_memory_bound("VTK BINARY float points", path, NULL, EGK_OK, 4.5);

  enum { kHexes = 100000 };
  path = temp_path("memory_hexes.vtk");
  f = fopen(path, "w");
  fprintf(f, "# vtk DataFile Version 3.0\nt\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 8 float\n");
  fprintf(f, "0 0 0 1 0 0 1 1 0 0 1 0 0 0 1 1 0 1 1 1 1 0 1 1\nCELLS %d %d\n", kHexes, 9 * kHexes);
  for (int c = 0; c < kHexes; ++c) fprintf(f, "8 0 1 2 3 4 5 6 7\n");
  fprintf(f, "CELL_TYPES %d\n", kHexes);
  for (int c = 0; c < kHexes; ++c) fprintf(f, "12\n");
  fclose(f);
  check_memory_bound("VTK ASCII hexahedra (the worst case)", path, NULL, EGK_OK, 18.0);

  path = temp_path("memory_hexes_binary.vtk");
  f = fopen(path, "wb");
  fprintf(f, "# vtk DataFile Version 3.0\nt\nBINARY\nDATASET UNSTRUCTURED_GRID\nPOINTS 8 float\n");
  static const float corners[24] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0, 0, 1, 1, 0, 1, 1, 1, 1, 0, 1, 1};
  for (int k = 0; k < 24; ++k) put_real(f, corners[k], 1, 4);
  fprintf(f, "\nCELLS %d %d\n", kHexes, 9 * kHexes);
  for (int c = 0; c < kHexes; ++c) {
    put_be32(f, 8);
    for (uint32_t k = 0; k < 8; ++k) put_be32(f, k);
  }
  fprintf(f, "\nCELL_TYPES %d\n", kHexes);
  for (int c = 0; c < kHexes; ++c) put_be32(f, 12);
  fclose(f);
  check_memory_bound("VTK BINARY hexahedra", path, NULL, EGK_OK, 10.0);

  /* declares 3 million points, holds one: the rest of its 9 MB is spaces */
  path = temp_path("memory_declares.vtk");
  f = fopen(path, "w");
  fprintf(f, "# vtk DataFile Version 3.0\nt\nASCII\nDATASET POLYDATA\nPOINTS 3000000 float\n0 0 0\n");
  static char spaces[1 << 16];
  memset(spaces, ' ', sizeof spaces);
  for (int k = 0; k < 9 * 16; ++k) fwrite(spaces, 1, sizeof spaces, f);
  fclose(f);
  check_memory_bound("VTK declaring 3M points, holding 1", path, NULL, EGK_ERROR_FORMAT, 1.5);

  path = temp_path("memory_points.csv");
  f = fopen(path, "w");
  fprintf(f, "x,y,z,value\n");
  for (int i = 0; i < kPoints; ++i)
    fprintf(f, "%.6f,%.6f,%.6f,%.4f\n", test_random(&seed), test_random(&seed), test_random(&seed),
            test_random(&seed));
  fclose(f);
  check_memory_bound("CSV points", path, NULL, EGK_OK, 4.0);

  path = temp_path("memory_short_rows.csv");
  f = fopen(path, "w");
  fprintf(f, "x,y,z\n");
  for (int i = 0; i < 1000000; ++i) fprintf(f, "%d,%d,%d\n", i % 10, i % 7, i % 3);
  fclose(f);
  check_memory_bound("CSV of the shortest rows (the worst case)", path, NULL, EGK_OK, 10.0);

  const char* xyz = temp_path("memory_grid.xyz");
  const char* q = temp_path("memory_grid.q");
  f = fopen(xyz, "wb");
  enum { kSide = 64 };
  put_u32(f, kSide, 0), put_u32(f, kSide, 0), put_u32(f, kSide, 0);
  for (int k = 0; k < 3 * kSide * kSide * kSide; ++k) put_real(f, test_random(&seed), 0, 4);
  fclose(f);
  f = fopen(q, "wb");
  put_u32(f, kSide, 0), put_u32(f, kSide, 0), put_u32(f, kSide, 0);
  for (int k = 0; k < 4 + 5 * kSide * kSide * kSide; ++k) put_real(f, 1.0, 0, 4);
  fclose(f);
  check_memory_bound("PLOT3D grid + q", xyz, q, EGK_OK, 4.0);
}

/* Whether this process has mapped a file whose path contains `name` (/proc/self/maps). */
static int mapped(const char* name) {
  FILE* maps = fopen("/proc/self/maps", "r");
  assert_non_null(maps);
  char line[4096];
  int found = 0;
  while (!found && fgets(line, sizeof line, maps)) found = strstr(line, name) != NULL;
  fclose(maps);
  return found;
}

/* OpenVDB, most of a process's start-up cost, is loaded only by a vdb export: reading, the other
 * exporters and the plugin list never map it. */
static void test_openvdb_loaded_only_for_vdb(void** state) {
  (void)state;
  const char* points = temp_path("lazy.csv");
  test_write_random_csv(points, 200, 7);
  egk_context context = NULL;
  CHECK_OK(egk_context_create(&context));
  CHECK_OK(egk_read_file(context, points, NULL));
  egk_ensemble ensemble = NULL;
  CHECK_OK(egk_fit(context, NULL, &ensemble));
  CHECK_OK(egk_export_file(ensemble, temp_path("lazy_kernels.csv"), NULL));
  CHECK_OK(egk_export_file(ensemble, temp_path("lazy.ply"), NULL));
  size_t count = 0;
  CHECK_OK(egk_plugin_count(&count));
  int has_vdb = 0;
  for (size_t i = 0; i < count; ++i) {
    egk_plugin_info info;
    info.struct_size = sizeof info;
    CHECK_OK(egk_plugin_get_info(i, &info));
    has_vdb |= info.kind == EGK_PLUGIN_EXPORTER && strcmp(info.name, "vdb") == 0;
  }
  assert_true(count >= 6);
  if (mapped("libopenvdb") || mapped("egk_vdb_openvdb"))
    fail_msg("OpenVDB is loaded though no vdb was written");
  if (has_vdb) { /* built with OpenVDB: the first vdb export loads it */
    CHECK_OK(egk_export_file(ensemble, temp_path("lazy.vdb"), NULL));
    assert_true(mapped("egk_vdb_openvdb") && mapped("libopenvdb"));
  }
  egk_ensemble_release(ensemble);
  egk_context_release(context);
}

int main(void) {
  snprintf(temp_dir, sizeof temp_dir, "%s/plugins_tmp", test_tmp_dir());
  char command[600];
  snprintf(command, sizeof command, "mkdir -p '%s'", temp_dir);
  if (system(command) != 0) return 1;
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_plot3d_layouts),
      cmocka_unit_test(test_plot3d_errors_leave_context_unchanged),
      cmocka_unit_test(test_csv_reader),
      cmocka_unit_test(test_csv_kernel_export),
      cmocka_unit_test(test_ply_export),
      cmocka_unit_test(test_vtk_reader),
      cmocka_unit_test(test_csv_line_endings_and_bom),
      cmocka_unit_test(test_reader_memory_bounds),
      cmocka_unit_test(test_openvdb_loaded_only_for_vdb), /* last: it writes this process's only vdb */
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
