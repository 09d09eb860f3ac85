/* Helpers shared by the C tests (header-only). */
#ifndef EGK_TEST_UTIL_H
#define EGK_TEST_UTIL_H
#include <egk/egk.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define CHECK_OK(call)                                                                             \
  do {                                                                                             \
    egk_status check_status_ = (call);                                                             \
    if (check_status_ != EGK_OK)                                                                   \
      fail_msg("%s -> %s: %s", #call, egk_status_string(check_status_), egk_last_error_message()); \
  } while (0)

/* Deterministic uniform numbers in [0, 1) (xorshift64*), independent of libc. */
static inline double test_random(unsigned long long* state) {
  *state ^= *state >> 12;
  *state ^= *state << 25;
  *state ^= *state >> 27;
  return (double)((*state * 2685821657736338717ULL) >> 11) * (1.0 / 9007199254740992.0);
}

/* A CSV "x,y,z,value" of count uniform points in the unit cube (test_random from seed), value = x + y. */
static inline void test_write_random_csv(const char* path, int count, unsigned long long seed) {
  FILE* f = fopen(path, "w");
  if (!f) return;
  fprintf(f, "x,y,z,value\n");
  for (int i = 0; i < count; ++i) {
    const double x = test_random(&seed), y = test_random(&seed), z = test_random(&seed);
    fprintf(f, "%.17g,%.17g,%.17g,%.17g\n", x, y, z, x + y);
  }
  fclose(f);
}

/* Rotation matrix (row-major) from a unit quaternion. */
static inline void test_rotation(double w, double x, double y, double z, double r[9]) {
  const double n = sqrt(w * w + x * x + y * y + z * z);
  w /= n, x /= n, y /= n, z /= n;
  r[0] = 1 - 2 * (y * y + z * z), r[1] = 2 * (x * y - w * z), r[2] = 2 * (x * z + w * y);
  r[3] = 2 * (x * y + w * z), r[4] = 1 - 2 * (x * x + z * z), r[5] = 2 * (y * z - w * x);
  r[6] = 2 * (x * z - w * y), r[7] = 2 * (y * z + w * x), r[8] = 1 - 2 * (x * x + y * y);
}

char* mkdtemp(char* path_template); /* POSIX 2008; declared here whatever feature macros a test sets */

/* The folder a test writes into: EGK_TEST_TMP (ctest sets one per test), else a new folder made once
 * under /tmp. Never the working directory. */
static inline const char* test_tmp_dir(void) {
  static char folder[512];
  if (folder[0] == '\0') {
    const char* given = getenv("EGK_TEST_TMP");
    if (given && given[0]) {
      snprintf(folder, sizeof folder, "%s", given);
    } else {
      snprintf(folder, sizeof folder, "/tmp/egk_test_XXXXXX");
      if (!mkdtemp(folder)) {
        fprintf(stderr, "cannot make a temporary folder under /tmp\n");
        exit(1);
      }
    }
  }
  return folder;
}

static inline egk_kernel test_kernel(egk_ensemble ensemble, size_t i) {
  egk_kernel k;
  k.struct_size = sizeof k;
  CHECK_OK(egk_ensemble_get_kernel(ensemble, i, &k));
  return k;
}

static inline egk_fit_stats test_stats(egk_ensemble ensemble) {
  egk_fit_stats s;
  s.struct_size = sizeof s;
  CHECK_OK(egk_ensemble_get_stats(ensemble, &s));
  return s;
}

/* Set by the memcheck_ twins of the tests (tests/CMakeLists.txt): valgrind runs ~40x slower, so tests
 * whose size is a parameter use a smaller size there; the full size runs natively and under ASan. */
static inline int test_under_valgrind(void) {
  return getenv("EGK_UNDER_VALGRIND") != NULL;
}

#endif
