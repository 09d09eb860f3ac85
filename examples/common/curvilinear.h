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
#endif
