#include "demo_data.h"

#include <math.h>

void egk_demo_grid(double* x, double* y, double* z, double* value) {
  const double pi = 3.14159265358979323846;
  size_t n = 0;
  for (int k = 0; k < EGK_DEMO_NZ; ++k)
    for (int j = 0; j < EGK_DEMO_NY; ++j)
      for (int i = 0; i < EGK_DEMO_NX; ++i, ++n) {
        const double u = (double)i / (EGK_DEMO_NX - 1), v = (double)j / (EGK_DEMO_NY - 1),
                     w = (double)k / (EGK_DEMO_NZ - 1);
        const double radius = 1.0 + 1.5 * u * u; /* cells stretch outwards */
        const double angle = pi * v + 0.4 * w;   /* twist with height */
        const double height = 3.0 * w + 0.2 * sin(2.0 * pi * u);
        x[n] = radius * cos(angle);
        y[n] = radius * sin(angle);
        z[n] = height;
        value[n] = sin(2.0 * x[n]) * cos(3.0 * y[n]) + z[n] * z[n] / 9.0;
      }
}
