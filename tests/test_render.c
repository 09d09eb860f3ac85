/* Rendering through the C ABI: the X-ray footprint of one kernel against its analytic integral and
 * projected covariance; determinism across thread counts. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <cmocka.h>

#include "test_util.h"

/* An ensemble whose kernel 0 is the given ellipsoid and whose other 4 kernels have amplitude 0. */
static egk_ensemble single_kernel(const double axes[3], const double rotation[9], double amplitude) {
  static const double xyz[15] = {0, 0, 0, 3, 0, 0, 0, 3, 0, 0, 0, 3, 3, 3, 3};
  egk_context context = NULL;
  CHECK_OK(egk_context_create(&context));
  CHECK_OK(egk_context_set_points(context, xyz, xyz + 1, xyz + 2, 5, 24, EGK_ARRAY_BORROW));
  egk_kernel kernels[5];
  for (int k = 0; k < 5; ++k) {
    memset(&kernels[k], 0, sizeof kernels[k]);
    kernels[k].struct_size = sizeof kernels[k];
    for (int a = 0; a < 3; ++a) kernels[k].center[a] = xyz[3 * k + a], kernels[k].axes[a] = 1.0;
    kernels[k].rotation[0] = kernels[k].rotation[4] = kernels[k].rotation[8] = 1.0;
    kernels[k].amplitude = 0.0;
  }
  memcpy(kernels[0].axes, axes, sizeof kernels[0].axes);
  memcpy(kernels[0].rotation, rotation, sizeof kernels[0].rotation);
  kernels[0].amplitude = amplitude;
  egk_ensemble ensemble = NULL;
  CHECK_OK(egk_ensemble_from_kernels(context, NULL, kernels, 5, &ensemble));
  egk_context_release(context);
  return ensemble;
}

static egk_image render_centered_fov(egk_ensemble ensemble, double azimuth, double elevation,
                                     unsigned threads, double fov) {
  egk_render_options options;
  CHECK_OK(egk_render_options_default_v2(&options));
  options.width = 300, options.height = 260;
  options.azimuth = azimuth, options.elevation = elevation;
  options.extent = 12.0;
  options.use_target = 1; /* look at kernel 0 */
  options.cutoff = 1e-9;
  options.threads = threads;
  options.fov = fov;
  options.clip = 0; /* the footprint's whole line integral */
  egk_image image = NULL;
  CHECK_OK(egk_render(ensemble, &options, &image));
  return image;
}

static egk_image render_centered(egk_ensemble ensemble, double azimuth, double elevation, unsigned threads) {
  return render_centered_fov(ensemble, azimuth, elevation, threads, 0.0);
}

static void test_xray_single_kernel(void** state) {
  (void)state;
  unsigned long long seed = 99;
  for (int trial = 0; trial < 5; ++trial) {
    const double axes[3] = {1.0 + test_random(&seed), 0.5 + test_random(&seed),
                            0.3 + 0.5 * test_random(&seed)};
    double r[9];
    test_rotation(test_random(&seed) - 0.5, test_random(&seed) - 0.5, test_random(&seed) - 0.5,
                  test_random(&seed) - 0.5, r);
    const double amplitude = 0.5 + test_random(&seed);
    egk_ensemble ensemble = single_kernel(axes, r, amplitude);
    const double azimuth = 360.0 * test_random(&seed), elevation = 160.0 * test_random(&seed) - 80.0;
    egk_image image = render_centered(ensemble, azimuth, elevation, 2);
    egk_image_info info;
    info.struct_size = sizeof info;
    CHECK_OK(egk_image_get_info(image, &info));
    const size_t count = (size_t)info.width * info.height;
    double* weight = malloc(sizeof(double) * count);
    CHECK_OK(egk_image_copy_channel(image, EGK_IMAGE_WEIGHT, weight, count));

    /* integral: pixel sum x pixel area against pi^(3/2) a b c / (ln 4)^(3/2) * amplitude */
    const double pixel_area = info.pixel_size * info.pixel_size;
    double total = 0.0, mx = 0.0, my = 0.0;
    for (unsigned j = 0; j < info.height; ++j)
      for (unsigned i = 0; i < info.width; ++i) {
        const double w = weight[(size_t)j * info.width + i];
        const double x = (i + 0.5 - 0.5 * info.width) * info.pixel_size,
                     y = (0.5 * info.height - j - 0.5) * info.pixel_size;
        total += w, mx += w * x, my += w * y;
      }
    mx /= total, my /= total;
    const double analytic = amplitude * pow(M_PI, 1.5) * axes[0] * axes[1] * axes[2] / pow(log(4.0), 1.5);
    double sxx = 0, sxy = 0, syy = 0;
    for (unsigned j = 0; j < info.height; ++j)
      for (unsigned i = 0; i < info.width; ++i) {
        const double w = weight[(size_t)j * info.width + i];
        const double x = (i + 0.5 - 0.5 * info.width) * info.pixel_size - mx;
        const double y = (0.5 * info.height - j - 0.5) * info.pixel_size - my;
        sxx += w * x * x, sxy += w * x * y, syy += w * y * y;
      }
    sxx /= total, sxy /= total, syy /= total;
    /* analytic projected covariance: V Sigma V^T, Sigma = R diag(a^2 / (2 ln 4)) R^T */
    double sigma[9] = {0}, screen[2][2] = {{0, 0}, {0, 0}};
    for (int p = 0; p < 3; ++p)
      for (int q = 0; q < 3; ++q)
        for (int a = 0; a < 3; ++a)
          sigma[3 * p + q] += r[3 * p + a] * r[3 * q + a] * axes[a] * axes[a] / (2 * log(4.0));
    for (int u = 0; u < 2; ++u)
      for (int v = 0; v < 2; ++v)
        for (int p = 0; p < 3; ++p)
          for (int q = 0; q < 3; ++q)
            screen[u][v] += info.view[3 * u + p] * sigma[3 * p + q] * info.view[3 * v + q];
    const double scale = screen[0][0] + screen[1][1];
    print_message(
        "trial %d: integral %.6f analytic %.6f; moments (%.5f %.5f %.5f) analytic (%.5f %.5f %.5f)\n", trial,
        total * pixel_area, analytic, sxx, sxy, syy, screen[0][0], screen[0][1], screen[1][1]);
    assert_true(fabs(total * pixel_area - analytic) <= 0.005 * analytic);
    assert_true(fabs(sxx - screen[0][0]) <= 0.01 * scale);
    assert_true(fabs(sxy - screen[0][1]) <= 0.01 * scale);
    assert_true(fabs(syy - screen[1][1]) <= 0.01 * scale);
    assert_true(fabs(mx) < 0.01 * sqrt(scale) && fabs(my) < 0.01 * sqrt(scale)); /* centred on the target */

    /* perspective (EWA local affine): the kernel at the target integrates to the same mass at the target's
     * pixel size */
    egk_image wide = render_centered_fov(ensemble, azimuth, elevation, 2, 40.0);
    egk_image_info wide_info;
    wide_info.struct_size = sizeof wide_info;
    CHECK_OK(egk_image_get_info(wide, &wide_info));
    double* wide_weight = malloc(sizeof(double) * count);
    CHECK_OK(egk_image_copy_channel(wide, EGK_IMAGE_WEIGHT, wide_weight, count));
    double wide_total = 0.0;
    for (size_t v = 0; v < count; ++v) wide_total += wide_weight[v];
    print_message("trial %d perspective: integral %.6f analytic %.6f\n", trial,
                  wide_total * wide_info.pixel_size * wide_info.pixel_size, analytic);
    assert_true(fabs(wide_total * wide_info.pixel_size * wide_info.pixel_size - analytic) <=
                0.005 * analytic);
    free(wide_weight);
    egk_image_release(wide);

    egk_image one = render_centered(ensemble, azimuth, elevation, 1);
    double* weight_one = malloc(sizeof(double) * count);
    CHECK_OK(egk_image_copy_channel(one, EGK_IMAGE_WEIGHT, weight_one, count));
    assert_memory_equal(weight, weight_one, sizeof(double) * count);
    free(weight_one);
    egk_image_release(one);
    free(weight);
    egk_image_release(image);
    egk_ensemble_release(ensemble);
  }
}

/* 2. The sheets of the composited path, summed with opacity out of the picture, give the X-ray image. */
static void test_sheets_sum_to_xray(void** state) {
  (void)state;
  const size_t count = 200;
  double xyz[600], values[200];
  unsigned long long seed = 8;
  for (size_t i = 0; i < 3 * count; ++i) xyz[i] = test_random(&seed);
  for (size_t i = 0; i < count; ++i) values[i] = xyz[3 * i];
  egk_context context = NULL;
  CHECK_OK(egk_context_create(&context));
  CHECK_OK(egk_context_set_points(context, xyz, xyz + 1, xyz + 2, count, 24, EGK_ARRAY_BORROW));
  CHECK_OK(egk_context_set_values(context, values, count, 0, EGK_ARRAY_BORROW));
  egk_fit_options fit;
  egk_fit_options_default_v2(&fit);
  egk_ensemble ensemble = NULL;
  CHECK_OK(egk_fit(context, &fit, &ensemble));
  egk_render_options options;
  egk_render_options_default_v2(&options);
  options.width = 160, options.height = 120, options.cutoff = 1e-8, options.sheets = 40;
  options.clip = 0; /* the composite's sheets are not clipped to the mesh */
  egk_image xray = NULL, composite = NULL;
  CHECK_OK(egk_render(ensemble, &options, &xray));
  options.mode = EGK_RENDER_COMPOSITE;
  CHECK_OK(egk_render(ensemble, &options, &composite));
  const size_t n = 160 * 120;
  double* a = malloc(sizeof(double) * n);
  double* b = malloc(sizeof(double) * n);
  CHECK_OK(egk_image_copy_channel(xray, EGK_IMAGE_WEIGHT, a, n));
  CHECK_OK(egk_image_copy_channel(composite, EGK_IMAGE_WEIGHT, b, n));
  double peak = 0, worst = 0, sum_a = 0, sum_b = 0;
  for (size_t v = 0; v < n; ++v) peak = a[v] > peak ? a[v] : peak;
  for (size_t v = 0; v < n; ++v) {
    sum_a += a[v], sum_b += b[v];
    if (a[v] > 1e-3 * peak && fabs(a[v] - b[v]) / a[v] > worst) worst = fabs(a[v] - b[v]) / a[v];
  }
  print_message("sheets vs X-ray: total %.9g vs %.9g, largest relative pixel difference %.3g\n", sum_b, sum_a,
                worst);
  assert_true(fabs(sum_a - sum_b) <= 0.01 * sum_a);
  assert_true(worst <= 0.01);
  double dummy[1];
  assert_int_equal(egk_image_copy_channel(composite, EGK_IMAGE_VALUE, dummy, 1), EGK_ERROR_INVALID_ARGUMENT);
  free(a), free(b);
  egk_image_release(xray);
  egk_image_release(composite);
  egk_ensemble_release(ensemble);
  egk_context_release(context);
}

/* 3. One kernel (value 1) through a step transfer function at g = 0.5: the opaque silhouette is the
 * projection of the ellipsoid q <= log4(2), an ellipse of area pi q sqrt(det((V Q^-1 V^T)_2x2)). */
static void test_composite_silhouette(void** state) {
  (void)state;
  const double axes[3] = {1.6, 1.0, 0.55};
  double r[9];
  test_rotation(0.8, 0.3, -0.4, 0.2, r);
  egk_ensemble ensemble = single_kernel(axes, r, 1.0);
  egk_kernel k0 = test_kernel(ensemble, 0);
  (void)k0;
  double values[5] = {1, 1, 1, 1, 1};
  CHECK_OK(egk_ensemble_set_values(ensemble, values, 5, 0));
  egk_render_options options;
  egk_render_options_default_v2(&options);
  options.mode = EGK_RENDER_COMPOSITE;
  options.width = options.height = 300;
  options.extent = 6.0;
  options.use_target = 1;
  options.azimuth = 40, options.elevation = 25;
  options.sheets = 600;
  options.transfer = "step:0.5";
  options.shading = 0;
  egk_image image = NULL;
  CHECK_OK(egk_render(ensemble, &options, &image));
  egk_image_info info;
  info.struct_size = sizeof info;
  CHECK_OK(egk_image_get_info(image, &info));
  unsigned char* rgba = malloc(4 * 300 * 300);
  CHECK_OK(egk_image_copy_rgba8(image, rgba, 0));
  size_t opaque = 0;
  for (size_t v = 0; v < 300 * 300; ++v) opaque += rgba[4 * v + 3] >= 128;
  const double area = opaque * info.pixel_size * info.pixel_size;
  double covariance[9] = {0}, screen[2][2] = {{0, 0}, {0, 0}}; /* Q^-1 = R diag(a^2) R^T */
  for (int p = 0; p < 3; ++p)
    for (int q = 0; q < 3; ++q)
      for (int a = 0; a < 3; ++a) covariance[3 * p + q] += r[3 * p + a] * r[3 * q + a] * axes[a] * axes[a];
  for (int u = 0; u < 2; ++u)
    for (int v = 0; v < 2; ++v)
      for (int p = 0; p < 3; ++p)
        for (int q = 0; q < 3; ++q)
          screen[u][v] += info.view[3 * u + p] * covariance[3 * p + q] * info.view[3 * v + q];
  const double level = log(2.0) / log(4.0);
  const double analytic = M_PI * level * sqrt(screen[0][0] * screen[1][1] - screen[0][1] * screen[0][1]);
  print_message("silhouette area %.5f, analytic %.5f\n", area, analytic);
  assert_true(fabs(area - analytic) <= 0.02 * analytic);
  free(rgba);
  egk_image_release(image);
  egk_ensemble_release(ensemble);
}

/* Transfer-function files: a good one renders, a malformed one and a missing one are clear errors. */
static void test_transfer_files(void** state) {
  (void)state;
  const char* tmp = test_tmp_dir();
  char good[1024], bad[1024];
  snprintf(good, sizeof good, "%s/tf_good.txt", tmp);
  snprintf(bad, sizeof bad, "%s/tf_bad.txt", tmp);
  FILE* f = fopen(good, "w");
  fprintf(f, "# value r g b a\nopacity_length 0.5\n1.0 1 1 1 0.9\n0.0 0 0 0 0   # unsorted is fine\n");
  fclose(f);
  f = fopen(bad, "w");
  fprintf(f, "0.0 0 0 0 0\n0.5 1 1 2 0.5\n");
  fclose(f);
  const double axes[3] = {1, 0.8, 0.6}, identity[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  egk_ensemble ensemble = single_kernel(axes, identity, 1.0);
  double values[5] = {1, 1, 1, 1, 1};
  CHECK_OK(egk_ensemble_set_values(ensemble, values, 5, 0));
  egk_render_options options;
  egk_render_options_default_v2(&options);
  options.mode = EGK_RENDER_COMPOSITE;
  options.width = options.height = 64;
  options.extent = 5.0;
  options.use_target = 1;
  options.sheets = 32;
  options.transfer = good;
  egk_image image = NULL;
  CHECK_OK(egk_render(ensemble, &options, &image));
  unsigned char rgba[64 * 64 * 4];
  CHECK_OK(egk_image_copy_rgba8(image, rgba, 0));
  const unsigned char* centre = rgba + 4 * (32 * 64 + 32);
  assert_true(centre[3] > 100 && centre[0] > 50); /* opaque and bright where g ~ 1 */
  assert_int_equal(rgba[3], 0);                   /* transparent in the corner */
  egk_image_release(image);
  image = NULL;
  options.transfer = bad;
  assert_int_equal(egk_render(ensemble, &options, &image), EGK_ERROR_FORMAT);
  assert_non_null(strstr(egk_last_error_message(), "line 2"));
  options.transfer = "/nonexistent/tf.txt";
  assert_int_equal(egk_render(ensemble, &options, &image), EGK_ERROR_IO);
  options.transfer = "step:abc";
  assert_int_equal(egk_render(ensemble, &options, &image), EGK_ERROR_INVALID_ARGUMENT);
  assert_null(image);
  egk_ensemble_release(ensemble);
}

static void test_render_bad_calls(void** state) {
  (void)state;
  const double axes[3] = {1, 1, 1}, identity[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  egk_ensemble ensemble = single_kernel(axes, identity, 1.0);
  egk_render_options options;
  egk_render_options_default_v2(&options);
  egk_image image = NULL;
  options.width = 0;
  assert_int_equal(egk_render(ensemble, &options, &image), EGK_ERROR_INVALID_ARGUMENT);
  egk_render_options_default_v2(&options);
  options.zoom = -1;
  assert_int_equal(egk_render(ensemble, &options, &image), EGK_ERROR_INVALID_ARGUMENT);
  options.struct_size = 8;
  assert_int_equal(egk_render(ensemble, &options, &image), EGK_ERROR_STRUCT_SIZE);
  egk_render_options_default_v2(&options);
  options.clip = 2;
  assert_int_equal(egk_render(ensemble, &options, &image), EGK_ERROR_INVALID_ARGUMENT);
  assert_null(image);
  assert_int_equal(egk_render(NULL, NULL, &image), EGK_ERROR_NULL_POINTER);
  assert_null(image);
  CHECK_OK(egk_render(ensemble, NULL, &image));
  double small[4];
  assert_int_equal(egk_image_copy_channel(image, EGK_IMAGE_VALUE, small, 4), EGK_ERROR_INVALID_ARGUMENT);
  egk_image_release(image);
  egk_ensemble_release(ensemble);
}

/* The X-ray clipped to the mesh (the default) against the whole-ray X-ray: never more weight in a pixel,
 * less in all (random points: the kernels reach beyond the points' hull); a 0.2 struct (no clip field)
 * gets the default. */
static void test_xray_clip(void** state) {
  (void)state;
  const size_t count = 300;
  double xyz[900];
  unsigned long long seed = 21;
  for (size_t i = 0; i < 3 * count; ++i) xyz[i] = test_random(&seed);
  egk_context context = NULL;
  CHECK_OK(egk_context_create(&context));
  CHECK_OK(egk_context_set_points(context, xyz, xyz + 1, xyz + 2, count, 24, EGK_ARRAY_BORROW));
  egk_fit_options fit;
  egk_fit_options_default_v2(&fit);
  egk_ensemble ensemble = NULL;
  CHECK_OK(egk_fit(context, &fit, &ensemble));
  egk_context_release(context);
  egk_render_options options;
  egk_render_options_default_v2(&options);
  assert_int_equal(options.clip, 1);
  options.width = 96, options.height = 80;
  const size_t n = 96 * 80;
  double* clipped = malloc(sizeof(double) * n);
  double* whole = malloc(sizeof(double) * n);
  double* older = malloc(sizeof(double) * n);
  egk_image image = NULL;
  CHECK_OK(egk_render(ensemble, &options, &image));
  CHECK_OK(egk_image_copy_channel(image, EGK_IMAGE_WEIGHT, clipped, n));
  egk_image_info info;
  info.struct_size = sizeof info;
  CHECK_OK(egk_image_get_info(image, &info));
  assert_int_equal(info.clipped, 1);
  /* An info struct from before `clipped` is filled up to seconds, not beyond. */
  unsigned char older_info[sizeof(egk_image_info) + 8];
  memset(older_info, 0xA5, sizeof older_info);
  ((egk_image_info*)older_info)->struct_size = offsetof(egk_image_info, clipped);
  CHECK_OK(egk_image_get_info(image, (egk_image_info*)older_info));
  assert_int_equal(((egk_image_info*)older_info)->width, 96);
  for (size_t b = offsetof(egk_image_info, clipped); b < sizeof older_info; ++b)
    assert_int_equal(older_info[b], 0xA5);
  egk_image_release(image);
  options.struct_size = offsetof(egk_render_options, clip);
  CHECK_OK(egk_render(ensemble, &options, &image));
  CHECK_OK(egk_image_copy_channel(image, EGK_IMAGE_WEIGHT, older, n));
  egk_image_release(image);
  options.struct_size = sizeof options;
  options.clip = 0;
  CHECK_OK(egk_render(ensemble, &options, &image));
  CHECK_OK(egk_image_copy_channel(image, EGK_IMAGE_WEIGHT, whole, n));
  CHECK_OK(egk_image_get_info(image, &info));
  assert_int_equal(info.clipped, 0);
  egk_image_release(image);
  double sum_clipped = 0.0, sum_whole = 0.0;
  size_t equal = 0;
  for (size_t i = 0; i < n; ++i) {
    assert_true(clipped[i] <= whole[i] * (1.0 + 1e-12) + 1e-300);
    assert_true(older[i] == clipped[i]);
    sum_clipped += clipped[i], sum_whole += whole[i];
    equal += fabs(clipped[i] - whole[i]) <= 1e-9 * whole[i];
  }
  print_message("clipped weight %.4g of the whole-ray weight's %.4g; %zu of %zu pixels equal\n", sum_clipped,
                sum_whole, equal, n);
  assert_true(sum_clipped < 0.95 * sum_whole && sum_clipped > 0.3 * sum_whole);
  /* A constant field: clipped, its normalised channel is that constant wherever the kernels reach (the
   * value is normalised in depth, whatever the weights sum to); whole rays, it is too (value / weight). */
  double* constant = malloc(sizeof(double) * count);
  for (size_t i = 0; i < count; ++i) constant[i] = 1.5;
  CHECK_OK(egk_ensemble_set_values(ensemble, constant, count, 0));
  for (int clip = 1; clip >= 0; --clip) {
    options.clip = clip;
    CHECK_OK(egk_render(ensemble, &options, &image));
    CHECK_OK(egk_image_copy_channel(image, EGK_IMAGE_WEIGHT, whole, n));
    CHECK_OK(egk_image_copy_channel(image, EGK_IMAGE_NORMALISED, older, n));
    egk_image_release(image);
    double peak = 0.0, worst = 0.0;
    size_t reached = 0;
    for (size_t i = 0; i < n; ++i) peak = whole[i] > peak ? whole[i] : peak;
    for (size_t i = 0; i < n; ++i)
      if (whole[i] > 1e-9 * peak) worst = fmax(worst, fabs(older[i] - 1.5)), ++reached;
    print_message("constant 1.5, clip %d: %zu pixels, normalised channel off by at most %.3g\n", clip,
                  reached, worst);
    assert_true(reached > n / 4);
    assert_true(worst < 1e-9);
  }
  free(constant);
  free(clipped), free(whole), free(older);
  egk_ensemble_release(ensemble);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_xray_clip),          cmocka_unit_test(test_xray_single_kernel),
      cmocka_unit_test(test_sheets_sum_to_xray), cmocka_unit_test(test_composite_silhouette),
      cmocka_unit_test(test_transfer_files),     cmocka_unit_test(test_render_bad_calls)};
  return cmocka_run_group_tests(tests, NULL, NULL);
}
