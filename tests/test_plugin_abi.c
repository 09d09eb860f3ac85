/* Plugin loading: EGK_PLUGIN_PATH is searched first, a plugin with the wrong ABI version is refused,
 * and the in-tree plugins beside the library are still found. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <cmocka.h>

#include "test_util.h"

static void test_abi_version_checked(void** state) {
  (void)state;
  size_t count = 0;
  CHECK_OK(egk_plugin_count(&count));
  int dummy = 0, plot3d = 0;
  for (size_t i = 0; i < count; ++i) {
    egk_plugin_info info;
    info.struct_size = sizeof info;
    CHECK_OK(egk_plugin_get_info(i, &info));
    if (strcmp(info.name, "dummy") == 0) {
      ++dummy;
      assert_non_null(strstr(info.path, "egk_plugin_dummy_good"));
    }
    plot3d += strcmp(info.name, "plot3d") == 0;
  }
  assert_int_equal(dummy, 1); /* the good one only: the bad one has the same reader name */
  assert_int_equal(plot3d, 1);
  egk_context context = NULL;
  CHECK_OK(egk_context_create(&context));
  CHECK_OK(egk_read_file(context, "anything.dummy", NULL));
  size_t points = 0;
  CHECK_OK(egk_context_get_info(context, &points, NULL, NULL));
  assert_int_equal(points, 4);
  egk_context_release(context);
}

int main(void) {
  const struct CMUnitTest tests[] = {cmocka_unit_test(test_abi_version_checked)};
  return cmocka_run_group_tests(tests, NULL, NULL);
}
