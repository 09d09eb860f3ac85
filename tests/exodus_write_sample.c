/* Writes Exodus II test files with the Exodus library's own writer, and beside them what egk should read:
 *   exodus_write_sample hex OUT   a 3 x 2 x 2 block of unit hexahedra (HEX8; 36 nodes, 12 elements) with
 *                                 nodal variables temp and speed and the element variable stress at 2 time
 *                                 steps (t = 0.5, 1.5). Beside it: OUT.counts (points, tetrahedra) and
 *                                 OUT.temp0.csv, OUT.temp1.csv, OUT.speed1.csv, OUT.stress1.csv (averaged
 *                                 to the nodes: every element has the same volume, so the plain mean of a
 *                                 node's elements), OUT.centers1.csv (element centres with stress), as
 *                                 x,y,z,value rows.
 *   exodus_write_sample flat OUT  a 2-D file (4 nodes, one QUAD4). */
#include <exodusII.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define CHECK(call)                                               \
  do {                                                            \
    if ((call) < 0) {                                             \
      fprintf(stderr, "exodus_write_sample: %s failed\n", #call); \
      exit(1);                                                    \
    }                                                             \
  } while (0)

enum {
  NI = 4,
  NJ = 3,
  NK = 3,
  NODES = NI * NJ * NK,
  CI = NI - 1,
  CJ = NJ - 1,
  CK = NK - 1,
  ELEMENTS = CI * CJ * CK
};

static double temp_at(double x, double y, double z, int step) {
  return 10.0 * step + x + 2.0 * y - z;
}
static double speed_at(double x, double y, double z, int step) {
  return 0.5 * step - x * y + 3.0 * z;
}
static double stress_of(int element, int step) {
  return 100.0 * step + element * element - 3.0 * element;
}

static int create(const char* out) {
  int cpu_word = 8, io_word = 8;
  const int exo = ex_create(out, EX_CLOBBER, &cpu_word, &io_word);
  if (exo < 0) fprintf(stderr, "exodus_write_sample: cannot create %s\n", out), exit(1);
  return exo;
}

static FILE* open_beside(const char* out, const char* suffix) {
  char path[1024];
  snprintf(path, sizeof path, "%s%s", out, suffix);
  FILE* file = fopen(path, "w");
  if (!file) perror(path), exit(1);
  fprintf(file, "x,y,z,value\n");
  return file;
}

static void write_hex(const char* out) {
  double x[NODES], y[NODES], z[NODES];
  for (int k = 0, p = 0; k < NK; ++k)
    for (int j = 0; j < NJ; ++j)
      for (int i = 0; i < NI; ++i, ++p) x[p] = i, y[p] = j, z[p] = k;
  /* Exodus HEX8: the bottom face counter-clockwise, then the top face */
  int connectivity[8 * ELEMENTS];
  int* c = connectivity;
  for (int k = 0; k < CK; ++k)
    for (int j = 0; j < CJ; ++j)
      for (int i = 0; i < CI; ++i) {
        const int n0 = 1 + i + NI * (j + NJ * k);
        const int bottom[4] = {n0, n0 + 1, n0 + 1 + NI, n0 + NI};
        for (int v = 0; v < 4; ++v) *c++ = bottom[v];
        for (int v = 0; v < 4; ++v) *c++ = bottom[v] + NI * NJ;
      }
  const int exo = create(out);
  CHECK(ex_put_init(exo, "egk hexahedra", 3, NODES, ELEMENTS, 1, 0, 0));
  CHECK(ex_put_coord(exo, x, y, z));
  CHECK(ex_put_block(exo, EX_ELEM_BLOCK, 10, "HEX8", ELEMENTS, 8, 0, 0, 0));
  CHECK(ex_put_conn(exo, EX_ELEM_BLOCK, 10, connectivity, NULL, NULL));
  CHECK(ex_put_variable_param(exo, EX_NODAL, 2));
  char* nodal[2] = {"temp", "speed"};
  CHECK(ex_put_variable_names(exo, EX_NODAL, 2, nodal));
  CHECK(ex_put_variable_param(exo, EX_ELEM_BLOCK, 1));
  char* element[1] = {"stress"};
  CHECK(ex_put_variable_names(exo, EX_ELEM_BLOCK, 1, element));
  for (int step = 0; step < 2; ++step) {
    const double time = step + 0.5;
    CHECK(ex_put_time(exo, step + 1, &time));
    double temp[NODES], speed[NODES], stress[ELEMENTS];
    for (int p = 0; p < NODES; ++p)
      temp[p] = temp_at(x[p], y[p], z[p], step), speed[p] = speed_at(x[p], y[p], z[p], step);
    for (int e = 0; e < ELEMENTS; ++e) stress[e] = stress_of(e, step);
    CHECK(ex_put_var(exo, step + 1, EX_NODAL, 1, 1, NODES, temp));
    CHECK(ex_put_var(exo, step + 1, EX_NODAL, 2, 1, NODES, speed));
    CHECK(ex_put_var(exo, step + 1, EX_ELEM_BLOCK, 1, 10, ELEMENTS, stress));
  }
  CHECK(ex_close(exo));

  char counts_path[1024];
  snprintf(counts_path, sizeof counts_path, "%s.counts", out);
  FILE* counts = fopen(counts_path, "w");
  if (!counts) perror(counts_path), exit(1);
  fprintf(counts, "points %d\ntetrahedra %d\n", NODES, 5 * ELEMENTS);
  fclose(counts);
  FILE* temp0 = open_beside(out, ".temp0.csv");
  FILE* temp1 = open_beside(out, ".temp1.csv");
  FILE* speed1 = open_beside(out, ".speed1.csv");
  FILE* stress1 = open_beside(out, ".stress1.csv");
  for (int p = 0; p < NODES; ++p) {
    fprintf(temp0, "%.17g,%.17g,%.17g,%.17g\n", x[p], y[p], z[p], temp_at(x[p], y[p], z[p], 0));
    fprintf(temp1, "%.17g,%.17g,%.17g,%.17g\n", x[p], y[p], z[p], temp_at(x[p], y[p], z[p], 1));
    fprintf(speed1, "%.17g,%.17g,%.17g,%.17g\n", x[p], y[p], z[p], speed_at(x[p], y[p], z[p], 1));
    double sum = 0;
    int count = 0;
    for (int e = 0; e < ELEMENTS; ++e)
      for (int v = 0; v < 8; ++v)
        if (connectivity[8 * e + v] == p + 1) sum += stress_of(e, 1), ++count;
    fprintf(stress1, "%.17g,%.17g,%.17g,%.17g\n", x[p], y[p], z[p], sum / count);
  }
  FILE* centers = open_beside(out, ".centers1.csv");
  for (int e = 0; e < ELEMENTS; ++e) {
    double sum[3] = {0, 0, 0};
    for (int v = 0; v < 8; ++v) {
      const int p = connectivity[8 * e + v] - 1;
      sum[0] += x[p], sum[1] += y[p], sum[2] += z[p];
    }
    fprintf(centers, "%.17g,%.17g,%.17g,%.17g\n", sum[0] / 8, sum[1] / 8, sum[2] / 8, stress_of(e, 1));
  }
  fclose(temp0), fclose(temp1), fclose(speed1), fclose(stress1), fclose(centers);
}

static void write_flat(const char* out) {
  const double x[4] = {0, 1, 1, 0}, y[4] = {0, 0, 1, 1};
  const int connectivity[4] = {1, 2, 3, 4};
  const int exo = create(out);
  CHECK(ex_put_init(exo, "egk flat", 2, 4, 1, 1, 0, 0));
  CHECK(ex_put_coord(exo, x, y, NULL));
  CHECK(ex_put_block(exo, EX_ELEM_BLOCK, 1, "QUAD4", 1, 4, 0, 0, 0));
  CHECK(ex_put_conn(exo, EX_ELEM_BLOCK, 1, connectivity, NULL, NULL));
  CHECK(ex_close(exo));
}

int main(int argc, char** argv) {
  if (argc == 3 && strcmp(argv[1], "hex") == 0) return write_hex(argv[2]), 0;
  if (argc == 3 && strcmp(argv[1], "flat") == 0) return write_flat(argv[2]), 0;
  fprintf(stderr, "usage: exodus_write_sample hex OUT | flat OUT\n");
  return 2;
}
