/* Evaluation through the C ABI (paper section 4): the lattice sum in closed form, eq. 10 against brute
 * force, the inside-mesh test on known shapes, value updates, refinement, and the eval slice PNGs. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <cmocka.h>
#include <png.h>
#include <unistd.h>

#include "test_util.h"

/* Fits points; nz = 0 means scattered (nx = the point count). */
static egk_ensemble fit_grid(const double* xyz, size_t nx, size_t ny, size_t nz, egk_topology topology) {
  egk_context context = NULL;
  CHECK_OK(egk_context_create(&context));
  CHECK_OK(
      egk_context_set_points(context, xyz, xyz + 1, xyz + 2, nz ? nx * ny * nz : nx, 24, EGK_ARRAY_BORROW));
  if (nz > 0) CHECK_OK(egk_context_set_structured(context, nx, ny, nz));
  egk_fit_options options;
  egk_fit_options_default_v2(&options);
  options.topology = topology;
  /* the paper's kernels: these tests pin the literal sums, the refinement is asked for where tested */
  options.ghosts = 0, options.refine = 0, options.terms = EGK_TERMS_PLAIN;
  egk_ensemble ensemble = NULL;
  CHECK_OK(egk_fit(context, &options, &ensemble));
  egk_context_release(context);
  return ensemble;
}

static double* lattice_points(size_t nx, size_t ny, size_t nz, double h) {
  double* xyz = malloc(sizeof(double) * 3 * nx * ny * nz);
  size_t p = 0;
  for (size_t k = 0; k < nz; ++k)
    for (size_t j = 0; j < ny; ++j)
      for (size_t i = 0; i < nx; ++i, ++p) xyz[3 * p] = h * i, xyz[3 * p + 1] = h * j, xyz[3 * p + 2] = h * k;
  return xyz;
}

static double* copy_field(egk_volume volume, egk_volume_field field, size_t* count) {
  egk_eval_stats s;
  s.struct_size = sizeof s;
  CHECK_OK(egk_volume_get_stats(volume, &s));
  *count = s.dims[0] * s.dims[1] * s.dims[2];
  double* out = malloc(sizeof(double) * *count);
  CHECK_OK(egk_volume_copy_field(volume, field, out, *count));
  return out;
}

/* 1. Deep inside a cubic lattice (h = 1) every kernel is the sphere of radius sqrt(3)/2, so
 * C(x) = sum_n 0.25^(|x - n|^2 / 0.75), summed here independently over the lattice points near x. */
static void test_lattice_sum_closed_form(void** state) {
  (void)state;
  const size_t n = 14;
  double* xyz = lattice_points(n, n, n, 1.0);
  egk_ensemble ensemble = fit_grid(xyz, n, n, n, EGK_TOPOLOGY_CELLS);
  egk_eval_options options;
  egk_eval_options_default(&options);
  options.cutoff = 1e-15;
  for (int a = 0; a < 3; ++a)
    options.dims[a] = 9, options.origin[a] = 5.1 + 0.07 * a, options.spacing[a] = 0.37;
  egk_volume volume = NULL;
  CHECK_OK(egk_evaluate(ensemble, &options, &volume));
  size_t count = 0;
  double* weight = copy_field(volume, EGK_FIELD_WEIGHT, &count);
  double worst = 0.0;
  size_t v = 0;
  for (size_t k = 0; k < 9; ++k)
    for (size_t j = 0; j < 9; ++j)
      for (size_t i = 0; i < 9; ++i, ++v) {
        const double x[3] = {options.origin[0] + 0.37 * i, options.origin[1] + 0.37 * j,
                             options.origin[2] + 0.37 * k};
        double sum = 0.0;
        for (int c = 0; c < 14; ++c)
          for (int b = 0; b < 14; ++b)
            for (int a = 0; a < 14; ++a) {
              const double d2 = (x[0] - a) * (x[0] - a) + (x[1] - b) * (x[1] - b) + (x[2] - c) * (x[2] - c);
              if (d2 < 36.0) sum += pow(0.25, d2 / 0.75);
            }
        if (fabs(weight[v] - sum) > worst) worst = fabs(weight[v] - sum);
      }
  print_message("lattice sum: largest difference %.3g (C about %.4f)\n", worst, weight[0]);
  assert_true(worst < 1e-6);
  free(weight);
  egk_volume_release(volume);
  egk_ensemble_release(ensemble);
  free(xyz);
}

/* 2. eq. 10 S and the max weight against brute force: every kernel at every grid point, no truncation. */
static void check_against_brute_force(egk_ensemble ensemble, double cutoff, double tolerance) {
  egk_eval_options options;
  egk_eval_options_default(&options);
  options.grid = 18;
  options.cutoff = cutoff;
  egk_volume volume = NULL;
  CHECK_OK(egk_evaluate(ensemble, &options, &volume));
  egk_eval_stats s;
  s.struct_size = sizeof s;
  CHECK_OK(egk_volume_get_stats(volume, &s));
  size_t count = 0, kernels = 0;
  double* inside = copy_field(volume, EGK_FIELD_INSIDE, &count);
  CHECK_OK(egk_ensemble_count(ensemble, &kernels));
  double squares = 0.0, max_weight = 0.0, sum_all = 0.0, sum_out = 0.0;
  size_t inside_count = 0, v = 0;
  for (size_t k = 0; k < s.dims[2]; ++k)
    for (size_t j = 0; j < s.dims[1]; ++j)
      for (size_t i = 0; i < s.dims[0]; ++i, ++v) {
        const double x[3] = {s.origin[0] + i * s.spacing[0], s.origin[1] + j * s.spacing[1],
                             s.origin[2] + k * s.spacing[2]};
        double c = 0.0;
        for (size_t n = 0; n < kernels; ++n) {
          const egk_kernel kern = test_kernel(ensemble, n);
          if (kern.flags & EGK_KERNEL_DUPLICATE) continue;
          const double d[3] = {x[0] - kern.center[0], x[1] - kern.center[1], x[2] - kern.center[2]};
          double q = 0.0;
          for (int r = 0; r < 3; ++r)
            for (int cc = 0; cc < 3; ++cc) q += d[r] * kern.quadric[3 * r + cc] * d[cc];
          c += kern.amplitude * pow(0.25, q);
        }
        sum_all += c;
        if (inside[v] == 0.0) {
          sum_out += c;
          continue;
        }
        ++inside_count;
        squares += (c - 1.0) * (c - 1.0);
        if (c > max_weight) max_weight = c;
      }
  const double brute_s = sqrt(squares / inside_count);
  print_message("cutoff %g: S %.9f (brute %.9f), max %.9f (brute %.9f), leakage %.6f (brute %.6f)\n", cutoff,
                s.S, brute_s, s.max_weight, max_weight, s.leakage, sum_out / sum_all);
  assert_int_equal(s.inside_points, inside_count);
  assert_true(fabs(s.S - brute_s) <= tolerance);
  assert_true(fabs(s.max_weight - max_weight) <= tolerance);
  assert_true(fabs(s.leakage - sum_out / sum_all) <= tolerance);
  free(inside);
  egk_volume_release(volume);
}

static void test_statistics_against_brute_force(void** state) {
  (void)state;
  const size_t count = 300;
  double* xyz = malloc(sizeof(double) * 3 * count);
  unsigned long long seed = 21;
  for (size_t i = 0; i < 3 * count; ++i) xyz[i] = test_random(&seed);
  egk_ensemble ensemble = fit_grid(xyz, count, 1, 0, EGK_TOPOLOGY_DELAUNAY);
  /* Truncation at g < cutoff drops at most cutoff per kernel and point: with 300 kernels the sum moves by
   * less than 300 * cutoff. */
  check_against_brute_force(ensemble, 1e-10, 300 * 1e-10);
  check_against_brute_force(ensemble, 1e-3, 0.3);
  CHECK_OK(egk_ensemble_refine(ensemble, NULL, NULL)); /* amplitudes are honoured */
  check_against_brute_force(ensemble, 1e-10, 300 * 1e-10 * 20);
  egk_ensemble_release(ensemble);
  free(xyz);
}

/* density_only gives the same kernel sums, bit for bit, without the inside test: its INSIDE and LINEAR
 * fields are refused and its eq. 10 statistics are NaN. */
static void test_density_only(void** state) {
  (void)state;
  const size_t count = 300;
  double* xyz = malloc(sizeof(double) * 3 * count);
  unsigned long long seed = 23;
  for (size_t i = 0; i < 3 * count; ++i) xyz[i] = test_random(&seed);
  egk_ensemble ensemble = fit_grid(xyz, count, 1, 0, EGK_TOPOLOGY_DELAUNAY);
  egk_eval_options options;
  egk_eval_options_default(&options);
  options.grid = 24;
  egk_volume full = NULL, fast = NULL;
  CHECK_OK(egk_evaluate(ensemble, &options, &full));
  options.density_only = 1;
  CHECK_OK(egk_evaluate(ensemble, &options, &fast));
  const egk_volume_field fields[3] = {EGK_FIELD_WEIGHT, EGK_FIELD_VALUE_SUM, EGK_FIELD_DENSITY};
  for (int f = 0; f < 3; ++f) {
    size_t n = 0, m = 0;
    double* a = copy_field(full, fields[f], &n);
    double* b = copy_field(fast, fields[f], &m);
    assert_int_equal(n, m);
    assert_memory_equal(a, b, n * sizeof(double));
    free(a), free(b);
  }
  double scratch[24 * 24 * 24];
  assert_int_equal(egk_volume_copy_field(fast, EGK_FIELD_INSIDE, scratch, 24 * 24 * 24),
                   EGK_ERROR_INVALID_ARGUMENT);
  assert_int_equal(egk_volume_copy_field(fast, EGK_FIELD_LINEAR, scratch, 24 * 24 * 24),
                   EGK_ERROR_INVALID_ARGUMENT);
  egk_eval_stats s;
  s.struct_size = sizeof s;
  CHECK_OK(egk_volume_get_stats(fast, &s));
  assert_true(isnan(s.S) && s.inside_points == 0);
  options.density_only = 2;
  egk_volume none = NULL;
  assert_int_equal(egk_evaluate(ensemble, &options, &none), EGK_ERROR_INVALID_ARGUMENT);
  assert_null(none);
  egk_volume_release(full), egk_volume_release(fast);
  egk_ensemble_release(ensemble);
  free(xyz);
}

/* 3. Inside test: a box mesh on a grid that extends past it, and a curved non-convex shell against a
 * brute-force barycentric test over every tetrahedron. */
static void test_inside_box(void** state) {
  (void)state;
  double* xyz = lattice_points(7, 5, 3, 0.5); /* the box [0,3] x [0,2] x [0,1] */
  egk_ensemble ensemble = fit_grid(xyz, 7, 5, 3, EGK_TOPOLOGY_CELLS);
  egk_eval_options options;
  egk_eval_options_default(&options);
  for (int a = 0; a < 3; ++a) options.dims[a] = 45, options.origin[a] = -0.55, options.spacing[a] = 0.1;
  egk_volume volume = NULL;
  CHECK_OK(egk_evaluate(ensemble, &options, &volume));
  egk_eval_stats s;
  s.struct_size = sizeof s;
  CHECK_OK(egk_volume_get_stats(volume, &s));
  size_t exact = 0;
  for (size_t k = 0; k < 45; ++k)
    for (size_t j = 0; j < 45; ++j)
      for (size_t i = 0; i < 45; ++i) {
        const double x = -0.55 + 0.1 * i, y = -0.55 + 0.1 * j, z = -0.55 + 0.1 * k;
        exact += x > 0 && x < 3 && y > 0 && y < 2 && z > 0 && z < 1;
      }
  assert_int_equal(s.inside_points, exact);
  assert_int_equal(exact, 30 * 20 * 10);
  egk_volume_release(volume);
  egk_ensemble_release(ensemble);
  free(xyz);
}

static void test_inside_curved_shell(void** state) {
  (void)state;
  const size_t nx = 6, ny = 17, nz = 4, n = nx * ny * nz;
  double* xyz = malloc(sizeof(double) * 3 * n);
  size_t p = 0;
  for (size_t k = 0; k < nz; ++k)
    for (size_t j = 0; j < ny; ++j)
      for (size_t i = 0; i < nx; ++i, ++p) {
        const double r = 1.0 + 0.2 * i, t = 3.14159265358979 * j / (ny - 1);
        xyz[3 * p] = r * cos(t), xyz[3 * p + 1] = r * sin(t), xyz[3 * p + 2] = 0.3 * k + 0.05 * sin(t);
      }
  egk_ensemble ensemble = fit_grid(xyz, nx, ny, nz, EGK_TOPOLOGY_CELLS);
  egk_eval_options options;
  egk_eval_options_default(&options);
  options.grid = 40;
  egk_volume volume = NULL;
  CHECK_OK(egk_evaluate(ensemble, &options, &volume));
  egk_eval_stats s;
  s.struct_size = sizeof s;
  CHECK_OK(egk_volume_get_stats(volume, &s));
  /* brute force: every grid point against every tetrahedron of the same 5-tet split, written out here */
  static const int even[5][4] = {{0, 3, 5, 6}, {1, 0, 3, 5}, {2, 0, 3, 6}, {4, 0, 5, 6}, {7, 3, 5, 6}};
  static const int odd[5][4] = {{1, 2, 4, 7}, {0, 1, 2, 4}, {3, 1, 2, 7}, {5, 1, 4, 7}, {6, 2, 4, 7}};
  size_t brute = 0;
  for (size_t gk = 0; gk < s.dims[2]; ++gk)
    for (size_t gj = 0; gj < s.dims[1]; ++gj)
      for (size_t gi = 0; gi < s.dims[0]; ++gi) {
        const double x[3] = {s.origin[0] + gi * s.spacing[0], s.origin[1] + gj * s.spacing[1],
                             s.origin[2] + gk * s.spacing[2]};
        int found = 0;
        for (size_t k = 0; k + 1 < nz && !found; ++k)
          for (size_t j = 0; j + 1 < ny && !found; ++j)
            for (size_t i = 0; i + 1 < nx && !found; ++i)
              for (int t = 0; t < 5 && !found; ++t) {
                const int* corners = ((i + j + k) % 2 == 0) ? even[t] : odd[t];
                double v[4][3];
                for (int c = 0; c < 4; ++c) {
                  const int m = corners[c];
                  const size_t q = (i + (m & 1)) + nx * ((j + ((m >> 1) & 1)) + ny * (k + ((m >> 2) & 1)));
                  for (int a = 0; a < 3; ++a) v[c][a] = xyz[3 * q + a];
                }
                /* signs of the four sub-volumes */
                double vol[5];
                for (int f = 0; f <= 4; ++f) {
                  double w[4][3];
                  for (int c = 0; c < 4; ++c)
                    for (int a = 0; a < 3; ++a) w[c][a] = (c == f) ? x[a] : v[c][a];
                  double e[3][3];
                  for (int c = 1; c < 4; ++c)
                    for (int a = 0; a < 3; ++a) e[c - 1][a] = w[c][a] - w[0][a];
                  vol[f] = e[0][0] * (e[1][1] * e[2][2] - e[1][2] * e[2][1]) -
                           e[0][1] * (e[1][0] * e[2][2] - e[1][2] * e[2][0]) +
                           e[0][2] * (e[1][0] * e[2][1] - e[1][1] * e[2][0]);
                }
                const double total = vol[4];
                found = fabs(total) > 1e-12;
                for (int f = 0; f < 4 && found; ++f) found = vol[f] * total >= -1e-12 * fabs(total);
              }
        brute += found;
      }
  print_message("curved shell: %zu grid points inside (brute force %zu)\n", s.inside_points, brute);
  assert_int_equal(s.inside_points, brute);
  assert_true(brute > 100);
  egk_volume_release(volume);
  egk_ensemble_release(ensemble);
  free(xyz);
}

static void test_set_values_and_refine(void** state) {
  (void)state;
  double* xyz = lattice_points(8, 8, 8, 1.0);
  egk_ensemble ensemble = fit_grid(xyz, 8, 8, 8, EGK_TOPOLOGY_CELLS);
  const egk_kernel before = test_kernel(ensemble, 100);
  double values[512];
  for (int i = 0; i < 512; ++i) values[i] = 3.0 * i;
  CHECK_OK(egk_ensemble_set_values(ensemble, values, 512, 0));
  const egk_kernel after = test_kernel(ensemble, 100);
  assert_memory_equal(before.axes, after.axes, sizeof before.axes);
  assert_memory_equal(before.rotation, after.rotation, sizeof before.rotation);
  assert_true(after.value == 300.0);
  values[7] = NAN;
  assert_int_equal(egk_ensemble_set_values(ensemble, values, 512, 0), EGK_ERROR_NONFINITE);
  assert_true(test_kernel(ensemble, 8).value == 24.0); /* nothing changed */
  assert_int_equal(egk_ensemble_set_values(ensemble, values, 10, 0), EGK_ERROR_INVALID_ARGUMENT);

  egk_volume raw = NULL, refined = NULL;
  egk_eval_options options;
  egk_eval_options_default(&options);
  options.grid = 30;
  CHECK_OK(egk_evaluate(ensemble, &options, &raw));
  egk_refine_stats rs;
  rs.struct_size = sizeof rs;
  CHECK_OK(egk_ensemble_refine(ensemble, NULL, &rs));
  CHECK_OK(egk_evaluate(ensemble, &options, &refined));
  egk_eval_stats a, b;
  a.struct_size = b.struct_size = sizeof a;
  CHECK_OK(egk_volume_get_stats(raw, &a));
  CHECK_OK(egk_volume_get_stats(refined, &b));
  print_message("lattice 8^3: S %.4f -> %.4f (mean %.3f -> %.3f), sample RMS %.4f -> %.4f\n", a.S, b.S,
                a.mean_weight, b.mean_weight, rs.rms_before, rs.rms_after);
  assert_true(a.mean_weight > 2.0); /* the literal kernels sum to about 2.2 */
  assert_true(b.S < 0.1 * a.S);     /* refinement brings the sum to about 1 */
  assert_true(rs.rms_after < 0.2 * rs.rms_before);
  assert_true(test_kernel(ensemble, 100).amplitude < 0.6);
  egk_volume_release(raw);
  egk_volume_release(refined);
  egk_ensemble_release(ensemble);
  free(xyz);
}

/* Kernels given back (as from a kernel CSV) evaluate exactly like the fitted ensemble; bad ones are refused.
 */
static void test_ensemble_from_kernels(void** state) {
  (void)state;
  double* xyz = lattice_points(6, 6, 6, 1.0);
  egk_context context = NULL;
  CHECK_OK(egk_context_create(&context));
  CHECK_OK(egk_context_set_points(context, xyz, xyz + 1, xyz + 2, 216, 24, EGK_ARRAY_BORROW));
  CHECK_OK(egk_context_set_structured(context, 6, 6, 6));
  egk_fit_options options;
  egk_fit_options_default_v2(&options);
  egk_ensemble fitted = NULL, given = NULL;
  CHECK_OK(egk_fit(context, &options, &fitted));
  CHECK_OK(egk_ensemble_refine(fitted, NULL, NULL));
  egk_kernel kernels[216];
  for (size_t i = 0; i < 216; ++i) kernels[i] = test_kernel(fitted, i);
  CHECK_OK(egk_ensemble_from_kernels(context, &options, kernels, 216, &given));
  assert_int_equal(test_stats(given).refined, 1);
  egk_volume a = NULL, b = NULL;
  CHECK_OK(egk_evaluate(fitted, NULL, &a));
  CHECK_OK(egk_evaluate(given, NULL, &b));
  egk_eval_stats sa, sb;
  sa.struct_size = sb.struct_size = sizeof sa;
  CHECK_OK(egk_volume_get_stats(a, &sa));
  CHECK_OK(egk_volume_get_stats(b, &sb));
  assert_true(sa.S == sb.S && sa.max_weight == sb.max_weight && sa.inside_points == sb.inside_points);
  egk_ensemble bad = NULL;
  kernels[5].center[0] += 0.5;
  assert_int_equal(egk_ensemble_from_kernels(context, &options, kernels, 216, &bad),
                   EGK_ERROR_INVALID_ARGUMENT);
  kernels[5].center[0] -= 0.5;
  kernels[7].axes[1] = -1.0;
  assert_int_equal(egk_ensemble_from_kernels(context, &options, kernels, 216, &bad),
                   EGK_ERROR_INVALID_ARGUMENT);
  kernels[7].axes[1] = 1.0;
  assert_int_equal(egk_ensemble_from_kernels(context, &options, kernels, 215, &bad),
                   EGK_ERROR_INVALID_ARGUMENT);
  assert_null(bad);
  egk_volume_release(a);
  egk_volume_release(b);
  egk_ensemble_release(fitted);
  egk_ensemble_release(given);
  egk_context_release(context);
  free(xyz);
}

/* 6. The slice PNG decodes to the expected size, with the colour bar spanning the colour map over the
 * range reported by egk eval. */
static void test_slice_png(void** state) {
  (void)state;
  const char* cli = getenv("EGK_CLI");
  const char* tmp = test_tmp_dir();
  assert_non_null(cli);
  char csv[1024], png_path[1024], command[4096], out[8192];
  snprintf(csv, sizeof csv, "%s/eval_points.csv", tmp);
  snprintf(png_path, sizeof png_path, "%s/eval_weight.png", tmp);
  test_write_random_csv(csv, 400, 4);
  snprintf(command, sizeof command, "'%s' eval '%s' --grid 32 --slice z=0.5 --png-weight '%s' --json", cli,
           csv, png_path);
  FILE* pipe = popen(command, "r");
  const size_t got = fread(out, 1, sizeof out - 1, pipe);
  out[got] = '\0';
  assert_int_equal(pclose(pipe), 0);
  const char* range = strstr(out, "\"weight_range\": [");
  assert_non_null(range);
  double lo = 0, hi = 0;
  assert_int_equal(sscanf(range, "\"weight_range\": [%lf, %lf]", &lo, &hi), 2);

  png_image image;
  memset(&image, 0, sizeof image);
  image.version = PNG_IMAGE_VERSION;
  assert_true(png_image_begin_read_from_file(&image, png_path));
  image.format = PNG_FORMAT_RGB;
  unsigned char* pixels = malloc(PNG_IMAGE_SIZE(image));
  assert_true(png_image_finish_read(&image, NULL, pixels, 0, NULL));
  /* 32 x 32 slice, scaled by 8 to 256 px, 16 px gap, 24 px bar, 80 px labels; 20 px margins */
  assert_int_equal(image.width, 256 + 16 + 24 + 80);
  assert_int_equal(image.height, 256 + 40);
  const unsigned char* top = pixels + 3 * ((size_t)20 * image.width + 256 + 16 + 12);
  const unsigned char* bottom = pixels + 3 * ((size_t)(20 + 255) * image.width + 256 + 16 + 12);
  assert_true(top[0] == 253 && top[1] == 231 && top[2] == 37);       /* colour map at 1 */
  assert_true(bottom[0] == 68 && bottom[1] == 1 && bottom[2] == 84); /* colour map at 0 */
  free(pixels);

  /* the tEXt chunks carry the same range */
  FILE* file = fopen(png_path, "rb");
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
  png_infop info = png_create_info_struct(png);
  png_init_io(png, file);
  png_read_info(png, info);
  png_textp texts = NULL;
  int n = 0;
  png_get_text(png, info, &texts, &n);
  int seen = 0;
  for (int t = 0; t < n; ++t) {
    if (strcmp(texts[t].key, "egk:min") == 0)
      assert_true(fabs(atof(texts[t].text) - lo) <= 1e-8 * (1 + fabs(lo))), ++seen;
    if (strcmp(texts[t].key, "egk:max") == 0)
      assert_true(fabs(atof(texts[t].text) - hi) <= 1e-8 * (1 + fabs(hi))), ++seen;
    if (strcmp(texts[t].key, "egk:size") == 0) assert_string_equal(texts[t].text, "32x32"), ++seen;
  }
  assert_int_equal(seen, 3);
  assert_true(hi > lo && lo >= 0.0);
  png_destroy_read_struct(&png, &info, NULL);
  fclose(file);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_lattice_sum_closed_form),
      cmocka_unit_test(test_statistics_against_brute_force),
      cmocka_unit_test(test_density_only),
      cmocka_unit_test(test_inside_box),
      cmocka_unit_test(test_inside_curved_shell),
      cmocka_unit_test(test_set_values_and_refine),
      cmocka_unit_test(test_ensemble_from_kernels),
      cmocka_unit_test(test_slice_png),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
