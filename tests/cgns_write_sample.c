/* Writes CGNS test files with the CGNS library's own writer, and beside each (but bluntfin) what egk should
 * read from it: OUT.expected.csv (x,y,z,value of every distinct point for the field named, or of every
 * cell centre) and OUT.counts (points, tetrahedra), from what was written.
 *   cgns_write_sample bluntfin OUT XYZ Q   Blunt Fin (PLOT3D whole, 3 big-endian ints, floats) as one
 *                                          structured zone, float coordinates and a Density vertex field
 *   cgns_write_sample zones OUT            two structured zones sharing a face; vertex fields Density and
 *                                          Pressure (expected: Pressure)
 *   cgns_write_sample mixed OUT            one unstructured zone: a MIXED section (HEXA_8, PENTA_6, PYRA_5,
 *                                          TETRA_4), a HEXA_20 section, a QUAD_4 boundary section; vertex
 *                                          field Temperature, CellCenter field Heat (expected: Heat averaged;
 *                                          OUT.centers.csv: the cell centres with Heat) */
#include <cgnslib.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define CHECK(call)                                                          \
  do {                                                                       \
    if ((call) != CG_OK) {                                                   \
      fprintf(stderr, "cgns_write_sample: %s: %s\n", #call, cg_get_error()); \
      exit(1);                                                               \
    }                                                                        \
  } while (0)

static FILE* open_beside(const char* out, const char* suffix) {
  char path[1024];
  snprintf(path, sizeof path, "%s%s", out, suffix);
  FILE* file = fopen(path, "w");
  if (!file) perror(path), exit(1);
  return file;
}

static void write_counts(const char* out, long points, long tetrahedra) {
  FILE* file = open_beside(out, ".counts");
  fprintf(file, "points %ld\ntetrahedra %ld\n", points, tetrahedra);
  fclose(file);
}

static unsigned char* read_whole(const char* path, long* size) {
  FILE* file = fopen(path, "rb");
  if (!file) perror(path), exit(1);
  fseek(file, 0, SEEK_END);
  *size = ftell(file);
  fseek(file, 0, SEEK_SET);
  unsigned char* bytes = malloc((size_t)*size);
  if (!bytes || fread(bytes, 1, (size_t)*size, file) != (size_t)*size) perror(path), exit(1);
  fclose(file);
  return bytes;
}

static uint32_t big_u32(const unsigned char* p) {
  return (uint32_t)p[0] << 24 | (uint32_t)p[1] << 16 | (uint32_t)p[2] << 8 | p[3];
}

static float big_float(const unsigned char* p) {
  const uint32_t bits = big_u32(p);
  float f;
  memcpy(&f, &bits, 4);
  return f;
}

static int open_base(const char* out, int* base) {
  int fn = 0;
  CHECK(cg_open(out, CG_MODE_WRITE, &fn));
  CHECK(cg_base_write(fn, "Base", 3, 3, base));
  return fn;
}

/* Blunt Fin: xyz = 3 ints, then x, y, z blocks of floats; q = 3 ints, 4 floats, then density first. */
static void write_bluntfin(const char* out, const char* xyz_path, const char* q_path) {
  long xyz_size = 0, q_size = 0;
  unsigned char* xyz = read_whole(xyz_path, &xyz_size);
  unsigned char* q = read_whole(q_path, &q_size);
  const cgsize_t ni = big_u32(xyz), nj = big_u32(xyz + 4), nk = big_u32(xyz + 8);
  const long n = (long)ni * nj * nk;
  if (xyz_size < 12 + 12 * n || q_size < 28 + 20 * n || big_u32(q) != (uint32_t)ni)
    fprintf(stderr, "cgns_write_sample: not Blunt Fin's layout\n"), exit(1);
  float* block = malloc(sizeof(float) * (size_t)n);
  int base = 0, zone = 0, coord = 0, solution = 0, field = 0;
  const int fn = open_base(out, &base);
  cgsize_t size[9] = {ni, nj, nk, ni - 1, nj - 1, nk - 1, 0, 0, 0};
  CHECK(cg_zone_write(fn, base, "BluntFin", size, Structured, &zone));
  const char* names[3] = {"CoordinateX", "CoordinateY", "CoordinateZ"};
  for (int a = 0; a < 3; ++a) {
    for (long p = 0; p < n; ++p) block[p] = big_float(xyz + 12 + 4 * (a * n + p));
    CHECK(cg_coord_write(fn, base, zone, RealSingle, names[a], block, &coord));
  }
  CHECK(cg_sol_write(fn, base, zone, "Flow", Vertex, &solution));
  for (long p = 0; p < n; ++p) block[p] = big_float(q + 28 + 4 * p);
  CHECK(cg_field_write(fn, base, zone, solution, RealSingle, "Density", block, &field));
  CHECK(cg_close(fn));
  free(block), free(xyz), free(q);
}

/* Two 4 x 3 x 3 blocks; the second starts at the first's last i plane (x = 3), so they share 9 points. */
static double density_at(double x, double y, double z) {
  return 1.0 + x + 10.0 * y + 100.0 * z;
}
static double pressure_at(double x, double y, double z) {
  return x * x - 0.5 * y + 0.25 * z * x;
}

static void write_zones(const char* out) {
  enum { NI = 4, NJ = 3, NK = 3, N = NI * NJ * NK };
  int base = 0;
  const int fn = open_base(out, &base);
  FILE* expected = open_beside(out, ".expected.csv");
  fprintf(expected, "x,y,z,value\n");
  for (int z = 0; z < 2; ++z) {
    double x[N], y[N], w[N], density[N], pressure[N];
    for (int k = 0, p = 0; k < NK; ++k)
      for (int j = 0; j < NJ; ++j)
        for (int i = 0; i < NI; ++i, ++p) {
          x[p] = 3.0 * z + i, y[p] = 0.5 * j + 0.125 * x[p], w[p] = 0.75 * k;
          density[p] = density_at(x[p], y[p], w[p]);
          pressure[p] = pressure_at(x[p], y[p], w[p]);
          if (z == 0 || i > 0) fprintf(expected, "%.17g,%.17g,%.17g,%.17g\n", x[p], y[p], w[p], pressure[p]);
        }
    char name[16];
    snprintf(name, sizeof name, "Block%d", z + 1);
    cgsize_t size[9] = {NI, NJ, NK, NI - 1, NJ - 1, NK - 1, 0, 0, 0};
    int zone = 0, coord = 0, solution = 0, field = 0;
    CHECK(cg_zone_write(fn, base, name, size, Structured, &zone));
    CHECK(cg_coord_write(fn, base, zone, RealDouble, "CoordinateX", x, &coord));
    CHECK(cg_coord_write(fn, base, zone, RealDouble, "CoordinateY", y, &coord));
    CHECK(cg_coord_write(fn, base, zone, RealDouble, "CoordinateZ", w, &coord));
    CHECK(cg_sol_write(fn, base, zone, "Flow", Vertex, &solution));
    CHECK(cg_field_write(fn, base, zone, solution, RealDouble, "Density", density, &field));
    CHECK(cg_field_write(fn, base, zone, solution, RealDouble, "Pressure", pressure, &field));
  }
  fclose(expected);
  CHECK(cg_close(fn));
  write_counts(out, 2L * N - NJ * NK, 2L * 5 * (NI - 1) * (NJ - 1) * (NK - 1));
}

/* Disjoint cells, each moved along x: a hexahedron, a wedge, a pyramid, a tetrahedron (MIXED), then a
 * 20-node hexahedron (its 12 mid-edge nodes after its corners). */
static void write_mixed(const char* out) {
  static const double hex[8][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0},
                                   {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
  static const double wedge[6][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 0, 1}, {0, 1, 1}};
  static const double pyramid[5][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0.5, 0.5, 1}};
  static const double tetra[4][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  static const int edges[12][2] = {{0, 1}, {1, 2}, {2, 3}, {3, 0}, {4, 5}, {5, 6},
                                   {6, 7}, {7, 4}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};
  enum { N = 8 + 6 + 5 + 4 + 20, CELLS = 5 };
  double x[N], y[N], z[N], temperature[N];
  int cell_of[N];
  int p = 0;
  const double(*shapes[4])[3] = {hex, wedge, pyramid, tetra};
  const int sizes[4] = {8, 6, 5, 4};
  for (int c = 0; c < 4; ++c)
    for (int v = 0; v < sizes[c]; ++v, ++p)
      x[p] = shapes[c][v][0] + 2.0 * c, y[p] = shapes[c][v][1], z[p] = shapes[c][v][2], cell_of[p] = c;
  for (int v = 0; v < 8; ++v, ++p) x[p] = hex[v][0] + 8.0, y[p] = hex[v][1], z[p] = hex[v][2], cell_of[p] = 4;
  for (int e = 0; e < 12; ++e, ++p) {
    const int a = 23 + edges[e][0], b = 23 + edges[e][1];
    x[p] = 0.5 * (x[a] + x[b]), y[p] = 0.5 * (y[a] + y[b]), z[p] = 0.5 * (z[a] + z[b]), cell_of[p] = 4;
  }
  for (int k = 0; k < N; ++k) temperature[k] = 300.0 + x[k] - 2.0 * y[k] + 0.5 * z[k];
  const double heat[CELLS] = {1.5, -2.25, 7.0, 0.125, 42.0};

  int base = 0, zone = 0, coord = 0, section = 0, solution = 0, field = 0;
  const int fn = open_base(out, &base);
  cgsize_t size[3] = {N, CELLS, 0};
  CHECK(cg_zone_write(fn, base, "Mixed", size, Unstructured, &zone));
  CHECK(cg_coord_write(fn, base, zone, RealDouble, "CoordinateX", x, &coord));
  CHECK(cg_coord_write(fn, base, zone, RealDouble, "CoordinateY", y, &coord));
  CHECK(cg_coord_write(fn, base, zone, RealDouble, "CoordinateZ", z, &coord));
  /* MIXED: each element's type, then its nodes; the offsets of each element's first entry, then the end */
  cgsize_t mixed[4 + 8 + 6 + 5 + 4], offsets[5] = {0}, *m = mixed;
  const ElementType_t types[4] = {HEXA_8, PENTA_6, PYRA_5, TETRA_4};
  for (int c = 0, first = 1; c < 4; first += sizes[c], ++c) {
    *m++ = types[c];
    for (int v = 0; v < sizes[c]; ++v) *m++ = first + v;
    offsets[c + 1] = (cgsize_t)(m - mixed);
  }
  CHECK(cg_poly_section_write(fn, base, zone, "Volume", MIXED, 1, 4, 0, mixed, offsets, &section));
  cgsize_t hex20[20];
  for (int v = 0; v < 20; ++v) hex20[v] = 24 + v;
  CHECK(cg_section_write(fn, base, zone, "Quadratic", HEXA_20, 5, 5, 0, hex20, &section));
  cgsize_t quad[4] = {1, 2, 3, 4};
  CHECK(cg_section_write(fn, base, zone, "Bottom", QUAD_4, 6, 6, 0, quad, &section));
  CHECK(cg_sol_write(fn, base, zone, "Nodes", Vertex, &solution));
  CHECK(cg_field_write(fn, base, zone, solution, RealDouble, "Temperature", temperature, &field));
  CHECK(cg_sol_write(fn, base, zone, "Cells", CellCenter, &solution));
  CHECK(cg_field_write(fn, base, zone, solution, RealDouble, "Heat", heat, &field));
  CHECK(cg_close(fn));

  /* every node is in one cell: its averaged value is that cell's */
  FILE* expected = open_beside(out, ".expected.csv");
  fprintf(expected, "x,y,z,value\n");
  for (int k = 0; k < N; ++k)
    fprintf(expected, "%.17g,%.17g,%.17g,%.17g\n", x[k], y[k], z[k], heat[cell_of[k]]);
  fclose(expected);
  FILE* centers = open_beside(out, ".centers.csv");
  fprintf(centers, "x,y,z,value\n");
  for (int c = 0; c < CELLS; ++c) {
    double sum[3] = {0, 0, 0};
    int count = 0;
    for (int k = 0; k < N; ++k)
      if (cell_of[k] == c) sum[0] += x[k], sum[1] += y[k], sum[2] += z[k], ++count;
    fprintf(centers, "%.17g,%.17g,%.17g,%.17g\n", sum[0] / count, sum[1] / count, sum[2] / count, heat[c]);
  }
  fclose(centers);
  write_counts(out, N, 5 + 3 + 2 + 1 + 5);
}

int main(int argc, char** argv) {
  if (argc == 5 && strcmp(argv[1], "bluntfin") == 0) return write_bluntfin(argv[2], argv[3], argv[4]), 0;
  if (argc == 3 && strcmp(argv[1], "zones") == 0) return write_zones(argv[2]), 0;
  if (argc == 3 && strcmp(argv[1], "mixed") == 0) return write_mixed(argv[2]), 0;
  fprintf(stderr, "usage: cgns_write_sample bluntfin OUT XYZ Q | zones OUT | mixed OUT\n");
  return 2;
}
