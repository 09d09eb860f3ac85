/* The embedded demo dataset: a synthetic curvilinear grid generated in code. */
#ifndef EGK_DEMO_DATA_H
#define EGK_DEMO_DATA_H
#include <stddef.h>

#define EGK_DEMO_NX 40
#define EGK_DEMO_NY 32
#define EGK_DEMO_NZ 32

/* Fills x, y, z, value (each EGK_DEMO_NX*NY*NZ doubles, i fastest): a twisted, radially stretched
 * half annulus (r in [1, 2.5], theta in [0, pi], height 3) with the smooth field
 * f = sin(2x) cos(3y) + z^2/9. */
void egk_demo_grid(double* x, double* y, double* z, double* value);

#endif
