/* The egk program: `egk fit` on both datasets and both topologies with --json and a CSV output,
 * `egk demo`, `egk plugins`, the export flags (--format per -o, thinning), and its usage errors. Dataset runs
 * exit 77 (skipped, printed) where
 * ../shared/data is absent; the demo and error checks always run. */
#define _XOPEN_SOURCE 700 /* mkdtemp, popen */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <cmocka.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

static const char* cli;
static char tmp[1024];
static char data_dir[1024];

/* Runs a shell command, captures stdout into out, returns the exit code. */
static int run(const char* command, char* out, size_t size) {
  FILE* pipe = popen(command, "r");
  assert_non_null(pipe);
  size_t used = 0;
  size_t got;
  while (used + 1 < size && (got = fread(out + used, 1, size - 1 - used, pipe)) > 0) used += got;
  out[used] = '\0';
  const int status = pclose(pipe);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

static size_t count_lines(const char* path, char* first_line, size_t size) {
  FILE* f = fopen(path, "r");
  if (!f) return 0;
  size_t lines = 0;
  char buffer[8192];
  while (fgets(buffer, sizeof buffer, f)) {
    if (lines == 0) snprintf(first_line, size, "%s", buffer);
    ++lines;
  }
  fclose(f);
  return lines;
}

static const char* const kHeader =
    "id,x,y,z,value,a,b,c,r00,r01,r02,r10,r11,r12,r20,r21,r22,energy,flags,amplitude,coefficient,gx,gy,gz\n";

static void check_json_keys(const char* json) {
  static const char* const keys[] = {"\"points\"", "\"unique_points\"", "\"tetrahedra\"", "\"topology\"",
                                     "\"method\"", "\"threads\"",       "\"seconds\"",    "\"triangulate\"",
                                     "\"guides\"", "\"fit\"",           "\"total\"",      "\"energy\"",
                                     "\"mean\"",   "\"median\"",        "\"fallbacks\"",  "\"bounded\""};
  for (size_t k = 0; k < sizeof keys / sizeof *keys; ++k)
    if (!strstr(json, keys[k])) fail_msg("JSON lacks %s: %s", keys[k], json);
  assert_true(json[0] == '{' && strchr(json, '}') != NULL);
}

static void fit_dataset(const char* xyz, const char* q, const char* topology, const char* points,
                        const char* tets) {
  char command[4096], out[8192], csv[1200], header[512];
  snprintf(csv, sizeof csv, "%s/cli_%s.csv", tmp, topology);
  snprintf(command, sizeof command, "'%s' fit '%s/%s' --q '%s/%s' --topology %s -o '%s' --json", cli,
           data_dir, xyz, data_dir, q, topology, csv);
  assert_int_equal(run(command, out, sizeof out), 0);
  check_json_keys(out);
  char expect[128];
  snprintf(expect, sizeof expect, "\"points\": %s,", points);
  assert_non_null(strstr(out, expect));
  snprintf(expect, sizeof expect, "\"topology\": \"%s\"", topology);
  assert_non_null(strstr(out, expect));
  if (tets) {
    snprintf(expect, sizeof expect, "\"tetrahedra\": %s,", tets);
    assert_non_null(strstr(out, expect));
  }
  assert_int_equal(count_lines(csv, header, sizeof header), (size_t)atoi(points) + 1);
  assert_string_equal(header, kHeader);
}

static int have_data(void) {
  char probe[1100];
  snprintf(probe, sizeof probe, "%s/bluntfinxyz.bin", data_dir);
  return access(probe, R_OK) == 0;
}

static void test_fit_blunt_fin(void** state) {
  (void)state;
  if (!have_data()) skip();
  fit_dataset("bluntfinxyz.bin", "bluntfinq.bin", "cells", "40960", "187395");
  fit_dataset("bluntfinxyz.bin", "bluntfinq.bin", "delaunay", "40960", NULL);
}

static void test_fit_combustion(void** state) {
  (void)state;
  if (!have_data()) skip();
  fit_dataset("combxyz.bin", "combq.bin", "cells", "47025", "215040");
  fit_dataset("combxyz.bin", "combq.bin", "delaunay", "47025", NULL);
}

static void test_demo_and_plugins(void** state) {
  (void)state;
  char command[2048], out[8192], csv[1200], header[512];
  snprintf(csv, sizeof csv, "%s/cli_demo.csv", tmp);
  snprintf(command, sizeof command, "'%s' demo -o '%s' --json", cli, csv);
  assert_int_equal(run(command, out, sizeof out), 0);
  check_json_keys(out);
  assert_non_null(strstr(out, "\"points\": 40960,"));
  assert_int_equal(count_lines(csv, header, sizeof header), 40961);
  assert_string_equal(header, kHeader);
  snprintf(command, sizeof command, "'%s' plugins", cli);
  assert_int_equal(run(command, out, sizeof out), 0);
  assert_non_null(strstr(out, "plot3d"));
  assert_non_null(strstr(out, "csv"));
}

static void test_usage_errors(void** state) {
  (void)state;
  char command[2048], out[4096];
  const char* bad[] = {"fit", "fit x.csv --method newton -o k.csv", "fit x.csv --threads -1 -o k.csv",
                       "frobnicate", "fit --q"};
  for (size_t k = 0; k < sizeof bad / sizeof *bad; ++k) {
    snprintf(command, sizeof command, "'%s' %s 2>/dev/null", cli, bad[k]);
    assert_int_equal(run(command, out, sizeof out), 2);
  }
  snprintf(command, sizeof command, "'%s' fit '%s/does-not-exist.csv' -o '%s/x.csv' 2>&1", cli, tmp, tmp);
  assert_int_equal(run(command, out, sizeof out), 1);
  assert_non_null(strstr(out, "cannot open"));
}

/* A small CSV of points on a jittered 7 x 7 x 7 lattice with value = index / 343. */
static void write_small_csv(const char* path) {
  FILE* f = fopen(path, "w");
  assert_non_null(f);
  fprintf(f, "x,y,z,value\n");
  for (int i = 0; i < 343; ++i)
    fprintf(f, "%.17g,%.17g,%.17g,%.17g\n", i % 7 + 0.1 * ((i * 7919) % 13) / 13.0, (i / 7) % 7 + 0.0,
            i / 49 + 0.05 * ((i * 104729) % 11) / 11.0, i / 343.0);
  fclose(f);
}

static size_t header_count(const char* path, const char* prefix) {
  FILE* f = fopen(path, "r");
  if (!f) return 0;
  char line[512];
  size_t n = 0;
  const size_t len = strlen(prefix);
  while (fgets(line, sizeof line, f))
    if (strncmp(line, prefix, len) == 0) {
      n = (size_t)strtoull(line + len, NULL, 10);
      break;
    }
  fclose(f);
  return n;
}

/* --format names the next -o only; export flags reach every exporter; csv is never thinned. */
static void test_export_flags(void** state) {
  (void)state;
  char command[4096], out[8192], input[1100], header[512];
  snprintf(input, sizeof input, "%s/cli_small.csv", tmp);
  write_small_csv(input);
  /* Brute force: every 2nd of 343 kernels (0, 2, ..., 342) with value = i/343 in [0, 0.5]: i <= 171. */
  size_t expected = 0;
  for (int i = 0; i < 343; i += 2) expected += i / 343.0 <= 0.5;
  snprintf(command, sizeof command,
           "cd '%s' && '%s' fit '%s' --every 2 --value-range 0:0.5 --format csv -o cli_k.txt "
           "--format ply -o cli_k.dat -o cli_k.vtk --json",
           tmp, cli, input);
  assert_int_equal(run(command, out, sizeof out), 0);
  char path[1200];
  snprintf(path, sizeof path, "%s/cli_k.txt", tmp);
  assert_int_equal(count_lines(path, header, sizeof header), 344);
  assert_string_equal(header, kHeader);
  snprintf(path, sizeof path, "%s/cli_k.dat", tmp);
  assert_int_equal(header_count(path, "element vertex "), expected);
  snprintf(path, sizeof path, "%s/cli_k.vtk", tmp);
  assert_int_equal(header_count(path, "POINTS "), expected);
  /* eval -o: the ensemble as evaluated */
  snprintf(command, sizeof command, "cd '%s' && '%s' eval '%s' --grid 8 -o cli_eval.csv", tmp, cli, input);
  assert_int_equal(run(command, out, sizeof out), 0);
  assert_non_null(strstr(out, "wrote cli_eval.csv"));
  snprintf(path, sizeof path, "%s/cli_eval.csv", tmp);
  assert_int_equal(count_lines(path, header, sizeof header), 344);
  /* usage errors (exit 2) and a refused exporter name (exit 1, nothing written) */
  const char* bad[] = {"--format csv",
                       "--format csv --format ply -o a.x",
                       "--sphere 1x8 -o a.glb",
                       "--value-range 2:1 -o a.ply",
                       "--region 0,0:1,1 -o a.ply",
                       "--iso 0 -o a.glb",
                       "--every 0 -o a.ply"};
  for (size_t k = 0; k < sizeof bad / sizeof *bad; ++k) {
    snprintf(command, sizeof command, "cd '%s' && '%s' fit '%s' %s 2>/dev/null", tmp, cli, input, bad[k]);
    if (run(command, out, sizeof out) != 2) fail_msg("not a usage error: %s", bad[k]);
  }
  snprintf(command, sizeof command,
           "cd '%s' && rm -f cli_none.glb && '%s' fit '%s' --format nope -o cli_none.glb 2>&1", tmp, cli,
           input);
  assert_int_equal(run(command, out, sizeof out), 1);
  assert_non_null(strstr(out, "no exporter named 'nope'"));
  snprintf(path, sizeof path, "%s/cli_none.glb", tmp);
  assert_int_equal(access(path, F_OK), -1);
}

/* The JSON number after "key": in out (-1 if absent). */
static long json_count(const char* out, const char* key) {
  const char* at = strstr(out, key);
  long value = -1;
  return at && sscanf(at + strlen(key), ": %ld", &value) == 1 ? value : -1;
}

/* Compact kernels act on a point cloud by default; --no-compact and --faithful give the paper's guides,
 * whose hull kernels run past 3 d8. */
static void test_compact_flags(void** state) {
  (void)state;
  char path[1200], command[4096], out[8192];
  snprintf(path, sizeof path, "%s/cli_cloud.csv", tmp);
  FILE* f = fopen(path, "w");
  assert_non_null(f);
  fprintf(f, "x,y,z,value\n");
  unsigned long long state_bits = 5;
  for (int i = 0; i < 1000; ++i) {
    double p[3];
    for (int a = 0; a < 3; ++a) { /* xorshift64*, uniform in [0, 1) */
      state_bits ^= state_bits >> 12, state_bits ^= state_bits << 25, state_bits ^= state_bits >> 27;
      p[a] = (double)((state_bits * 2685821657736338717ULL) >> 11) / 9007199254740992.0;
    }
    fprintf(f, "%.17g,%.17g,%.17g,%.17g\n", p[0], p[1], p[2], p[0] + p[1] * p[2]);
  }
  fclose(f);
  const char* const variants[3] = {"", "--no-compact", "--faithful --method pca"};
  long oversized[3], flattened[3];
  for (int v = 0; v < 3; ++v) {
    snprintf(command, sizeof command, "'%s' fit '%s' %s --json", cli, path, variants[v]);
    assert_int_equal(run(command, out, sizeof out), 0);
    oversized[v] = json_count(out, "\"oversized\"");
    flattened[v] = json_count(out, "\"flattened\"");
    print_message("egk fit %s: oversized %ld, flattened %ld\n", variants[v][0] ? variants[v] : "(default)",
                  oversized[v], flattened[v]);
  }
  assert_int_equal(oversized[0], 0);
  assert_true(flattened[0] > 0);
  for (int v = 1; v < 3; ++v) {
    assert_true(oversized[v] > 0);
    assert_int_equal(flattened[v], 0);
  }
}

int main(void) {
  cli = getenv("EGK_CLI");
  if (!cli) {
    printf("EGK_CLI is not set (run through ctest)\n");
    return 1;
  }
  const char* base = getenv("EGK_TEST_TMP"); /* else a new folder under /tmp, never the working directory */
  snprintf(tmp, sizeof tmp, "%s", base && base[0] ? base : "/tmp/egk_test_cli_XXXXXX");
  if (!(base && base[0])) assert_non_null(mkdtemp(tmp));
  const char* dir = getenv("EGK_DATA_DIR");
  snprintf(data_dir, sizeof data_dir, "%s", dir ? dir : "../shared/data");
  if (!have_data())
    printf("NOTE: the paper's datasets are not at %s: the dataset runs are skipped\n", data_dir);
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_demo_and_plugins), cmocka_unit_test(test_usage_errors),
      cmocka_unit_test(test_export_flags),     cmocka_unit_test(test_fit_blunt_fin),
      cmocka_unit_test(test_fit_combustion),   cmocka_unit_test(test_compact_flags),
  };
  const int failures = cmocka_run_group_tests(tests, NULL, NULL);
  if (failures == 0 && !have_data()) return 77; /* ctest reports the skip */
  return failures;
}
