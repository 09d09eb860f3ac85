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
                       "--gltf-splats --gltf-instancing -o a.glb",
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

/* Width and height of a PNG file (its IHDR chunk); 0 if unreadable. */
static void png_size(const char* path, unsigned* width, unsigned* height) {
  unsigned char b[24] = {0};
  FILE* f = fopen(path, "rb");
  *width = *height = 0;
  if (!f) return;
  if (fread(b, 1, sizeof b, f) == sizeof b && memcmp(b + 12, "IHDR", 4) == 0) {
    *width = (unsigned)b[16] << 24 | (unsigned)b[17] << 16 | (unsigned)b[18] << 8 | b[19];
    *height = (unsigned)b[20] << 24 | (unsigned)b[21] << 16 | (unsigned)b[22] << 8 | b[23];
  }
  fclose(f);
}

/* A 4 x 3 x 3 PLOT3D grid file (whole, single grid, float, little endian) and no q file. */
static void write_small_plot3d(const char* path) {
  FILE* f = fopen(path, "wb");
  assert_non_null(f);
  const int dims[3] = {4, 3, 3};
  fwrite(dims, sizeof(int), 3, f);
  for (int axis = 0; axis < 3; ++axis)
    for (int k = 0; k < 3; ++k)
      for (int j = 0; j < 3; ++j)
        for (int i = 0; i < 4; ++i) {
          const float v = (float)(axis == 0 ? i + 0.1 * j : axis == 1 ? j + 0.05 * k : k);
          fwrite(&v, sizeof v, 1, f);
        }
  fclose(f);
}

/* What a user trips over: an export flag no output takes, a flag that became the default, an empty
 * selection, a grid without values, the X-ray's size. Each is refused or said, never silent. */
static void test_no_surprises(void** state) {
  (void)state;
  char command[4096], out[8192], input[1100], path[1200];
  snprintf(input, sizeof input, "%s/cli_small.csv", tmp);
  write_small_csv(input);
  /* An export flag without an output of its formats: a usage error that names both. */
  const char* idle[][2] = {{"--every 2 -o s.csv", "--every"},
                           {"--value-range 0:1 -o s.vdb", "--value-range"},
                           {"--voxel-size 0.5 -o s.ply", "--voxel-size"},
                           {"--no-inside-only -o s.glb", "--no-inside-only"},
                           {"--sphere 6x8 -o s.vtu", "--sphere"},
                           {"--gltf-splats -o s.ply", "--gltf-splats"},
                           {"--gltf-splats --iso 0.5 -o s.glb", "--iso acts only with ellipsoid meshes"},
                           {"--inside-only -o s.vdb", "--no-inside-only turns it off"},
                           {"--refine -o s.csv", "--no-refine turns it off"},
                           {"--ghosts -o s.csv", "--no-ghosts turns them off"}};
  for (size_t k = 0; k < sizeof idle / sizeof *idle; ++k) {
    snprintf(command, sizeof command, "cd '%s' && rm -f s.* && '%s' fit '%s' %s 2>&1", tmp, cli, input,
             idle[k][0]);
    if (run(command, out, sizeof out) != 2 || !strstr(out, idle[k][1]))
      fail_msg("'%s' not refused: %s", idle[k][0], out);
  }
  snprintf(command, sizeof command, "cd '%s' && '%s' fit '%s' --every 2 --format ply -o s.bin 2>&1", tmp, cli,
           input);
  assert_int_equal(run(command, out, sizeof out), 0); /* the format named by --format counts */

  /* A selection that keeps no kernel: every kernel exporter refuses it and writes nothing. */
  snprintf(command, sizeof command,
           "cd '%s' && rm -f e.* && '%s' fit '%s' --value-range 100:200 -o e.ply -o e.vtu -o e.vtk -o e.glb "
           "-o e.csv 2>&1",
           tmp, cli, input);
  assert_int_equal(run(command, out, sizeof out), 1);
  assert_non_null(strstr(out, "4 of 5 outputs failed"));
  assert_non_null(strstr(out, "no kernels left to write"));
  const char* empty[] = {"e.ply", "e.vtu", "e.vtk", "e.glb"};
  for (size_t k = 0; k < 4; ++k) {
    snprintf(path, sizeof path, "%s/%s", tmp, empty[k]);
    if (access(path, F_OK) == 0) fail_msg("%s was written for an empty selection", empty[k]);
  }
  snprintf(path, sizeof path, "%s/e.csv", tmp); /* csv is never thinned */
  assert_int_equal(access(path, F_OK), 0);

  /* A grid without values: said on stderr and in the JSON; a file with values says so too. */
  char grid[1200];
  snprintf(grid, sizeof grid, "%s/cli_grid.xyz", tmp);
  write_small_plot3d(grid);
  snprintf(command, sizeof command, "cd '%s' && '%s' fit '%s' --json -o g.csv 2>&1", tmp, cli, grid);
  assert_int_equal(run(command, out, sizeof out), 0);
  assert_non_null(strstr(out, "gives no values"));
  assert_non_null(strstr(out, "--q QFILE"));
  assert_non_null(strstr(out, "\"has_values\": false"));
  snprintf(command, sizeof command, "cd '%s' && '%s' fit '%s' --json -o g.csv 2>&1", tmp, cli, input);
  assert_int_equal(run(command, out, sizeof out), 0);
  assert_null(strstr(out, "gives no values"));
  assert_non_null(strstr(out, "\"has_values\": true"));

  /* The X-ray's size is the size asked for; --colorbar adds the bar beside it. */
  unsigned width = 0, height = 0;
  snprintf(command, sizeof command, "cd '%s' && '%s' render '%s' --size 320x240 -o x.png", tmp, cli, input);
  assert_int_equal(run(command, out, sizeof out), 0);
  snprintf(path, sizeof path, "%s/x.png", tmp);
  png_size(path, &width, &height);
  if (width != 320 || height != 240) fail_msg("--size 320x240 wrote %u x %u", width, height);
  snprintf(command, sizeof command, "cd '%s' && '%s' render '%s' --size 320x240 --colorbar -o x.png", tmp,
           cli, input);
  assert_int_equal(run(command, out, sizeof out), 0);
  png_size(path, &width, &height);
  if (width != 440 || height != 280) fail_msg("--colorbar wrote %u x %u", width, height);
  snprintf(command, sizeof command, "cd '%s' && '%s' render '%s' --mode composite --colorbar -o x.png 2>&1",
           tmp, cli, input);
  assert_int_equal(run(command, out, sizeof out), 2); /* the bar is the X-ray's */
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
      cmocka_unit_test(test_no_surprises),
  };
  const int failures = cmocka_run_group_tests(tests, NULL, NULL);
  if (failures == 0 && !have_data()) return 77; /* ctest reports the skip */
  return failures;
}
