/* Plugin loading: EGK_PLUGIN_PATH is searched first, a plugin with the wrong ABI version is refused,
 * and the in-tree plugins beside the library are still found. A plugin built for ABI 2 (egk 0.2) still
 * loads; an ABI 3 plugin's kernel reader serves egk_ensemble_load; ABI 3 descriptors with a struct_size no
 * release had, or kernel readers behind a struct_size of 0, are refused and named. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <cmocka.h>

#include "test_util.h"

/* A context read from path by a dummy reader: the unit tetrahedron's 4 points. */
static egk_context dummy_points(const char* path) {
  egk_context context = NULL;
  CHECK_OK(egk_context_create(&context));
  CHECK_OK(egk_read_file(context, path, NULL));
  size_t points = 0;
  CHECK_OK(egk_context_get_info(context, &points, NULL, NULL));
  assert_int_equal(points, 4);
  return context;
}

static void test_abi_version_checked(void** state) {
  (void)state;
  size_t count = 0;
  CHECK_OK(egk_plugin_count(&count));
  int dummy = 0, plot3d = 0, old = 0, kernel_readers = 0, csv_kernels = 0;
  for (size_t i = 0; i < count; ++i) {
    egk_plugin_info info;
    info.struct_size = sizeof info;
    CHECK_OK(egk_plugin_get_info(i, &info));
    const int reader = info.kind == EGK_PLUGIN_READER;
    if (reader && strcmp(info.name, "dummy") == 0) {
      ++dummy;
      assert_non_null(strstr(info.path, "egk_plugin_dummy_good"));
    }
    if (info.kind == EGK_PLUGIN_KERNEL_READER && strcmp(info.name, "dummy") == 0) {
      ++kernel_readers;
      assert_non_null(strstr(info.path, "egk_plugin_dummy_kernels"));
    }
    csv_kernels += info.kind == EGK_PLUGIN_KERNEL_READER && strcmp(info.name, "csv") == 0;
    old += reader && strcmp(info.name, "dummy_old") == 0;
    plot3d += strcmp(info.name, "plot3d") == 0;
    assert_null(strstr(info.path, "egk_plugin_dummy_badsize"));
    assert_null(strstr(info.path, "egk_plugin_dummy_zerosize"));
  }
  assert_int_equal(dummy, 1); /* the good one only: the bad one has the same reader name */
  assert_int_equal(plot3d, 1);
  assert_int_equal(old, 1);
  assert_int_equal(kernel_readers, 1);
  assert_int_equal(csv_kernels, 1);
  egk_context_release(dummy_points("anything.dummy"));
}

/* The 0.2 plugin's reader works as it did. */
static void test_old_plugin_reads(void** state) {
  (void)state;
  egk_context_release(dummy_points("anything.dummyold"));
}

/* A kernel reader plugin, found by extension: its kernels become the ensemble. */
static void test_kernel_reader_plugin(void** state) {
  (void)state;
  egk_context context = dummy_points("anything.dummy");
  egk_ensemble ensemble = NULL;
  CHECK_OK(egk_ensemble_load(context, "anything.dummyk", NULL, NULL, &ensemble));
  size_t count = 0;
  CHECK_OK(egk_ensemble_count(ensemble, &count));
  assert_int_equal(count, 4);
  const egk_kernel k = test_kernel(ensemble, 3);
  assert_true(k.value == 3.0 && k.axes[0] == 0.5 && k.center[2] == 1.0);
  egk_ensemble_release(ensemble);
  /* the refused descriptors are named where a kernel reader is not found */
  ensemble = (egk_ensemble)(void*)&count;
  assert_int_equal(egk_ensemble_load(context, "anything.nokernels", NULL, NULL, &ensemble),
                   EGK_ERROR_NOT_FOUND);
  assert_null(ensemble);
  const char* message = egk_last_error_message();
  assert_non_null(strstr(message, "no kernel reader for the extension '.nokernels'"));
  assert_non_null(strstr(message, "known: "));
  assert_non_null(strstr(message, "egk_plugin_dummy_badsize.so: descriptor refused: struct_size is 12345"));
  assert_non_null(
      strstr(message, "egk_plugin_dummy_zerosize.so: descriptor refused: kernel readers are listed"));
  egk_context_release(context);
}

int main(void) {
  const struct CMUnitTest tests[] = {cmocka_unit_test(test_abi_version_checked),
                                     cmocka_unit_test(test_old_plugin_reads),
                                     cmocka_unit_test(test_kernel_reader_plugin)};
  return cmocka_run_group_tests(tests, NULL, NULL);
}
