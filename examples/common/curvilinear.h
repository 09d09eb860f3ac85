/* A small deforming curvilinear grid shared by the examples (mpi, insitu, fortran's C twin): nx*ny*nz
 * points, i fastest (PLOT3D order), spacing about 1, at time t; value = a smooth field. Header-only. */
#ifndef EGK_EXAMPLE_CURVILINEAR_H
#define EGK_EXAMPLE_CURVILINEAR_H
#include <math.h>
#include <stddef.h>

static inline void example_grid_point(size_t i, size_t j, size_t k, double t, double p[3]) {
  const double x = (double)i, y = (double)j, z = (double)k;
  p[0] = x + 0.3 * sin(0.5 * y + t);
  p[1] = y * (1.0 + 0.04 * x) + 0.2 * sin(0.3 * z + 0.5 * t);
  p[2] = z + 0.2 * sin(0.4 * x + 0.3 * y);
}

static inline double example_field(const double p[3], double t) {
  return sin(0.3 * p[0] + t) * cos(0.2 * p[1]) + 0.05 * p[2];
}

/* Points (interleaved xyz) and values of planes [k0, k1) of the grid. */
static inline void example_grid(size_t nx, size_t ny, size_t k0, size_t k1, double t, double* xyz,
                                double* values) {
  size_t n = 0;
  for (size_t k = k0; k < k1; ++k)
    for (size_t j = 0; j < ny; ++j)
      for (size_t i = 0; i < nx; ++i, ++n) {
        example_grid_point(i, j, k, t, &xyz[3 * n]);
        if (values) values[n] = example_field(&xyz[3 * n], t);
      }
}
/* Moves every point p of an nx*ny*nz grid by 0.05 x its spacing h (distance to its nearest grid
 * neighbour) times a smooth field of length <= 1, as a deforming simulation grid moves: |move| <= 5 % h. */
static inline void example_move_smoothly(const double* p, size_t nx, size_t ny, size_t nz, double* moved) {
  const size_t n = nx * ny * nz, step[3] = {1, nx, nx * ny}, dims[3] = {nx, ny, nz};
  for (size_t v = 0; v < n; ++v) {
    const size_t index[3] = {v % nx, (v / nx) % ny, v / (nx * ny)};
    double h = HUGE_VAL;
    for (int a = 0; a < 3; ++a)
      for (int side = -1; side <= 1; side += 2) {
        if ((side < 0 && index[a] == 0) || (side > 0 && index[a] + 1 == dims[a])) continue;
        const size_t w = side < 0 ? v - step[a] : v + step[a];
        const double d = sqrt(pow(p[3 * w] - p[3 * v], 2) + pow(p[3 * w + 1] - p[3 * v + 1], 2) +
                              pow(p[3 * w + 2] - p[3 * v + 2], 2));
        if (d > 0.0 && d < h) h = d;
      }
    if (!(h < HUGE_VAL)) h = 0.0;
    const double* x = &p[3 * v];
    const double field[3] = {sin(0.7 * x[1] + 0.3 * x[2]), cos(0.5 * x[0] - 0.4 * x[2]),
                             sin(0.6 * x[0] + 0.8 * x[1])};
    for (int a = 0; a < 3; ++a) moved[3 * v + a] = x[a] + 0.05 * h * field[a] / sqrt(3.0);
  }
}
#endif
