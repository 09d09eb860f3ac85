/* egk — 3D elliptical Gaussian kernels for irregular volume data.
 *
 * The stable C ABI. Everything here is plain C99: opaque handles, a status code returned by every
 * call, option structs that start with `struct_size`. No C++ type, exception, abort or exit crosses it.
 *
 * Conventions (see docs/api.md):
 *  - Kernel k has center c, value f, rotation R (columns = principal axes, world = c + R * local) and
 *    semi-axes a, b, c of the fitted ellipsoid. Quadric Q = R diag(1/a^2, 1/b^2, 1/c^2) R^T (paper eq. 4).
 *    Its value at x is g(x) = 0.25^((x-c)^T Q (x-c)): 1 at the center, 0.25 on the fitted ellipsoid.
 *  - Every call returns an egk_status. On failure egk_last_error_message() holds a message for the
 *    calling thread, and no output argument has been written, except that a call creating a handle
 *    (egk_context_create, egk_fit, egk_ensemble_from_kernels, egk_ensemble_load, egk_evaluate,
 *    egk_render) sets *out to NULL first. docs/errors.md lists the bad inputs and what each gets.
 *  - A released handle, or a handle of another kind, is refused with EGK_ERROR_INVALID_ARGUMENT (egk
 *    keeps a registry of live handles); releasing one is a no-op.
 */
#ifndef EGK_EGK_H
#define EGK_EGK_H

#include <stddef.h>
#include <stdint.h>

#if defined(_WIN32)
#define EGK_API __declspec(dllimport)
#elif defined(__GNUC__)
#define EGK_API __attribute__((visibility("default")))
#else
#define EGK_API
#endif

#ifdef __cplusplus
extern "C" {
#endif

#define EGK_VERSION_MAJOR 0
#define EGK_VERSION_MINOR 3
#define EGK_VERSION_PATCH 0
#define EGK_VERSION_NUMBER (EGK_VERSION_MAJOR * 10000 + EGK_VERSION_MINOR * 100 + EGK_VERSION_PATCH)

/* Status codes. The numbers are pinned: new codes are only ever appended. */
typedef enum egk_status {
  EGK_OK = 0,
  EGK_ERROR_INVALID_ARGUMENT = 1, /* a parameter is out of its documented range */
  EGK_ERROR_NULL_POINTER = 2,     /* a required handle or pointer is NULL */
  EGK_ERROR_STRUCT_SIZE = 3,      /* an option struct's struct_size is not one this library knows */
  EGK_ERROR_TOO_FEW_POINTS = 4,   /* fewer than 4 (distinct) points */
  EGK_ERROR_DEGENERATE = 5,       /* the points span no volume (coplanar, collinear) */
  EGK_ERROR_NONFINITE = 6,        /* a coordinate or value is NaN or infinite */
  EGK_ERROR_CANCELLED = 7,        /* the progress callback asked to stop */
  EGK_ERROR_OUT_OF_MEMORY = 8,
  EGK_ERROR_IO = 9,         /* a file could not be opened, read or written */
  EGK_ERROR_FORMAT = 10,    /* a file's content does not match its format */
  EGK_ERROR_PLUGIN = 11,    /* a plugin could not be loaded or has the wrong ABI version */
  EGK_ERROR_NOT_FOUND = 12, /* no reader/exporter for this name or extension */
  EGK_ERROR_OUT_OF_RANGE =
      13,                 /* an index (kernel, cell vertex) or a magnitude (|x| > 1e100) is out of range */
  EGK_ERROR_INTERNAL = 14 /* a bug in egk: please report it with the message */
} egk_status;

/* A short, static, English description of a status code ("invalid argument"). Never NULL. */
EGK_API const char* egk_status_string(egk_status status);

/* The message of the last failing egk call on the calling thread ("" if none). Valid until the next
 * egk call on this thread. */
EGK_API const char* egk_last_error_message(void);

/* Optional: called (on the failing thread) with every error status and message. NULL removes it. The
 * callback may call egk; a call of it that fails does not call the callback again (no re-entry on one
 * thread), and the failing call's message stays the thread's last error. */
typedef void (*egk_error_callback)(void* user_data, egk_status status, const char* message);
EGK_API egk_status egk_set_error_callback(egk_error_callback callback, void* user_data);

/* The viridis colour map egk draws with (X-ray images, PLY and glb colours): t in [0, 1] (clamped) to sRGB
 * in [0, 1], rgb[0..2]. For plugins and applications that colour the way egk does. */
EGK_API egk_status egk_viridis(double t, double* rgb);

/* Run-time version: EGK_VERSION_NUMBER of the library actually loaded, and as "0.2.0". */
EGK_API unsigned egk_version(void);
EGK_API const char* egk_version_string(void);

/* ---------------------------------------------------------------------------------------------- */
/* Context: holds the input (points, optional values, optional cells) of one fit.                 */

typedef struct egk_context_t* egk_context;
typedef struct egk_ensemble_t* egk_ensemble;

EGK_API egk_status egk_context_create(egk_context* out_context);
EGK_API void egk_context_release(egk_context context); /* NULL is a no-op */

/* How the context holds arrays given to it. */
typedef enum egk_array_mode {
  EGK_ARRAY_BORROW = 0, /* keep the caller's pointer: no copy; the array must stay valid and unchanged
                           until the context is released or the array is replaced */
  EGK_ARRAY_COPY = 1    /* copy the array now */
} egk_array_mode;

/* Points: count points, coordinates x[i*stride], y[i*stride], z[i*stride] where stride is in BYTES
 * (sizeof(double) for three separate arrays, 3*sizeof(double) for interleaved xyz; 0 means
 * sizeof(double)). Replacing the points clears values, ghost flags and cells. */
EGK_API egk_status egk_context_set_points(egk_context context, const double* x, const double* y,
                                          const double* z, size_t count, size_t stride_bytes,
                                          egk_array_mode mode);

/* Optional scalar values, one per point (stride in bytes, 0 = sizeof(double)). Without values every
 * kernel's value is 0. */
EGK_API egk_status egk_context_set_values(egk_context context, const double* values, size_t count,
                                          size_t stride_bytes, egk_array_mode mode);

/* Optional ghost (halo) points, for domain decomposition (docs/embedding.md): flags[i * stride_bytes]
 * non-zero marks point i a ghost: it takes part in the triangulation and the guide points of its
 * neighbours but gets no fitted kernel. Its kernel in the ensemble is a placeholder flagged
 * EGK_KERNEL_GHOST_POINT, which evaluation, rendering, refinement and every exporter skip. stride 0 = 1
 * byte. Not to be confused with egk_fit_options.ghosts (mirrored "ghost splat" tetrahedra). */
EGK_API egk_status egk_context_set_ghost_points(egk_context context, const unsigned char* flags, size_t count,
                                                size_t stride_bytes, egk_array_mode mode);

/* Optional cells: tetrahedra tet_count tetrahedra, 4 point indices each (0-based). Used with
 * EGK_TOPOLOGY_CELLS. */
EGK_API egk_status egk_context_set_tetrahedra(egk_context context, const int64_t* indices, size_t tet_count,
                                              egk_array_mode mode);

/* Optional cells: the points form a structured (curvilinear) grid of nx*ny*nz points, i fastest
 * (PLOT3D order); with EGK_TOPOLOGY_CELLS each hexahedron is split into 5 tetrahedra. */
EGK_API egk_status egk_context_set_structured(egk_context context, size_t nx, size_t ny, size_t nz);

/* What the context holds now. Any output pointer may be NULL. */
EGK_API egk_status egk_context_get_info(egk_context context, size_t* point_count, int* has_values,
                                        int* has_cells);

/* ---------------------------------------------------------------------------------------------- */
/* Fitting (paper section 3).                                                                      */

typedef enum egk_method {
  EGK_METHOD_LM = 0,       /* Levenberg-Marquardt on the orthogonal distances, analytic Jacobian */
  EGK_METHOD_PRAXIS = 1,   /* Brent's modification of Powell's method (NLopt LN_PRAXIS), as the paper */
  EGK_METHOD_PCA = 2,      /* the PCA initial guess only (paper section 3.2) */
  EGK_METHOD_ISOTROPIC = 3 /* spheres of the RMS guide distance (a baseline for evaluation) */
} egk_method;

typedef enum egk_energy {
  EGK_ENERGY_DEFAULT = 0, /* eq. 6 plus a log-axis penalty towards the PCA guess (well posed) */
  EGK_ENERGY_PAPER = 1    /* eq. 6 exactly: sum of w_i d_i^2 (ill posed on grids, see docs) */
} egk_energy;

typedef enum egk_topology {
  EGK_TOPOLOGY_AUTO = 0,     /* the context's cells if it has any, else Delaunay */
  EGK_TOPOLOGY_DELAUNAY = 1, /* CGAL 3D Delaunay triangulation of the points */
  EGK_TOPOLOGY_CELLS = 2     /* the context's tetrahedra or structured grid (hex -> 5 tets) */
} egk_topology;

/* The kernels' first-order terms of the reconstruction (egk_kernel.coefficient, .gradient). */
typedef enum egk_terms {
  EGK_TERMS_PLAIN = 0,        /* coefficient = value, gradient 0: the paper's normalised sum (section 4) */
  EGK_TERMS_FIRST_ORDER = 1,  /* gradients by least squares over the mesh neighbours, coefficient = value */
  EGK_TERMS_INTERPOLATING = 2 /* gradients, and coefficients solved so that the reconstruction meets the
                                 data at the points (default) */
} egk_terms;

typedef enum egk_phase {
  EGK_PHASE_TRIANGULATE = 0,
  EGK_PHASE_GUIDES = 1,
  EGK_PHASE_FIT = 2,
  EGK_PHASE_EXPORT = 3 /* since 0.3; only through egk_export_options.progress, never from egk_fit */
} egk_phase;

/* Progress: called on the thread that called egk_fit, fraction in [0,1] within the phase. Return
 * non-zero to cancel: egk_fit then returns EGK_ERROR_CANCELLED and no ensemble. egk_fit holds copies of
 * the context's arrays and of the warm-start kernels, so the callback may release or change those.
 * egk_fit reports the phases TRIANGULATE, GUIDES and FIT only. */
typedef int (*egk_progress_callback)(void* user_data, egk_phase phase, double fraction);

typedef struct egk_fit_options {
  size_t struct_size;             /* = sizeof(egk_fit_options), set by egk_fit_options_default */
  egk_method method;              /* default EGK_METHOD_PCA (docs/evaluation.md: as accurate as LM) */
  egk_energy energy;              /* default EGK_ENERGY_DEFAULT */
  egk_topology topology;          /* default EGK_TOPOLOGY_AUTO */
  unsigned threads;               /* worker threads; 0 = all hardware threads (default) */
  double far_factor;              /* a tet circumcenter farther from the point than far_factor times the
                                     tet's longest edge at the point is replaced by the circumcenter of the
                                     opposite face (paper 3.1). Default 2.0; must be > 0 */
  double axis_bound;              /* semi-axes are kept within [1e-3, axis_bound] times the point's largest
                                     guide distance; default 3.0; must be >= 1 */
  double penalty;                 /* mu of the default energy's penalty; default 0.05; ignored for PAPER */
  double tolerance;               /* relative energy change that ends the minimisation; default 1e-6 */
  int max_iterations;             /* LM iterations (PRAXIS: evaluations / 100); default 100 */
  int restarts;                   /* LM only, where the normalised energy stays above 3e-3 (local minima):
                                     a second LM run from the algebraic ellipsoid fit, and where the two
                                     end in different minima up to this many more from the result rotated
                                     by 0.8 rad about its axes; default 4, 0 = no search, at most 6 */
  egk_progress_callback progress; /* may be NULL */
  void* progress_user_data;
  int ghosts;              /* 1: ghost splats, mirrored tetrahedra across the mesh boundary close the
                              boundary points' cells (guide points only; no ghost kernel is made);
                              default 1 */
  egk_ensemble warm_start; /* NULL (default), or an ensemble of the same number of points (e.g. the
                              previous time step's, before the points moved): each minimisation starts
                              from that kernel instead of the PCA guess. The energy is the same, so the
                              result differs only where the energy has several minima; iterations in
                              egk_fit_stats tell the saving. */
  /* Since 0.3 (a 0.2 struct ends before these: egk_fit then uses their defaults). */
  int refine;      /* 1: partition-of-unity amplitudes after the fit, egk_refine_options' defaults
                      (egk_ensemble_refine with other options replaces them); default 1 */
  egk_terms terms; /* the kernels' first-order terms, computed last; default EGK_TERMS_INTERPOLATING */
  int compact;     /* 1: on the Delaunay topology (point clouds), kernels sized by the neighbours: d8 = the
                      distance of a point to its 8th nearest neighbour; guide points farther than 1.5 d8
                      are moved in to 1.5 d8, the fitted semi-axes are grown by 1.3 (not a DEGENERATE
                      sphere's), no semi-axis exceeds 3 d8, and a kernel's 0.25 ellipsoid leaves the
                      convex hull of the points by at most min(d8 / 2, the median nearest-neighbour
                      distance) (it is flattened along the facet's normal: flag FLATTENED; not a
                      DEGENERATE sphere; docs/evaluation.md lists where the bound is loose). Energies are
                      those of the fitted shape. No effect on the cells topology. Default 1; 0 = the
                      paper's guides and shapes */
} egk_fit_options;

/* Fills *options with the defaults above (and struct_size = sizeof(egk_fit_options)). */
EGK_API egk_status egk_fit_options_default_v2(egk_fit_options* options);

/* The 0.2 function, kept for programs built against 0.2: fills only the fields a 0.2 struct has (up
 * to warm_start) and sets struct_size to that struct's size, so that egk_fit gives the fields after it
 * their defaults. New code calls egk_fit_options_default_v2. */
EGK_API egk_status egk_fit_options_default(egk_fit_options* options);

/* Fits one kernel per point (options NULL = the defaults). On success *out_ensemble is a new ensemble
 * (release it). The context may be changed or released afterwards: the ensemble owns copies of what it
 * needs. */
EGK_API egk_status egk_fit(egk_context context, const egk_fit_options* options, egk_ensemble* out_ensemble);

/* ---------------------------------------------------------------------------------------------- */
/* Ensemble: the fitted kernels, one per input point, in input order.                              */

/* Kernel flags (bits). */
#define EGK_KERNEL_DUPLICATE 1u    /* the point duplicates an earlier one and shares its kernel */
#define EGK_KERNEL_PCA_FALLBACK 2u /* the minimiser failed (non-finite result): the PCA guess kept */
#define EGK_KERNEL_BOUNDED 4u      /* a semi-axis sits at the axis bound */
#define EGK_KERNEL_DEGENERATE 8u   /* too few/flat guide points: isotropic kernel of guide radius */
#define EGK_KERNEL_BOUNDARY 16u    /* the point's tetrahedra do not surround it (mesh boundary) */
#define EGK_KERNEL_FAR_GUIDE 32u   /* at least one far circumcenter was replaced (paper 3.1) */
#define EGK_KERNEL_GHOST_POINT                                                                            \
  64u                             /* a ghost point (egk_context_set_ghost_points): placeholder, no kernel \
                                   */
#define EGK_KERNEL_FLATTENED 128u /* compact: flattened to stay near the convex hull */

typedef struct egk_kernel {
  size_t struct_size; /* = sizeof(egk_kernel): set it before calling egk_ensemble_get_kernel */
  double center[3];
  double value;
  double rotation[9];    /* R row-major: rotation[3*r + c]; column j is the axis of axes[j] */
  double axes[3];        /* semi-axes a, b, c of the 0.25 iso-surface */
  double quadric[9];     /* Q row-major */
  double energy;         /* minimised objective (eq. 6, plus the penalty for EGK_ENERGY_DEFAULT) */
  double initial_energy; /* the same objective at the PCA guess */
  double paper_energy;   /* eq. 6 alone, sum w_i d_i^2, at the result */
  double guide_radius;   /* largest distance from the point to one of its guide points */
  uint32_t guide_count;  /* number of guide points used */
  uint32_t flags;        /* EGK_KERNEL_* bits */
  double amplitude;      /* the kernel is amplitude * g(x); 1 unless refinement changed it */
  uint32_t iterations;   /* minimiser iterations (LM steps incl. restarts; PRAXIS evaluations) */
  /* Since 0.3 (a 0.2 struct ends before these: it is read and written without them). */
  double coefficient; /* c_k of the reconstruction below; = value for EGK_TERMS_PLAIN */
  double gradient[3]; /* grad_k of the reconstruction below; 0 for EGK_TERMS_PLAIN */
} egk_kernel;

/* The reconstruction contract: the field an ensemble stands for, used by egk_evaluate, egk_render and
 * every exporter, and reproducible by any renderer from the kernels alone. With
 *   w_k(x) = amplitude_k * 0.25^q_k(x),  q_k(x) = (x - center_k)^T Q_k (x - center_k),
 * truncated (w_k = 0) where 0.25^q_k < cutoff (egk_eval_options.cutoff, default 1e-3),
 *   f(x) = sum_k w_k(x) (coefficient_k + gradient_k . (x - center_k)) / sum_k w_k(x),
 * clamped to [lo - 0.05 (hi - lo), hi + 0.05 (hi - lo)], lo and hi the smallest and largest value of the
 * kernels that are neither EGK_KERNEL_DUPLICATE nor EGK_KERNEL_GHOST_POINT (those take no part), and 0
 * where sum_k w_k(x) = 0. */

typedef struct egk_fit_stats {
  size_t struct_size;    /* = sizeof(egk_fit_stats) */
  size_t points;         /* input points (= kernels) */
  size_t unique_points;  /* distinct positions */
  size_t tetrahedra;     /* tetrahedra used for the guide points */
  egk_topology topology; /* DELAUNAY or CELLS: what was used */
  egk_method method;
  egk_energy energy;
  unsigned threads; /* worker threads used */
  double seconds_triangulate, seconds_guides, seconds_fit, seconds_total;
  double energy_mean, energy_median; /* of the per-kernel minimised objective, unique points */
  double paper_energy_mean;          /* mean eq. 6 energy at the result */
  double initial_energy_mean;        /* mean objective at the PCA guess (= its eq. 6 energy) */
  size_t fallbacks;                  /* kernels flagged PCA_FALLBACK */
  size_t degenerate;                 /* kernels flagged DEGENERATE */
  size_t bounded;                    /* kernels flagged BOUNDED */
  size_t boundary;                   /* kernels flagged BOUNDARY */
  size_t far_guides;                 /* replaced circumcenters, summed over all points */
  size_t ghosts;                     /* ghost points added (options.ghosts) */
  int refined;                       /* 1: amplitudes refined (egk_fit_options.refine, egk_ensemble_refine) */
  size_t ghost_points;               /* points flagged ghost (egk_context_set_ghost_points) */
  size_t iterations;                 /* minimiser iterations summed over the fitted points */
  /* Since 0.3 (a 0.2 struct ends before these: it is written without them). */
  egk_terms terms;        /* what the kernels' coefficients and gradients hold */
  int sweeps;             /* coefficient correction sweeps done (EGK_TERMS_INTERPOLATING) */
  double seconds_terms;   /* refinement and terms after the fit (included in seconds_total) */
  double residual_before; /* RMS of (data - reconstruction) at the points with coefficient = value */
  double residual_after;  /* the same with the final coefficients */
  size_t flat_gradients;  /* kernels whose neighbours left a direction undetermined (slope 0 there) */
  size_t pulled_in;       /* compact: guide points moved in to 1.5 d8, summed over all points */
  size_t flattened;       /* compact: kernels flagged FLATTENED */
  size_t oversized;       /* fitted kernels whose largest semi-axis exceeds 3 d8 (any topology) */
  double median_spacing;  /* median distance of the distinct points to their nearest neighbour */
} egk_fit_stats;

EGK_API void egk_ensemble_release(egk_ensemble ensemble); /* NULL is a no-op */
EGK_API egk_status egk_ensemble_count(egk_ensemble ensemble, size_t* out_count);
EGK_API egk_status egk_ensemble_get_kernel(egk_ensemble ensemble, size_t index, egk_kernel* out);
EGK_API egk_status egk_ensemble_get_stats(egk_ensemble ensemble, egk_fit_stats* out);

/* An ensemble from given kernels (one per point of context, in order; e.g. read back from a kernel CSV),
 * for evaluation: only the mesh is built (options->topology, ->threads; options may be NULL). The array's
 * element size is kernels[0].struct_size: sizeof(egk_kernel), or the 0.2 struct's (then coefficient =
 * value and gradient = 0), the same for every kernel. Each must be finite, with axes > 0, amplitude >= 0,
 * R orthonormal (1e-6), its center on its point (1e-6 of the bounding-box diagonal), |coefficient| and
 * |gradient| x the diagonal at most 1e100. */
EGK_API egk_status egk_ensemble_from_kernels(egk_context context, const egk_fit_options* options,
                                             const egk_kernel* kernels, size_t count,
                                             egk_ensemble* out_ensemble);

/* Replaces every kernel's value (one per input point, stride in bytes, 0 = sizeof(double)) without
 * refitting, and computes the kernels' terms again as the ensemble's were made (fast: no fit, no mesh).
 * The values must be finite. */
EGK_API egk_status egk_ensemble_set_values(egk_ensemble ensemble, const double* values, size_t count,
                                           size_t stride_bytes);

/* ---------------------------------------------------------------------------------------------- */
/* Partition-of-unity refinement (beyond the paper): per-kernel amplitudes so that the kernels sum
 * to about 1 inside the mesh. Samples are the mesh's tetrahedron centroids, never an evaluation grid. */

typedef struct egk_refine_options {
  size_t struct_size;    /* = sizeof(egk_refine_options) */
  double cutoff;         /* kernels truncated where g < cutoff; default 1e-3 */
  int max_iterations;    /* iterative proportional scaling steps; default 100 */
  unsigned threads;      /* 0 = all hardware threads */
  double outside_weight; /* weight of the target-0 samples just outside the boundary (centroids of the
                            boundary tetrahedra mirrored outwards) against the target-1 samples inside:
                            trades leakage against the sum inside; default 0 = partition of unity inside
                            only (docs/evaluation.md) */
} egk_refine_options;

typedef struct egk_refine_stats {
  size_t struct_size; /* = sizeof(egk_refine_stats) */
  size_t samples;
  int iterations;
  double rms_before, rms_after; /* volume-weighted RMS of (sum - 1) at the samples */
  double min_amplitude, max_amplitude;
} egk_refine_stats;

EGK_API egk_status egk_refine_options_default(egk_refine_options* options);
/* Sets the amplitudes of ensemble (from 1, whatever they were) and computes the kernels' terms again.
 * stats may be NULL. */
EGK_API egk_status egk_ensemble_refine(egk_ensemble ensemble, const egk_refine_options* options,
                                       egk_refine_stats* stats);

/* ---------------------------------------------------------------------------------------------- */
/* Evaluation (paper section 4): resampling onto a regular grid and the eq. 10 statistics.         */

typedef struct egk_volume_t* egk_volume;

typedef struct egk_eval_options {
  size_t struct_size; /* = sizeof(egk_eval_options) */
  size_t grid;        /* N points per axis spanning the bounding box of the kernel centers; default 64 */
  size_t dims[3];     /* an explicit grid instead, when dims[0] != 0: */
  double origin[3];   /*   point (i,j,k) = origin + (i,j,k) * spacing */
  double spacing[3];
  double cutoff;    /* kernels truncated where g < cutoff * amplitude; default 1e-3 */
  unsigned threads; /* 0 = all hardware threads */
  int density_only; /* 1: only the kernel sums (WEIGHT, VALUE_SUM, DENSITY): no inside test, no LINEAR
                       field, the eq. 10 statistics NaN (inside_points 0); default 0 */
} egk_eval_options;

typedef struct egk_eval_stats {
  size_t struct_size; /* = sizeof(egk_eval_stats) */
  size_t dims[3];
  double origin[3], spacing[3];
  size_t inside_points; /* grid points inside the tetrahedra of the fit (twins count once) */
  double S;             /* eq. 10: sqrt(mean over inside points of (C - 1)^2) */
  double max_weight, min_weight, mean_weight; /* of C over inside points */
  double leakage;                             /* sum of C over outside points / sum of C over all points */
  double seconds;
} egk_eval_stats;

typedef enum egk_volume_field {
  EGK_FIELD_WEIGHT = 0, /* C = sum amp g */
  EGK_FIELD_VALUE_SUM =
      1, /* sum_k w_k (coefficient_k + gradient_k . (x - center_k)): the contract's numerator */
  EGK_FIELD_DENSITY = 2, /* the contract's field: value_sum / weight, clamped, where weight > 1e-9, else 0 */
  EGK_FIELD_INSIDE = 3,  /* 1 inside the mesh, 0 outside */
  EGK_FIELD_LINEAR = 4   /* piecewise-linear interpolation of the values in the mesh; NaN outside */
} egk_volume_field;

EGK_API egk_status egk_eval_options_default(egk_eval_options* options);
EGK_API egk_status egk_evaluate(egk_ensemble ensemble, const egk_eval_options* options,
                                egk_volume* out_volume);
EGK_API egk_status egk_volume_get_stats(egk_volume volume, egk_eval_stats* out);
/* Copies one field, dims[0]*dims[1]*dims[2] doubles, i fastest; count must be that size. */
EGK_API egk_status egk_volume_copy_field(egk_volume volume, egk_volume_field field, double* out,
                                         size_t count);
EGK_API void egk_volume_release(egk_volume volume); /* NULL is a no-op */

/* The ensemble's field (the reconstruction contract at egk_kernel) at count points: x, y, z arrays with
 * stride_bytes between elements (0 = sizeof(double)); values receives f, weights (may be NULL) sum_k w_k.
 * options may be NULL; its cutoff and threads are used (the grid fields are not). Since 0.3. */
EGK_API egk_status egk_ensemble_sample(egk_ensemble ensemble, const egk_eval_options* options,
                                       const double* x, const double* y, const double* z, size_t count,
                                       size_t stride_bytes, double* values, double* weights);

/* Held-out test points: count points drawn uniformly by volume inside the fit's tetrahedra (the same
 * points for the same seed on every platform), interleaved into xyz (3 * count doubles), and in linear
 * (may be NULL) the piecewise-linear interpolation of the kernels' values there, the simple
 * alternative to measure egk_ensemble_sample against. Since 0.3. */
EGK_API egk_status egk_ensemble_cell_points(egk_ensemble ensemble, size_t count, uint64_t seed, double* xyz,
                                            double* linear);

/* ---------------------------------------------------------------------------------------------- */
/* Rendering (paper section 5). */

typedef struct egk_image_t* egk_image;

typedef enum egk_render_mode {
  EGK_RENDER_XRAY = 0,     /* whole-kernel footprints: line integrals of the kernels */
  EGK_RENDER_COMPOSITE = 1 /* image-aligned sheet buffers, classified, shaded, composited front to back */
} egk_render_mode;

typedef struct egk_render_options {
  size_t struct_size;     /* = sizeof(egk_render_options) */
  egk_render_mode mode;   /* default EGK_RENDER_XRAY */
  unsigned width, height; /* pixels; default 512 x 512 */
  double azimuth;         /* degrees around +z from +x; default 30 */
  double elevation;       /* degrees towards +z; default 20 */
  double zoom;      /* 1 = the bounding sphere of the kernel centers fills the shorter side; default 1 */
  double extent;    /* if > 0: the world length that the shorter side spans (overrides zoom) */
  double target[3]; /* if use_target: the point looked at (default: the bounding-box centre) */
  int use_target;
  double cutoff;    /* footprints truncated where exp(-m^2/2) < cutoff; default 1e-3, the reconstruction
                       contract's truncation */
  unsigned threads; /* 0 = all hardware threads */
  /* composite mode: */
  int sheets;            /* image-aligned sheets over the kernels' depth range; default 128 */
  const char* transfer;  /* "viridis" (default), "grey", "step:V" (opaque white from value V up), or the
                            path of a transfer-function file (docs/rendering.md) */
  double opacity_length; /* the length over which the transfer function's opacity applies; 0 = 1/64 of
                            the bounding sphere's diameter */
  int shading;           /* 1 (default): Phong with a headlight on the per-pixel gradient; 0: flat */
  double background[3];  /* rgb in [0,1] behind the volume for egk_image_copy_rgba8; default black */
  double fov;            /* > 0: perspective camera with this field of view (degrees, across the shorter
                            side), footprints by the local affine approximation (EWA); 0 = orthographic
                            (default) */
  /* Since 0.3 (an older struct gets the default): */
  int clip; /* 1 (default): the X-ray integrates inside the ensemble's mesh only (its boundary faces
               rasterized per pixel; docs/rendering.md); 0: along the whole ray. Composite: unclipped.
               Without a mesh, or with a perspective eye in or beside it, the X-ray is unclipped whatever
               clip says; egk_image_info.clipped tells. */
} egk_render_options;

typedef struct egk_image_info {
  size_t struct_size; /* = sizeof(egk_image_info) */
  unsigned width, height;
  double pixel_size; /* world length of a pixel side */
  double view[9];    /* rows: screen right, screen up, depth (away from the viewer) */
  double target[3];
  double seconds;
  /* Since 0.3 (an older struct is filled up to seconds): */
  int clipped; /* 1: an X-ray clipped to the ensemble's mesh (the VALUE and NORMALISED channels below,
                  clipped); 0: whole rays (clip 0, an ensemble without tetrahedra, a perspective eye in or
                  beside the mesh, or the composite mode) */
} egk_image_info;

typedef enum egk_image_channel {
  EGK_IMAGE_WEIGHT = 0,    /* sum_k of the line integral of amp_k g_k through the pixel centre (composite:
                              the sum of all sheets' weights, which is the same up to truncation; clipped:
                              over the ray's part inside the mesh) */
  EGK_IMAGE_VALUE = 1,     /* the field of the reconstruction contract integrated along the ray. Clipped
                              (the default with a mesh): over the ray's part inside the mesh, each kernel's
                              integrals of w_k and w_k (coefficient_k + gradient_k . (x - center_k)) gathered
                              at 32 nodes of view depth and their ratio integrated (docs/rendering.md), so a
                              constant field gives that constant times the inside length whatever the
                              weights sum to. Unclipped: the line integral of sum_k w_k (coefficient_k +
                              gradient_k . (x - center_k)), not normalised (as 0.2) */
  EGK_IMAGE_NORMALISED = 2 /* the field's mean along the ray where weight > 1e-12 of its maximum, else 0
                              (X-ray only): clipped, value / the ray's length inside the mesh; unclipped,
                              value / weight */
} egk_image_channel;

/* Fills *options with the defaults above (and struct_size = sizeof(egk_render_options)). */
EGK_API egk_status egk_render_options_default_v2(egk_render_options* options);
/* The 0.2 function, kept for programs built against 0.2: fills only the fields a 0.2 struct has (up to
 * fov) and sets struct_size to that struct's size (egk_render gives `clip` its default). New code calls
 * egk_render_options_default_v2. */
EGK_API egk_status egk_render_options_default(egk_render_options* options);
EGK_API egk_status egk_render(egk_ensemble ensemble, const egk_render_options* options, egk_image* out_image);
EGK_API egk_status egk_image_get_info(egk_image image, egk_image_info* out);
/* width*height doubles, row 0 at the top; count must be width*height. */
EGK_API egk_status egk_image_copy_channel(egk_image image, egk_image_channel channel, double* out,
                                          size_t count);
/* 8-bit RGBA into the caller's buffer, row 0 at the top, rows stride_bytes apart (0 = 4 * width).
 * Composite: the composited colour over options.background, alpha = accumulated opacity. X-ray: the
 * normalised value through the viridis colour map, alpha 255. */
EGK_API egk_status egk_image_copy_rgba8(egk_image image, unsigned char* out, size_t stride_bytes);
EGK_API void egk_image_release(egk_image image); /* NULL is a no-op */

/* ---------------------------------------------------------------------------------------------- */
/* Plugins: readers fill a context from a file, exporters write an ensemble to a file.            */
/* Found on EGK_PLUGIN_PATH (':'-separated folders), then in <folder of libegk>/egk/plugins.
 * Set EGK_PLUGIN_DEBUG=1 to trace the search on stderr. */

typedef enum egk_plugin_kind {
  EGK_PLUGIN_READER = 0,       /* fills a context from a file (egk_read_file) */
  EGK_PLUGIN_EXPORTER = 1,     /* writes an ensemble to a file (egk_export_file) */
  EGK_PLUGIN_KERNEL_READER = 2 /* reads kernels for egk_ensemble_load (since 0.3) */
} egk_plugin_kind;

typedef struct egk_plugin_info {
  size_t struct_size; /* = sizeof(egk_plugin_info) */
  egk_plugin_kind kind;
  const char* name;       /* "plot3d", "csv", ... (static for the process' life) */
  const char* extensions; /* e.g. "bin;xyz;x" */
  const char* description;
  const char* path; /* the shared object it came from */
} egk_plugin_info;

/* Number of registered readers + exporters (loads plugins on first use). */
EGK_API egk_status egk_plugin_count(size_t* out_count);
EGK_API egk_status egk_plugin_get_info(size_t index, egk_plugin_info* out);

/* A field a file gives on its cells (FEM/FV output) rather than at its points. */
typedef enum egk_cell_data {
  EGK_CELL_DATA_AVERAGE = 0, /* default: each point gets the volume-weighted mean of the values of the
                                cells it is a corner of (cells without volume count with weight 1 where
                                a point has no cell with volume); points and cells are the file's */
  EGK_CELL_DATA_CENTERS = 1  /* one point per cell, at the mean of its corners, with the cell's value; the
                                file's points and cells are dropped (the fit triangulates the centres) */
} egk_cell_data;

typedef struct egk_read_options {
  size_t struct_size;   /* = sizeof(egk_read_options) */
  const char* format;   /* reader name; NULL = by file extension */
  const char* aux_path; /* a second file (PLOT3D q file); may be NULL */
  const char* variable; /* which scalar: a name or 0-based index as text; NULL = reader default */
  /* Since 0.3 (an older, shorter struct gets the defaults for these): */
  int step; /* time step of a file that holds several (Exodus II): 0-based, -1 = the last; default 0 */
  egk_cell_data cell_data; /* a field given on cells (not points): how it becomes point values */
} egk_read_options;
/* Fills *options with the defaults (and struct_size = sizeof(egk_read_options)). Since 0.3. */
EGK_API egk_status egk_read_options_default_v2(egk_read_options* options);
/* The 0.2 function, kept for programs built against 0.2: fills only the fields a 0.2 struct has (up to
 * variable) and sets struct_size to that struct's size (step 0, averaged cell data). New code calls
 * egk_read_options_default_v2. */
EGK_API egk_status egk_read_options_default(egk_read_options* options);

/* Reads path into context (replacing its points, values and cells). On failure the context is
 * unchanged. */
EGK_API egk_status egk_read_file(egk_context context, const char* path, const egk_read_options* options);

typedef struct egk_load_options {
  size_t struct_size; /* = sizeof(egk_load_options) */
  const char* format; /* kernel reader name ("csv"); NULL = by file extension */
} egk_load_options;
EGK_API egk_status egk_load_options_default(egk_load_options* options);

/* An ensemble from a file of kernels (the csv exporter's kernel CSV, or any kernel reader plugin's
 * format), for the points of context: the kernels are read by the kernel reader of options->format or
 * of path's extension (options NULL = by extension), then made into an ensemble exactly as
 * egk_ensemble_from_kernels(context, fit_options, kernels, count, ...) does (fit_options NULL = the
 * defaults; its topology and threads are used), with its checks and messages (kernel i is the file's
 * i-th kernel). On failure *out_ensemble is NULL and the message names the file, and for a refused row
 * its line and column. Since 0.3. */
EGK_API egk_status egk_ensemble_load(egk_context context, const char* path, const egk_load_options* options,
                                     const egk_fit_options* fit_options, egk_ensemble* out_ensemble);

typedef struct egk_export_options {
  size_t struct_size; /* = sizeof(egk_export_options) */
  const char* format; /* exporter name; NULL = by file extension */
  /* volume exporters (OpenVDB): */
  double voxel_size; /* 0 = the longest side of the kernel centers' bounding box / 256 */
  double threshold;  /* voxels are active where the weight exceeds this; default 1e-3 */
  int inside_only;   /* 1 (default): only voxels inside the mesh are active, so that the file looks like
                        the data; 0: every voxel where the weight exceeds the threshold (the kernels'
                        whole support, beyond the mesh where boundary kernels reach out) */
  double cutoff;     /* kernel truncation, as egk_eval_options.cutoff; default 1e-3 */
  unsigned threads;  /* 0 = all hardware threads */
  /* Thinning, for the kernel exporters glb, ply, vtk and vtu (csv always writes one row per input point
   * and vdb always splats every kernel). A kernel is written if it passes all three tests; colours keep
   * the whole ensemble's value range, so thinned files colour like the full one. A selection that keeps
   * no kernel is EGK_ERROR_INVALID_ARGUMENT for every one of these exporters, and nothing is written. */
  size_t every;         /* keep kernels 0, k, 2k, ... (input order, twins dropped first); 0 or 1 = all */
  double value_min;     /* keep kernels with value_min <= value <= value_max; default -HUGE_VAL .. */
  double value_max;     /* .. HUGE_VAL */
  double region_min[3]; /* keep kernels whose center lies in the box [region_min, region_max]; */
  double region_max[3]; /* default -HUGE_VAL .. HUGE_VAL (everywhere) */
  /* glTF (glb): */
  int gltf_instancing; /* 0: one merged mesh (default, for Blender 3.x); 1: one unit sphere drawn per
                        * kernel through EXT_mesh_gpu_instancing (listed as required) */
  int sphere_rings;    /* UV sphere: rings 2..64, default 6; */
  int sphere_segments; /* segments 3..128, default 8 (42 vertices, 80 triangles) */
  double iso_level;    /* the ellipsoid drawn is the kernel's iso-surface at this level in (0, 1): the
                        * semi-axes scale by sqrt(ln level / ln 0.25); default 0.25 = the fitted axes */
  /* Since 0.3 (a 0.2 struct ends before these: no progress is reported). Progress of egk_export_file
   * and egk_merge_files, phase EGK_PHASE_EXPORT, on the calling thread: fraction 0 before the exporter
   * starts, rising fractions from exporters that report them (vdb: while splatting), and 1 once the file
   * is written (that last call cannot cancel). Non-zero from any earlier call cancels: the call returns
   * EGK_ERROR_CANCELLED and the file is left as it was. NULL (default): no calls. */
  egk_progress_callback progress;
  void* progress_user_data;
  /* Since 0.3, after progress (a struct that ends at progress_user_data, as 0.3 previews had, is taken
   * with this field 0). glTF (glb): */
  int gltf_splats; /* 0: ellipsoid meshes (default); 1: one POINTS primitive of Gaussian splats through
                    * KHR_gaussian_splatting (listed as used, not required: a loader without it shows a
                    * point cloud); excludes gltf_instancing, ignores sphere_rings, sphere_segments and
                    * iso_level */
} egk_export_options;
/* Fills *options with the defaults above (and struct_size = sizeof(egk_export_options)). */
EGK_API egk_status egk_export_options_default_v2(egk_export_options* options);
/* The 0.2 function, kept for programs built against 0.2 (and the Fortran module's 0.2 layout): fills only
 * the fields a 0.2 struct has (up to iso_level), with 0.2's defaults (inside_only 0), and sets struct_size
 * to that struct's size (no progress). New code calls egk_export_options_default_v2. */
EGK_API egk_status egk_export_options_default(egk_export_options* options);

EGK_API egk_status egk_export_file(egk_ensemble ensemble, const char* path,
                                   const egk_export_options* options);

/* Combines files written by one exporter (e.g. one per MPI rank, each with the same voxel_size) into
 * path, as if one ensemble of all their kernels had been exported: for vdb the weight and value grids
 * are summed voxel by voxel and density = value / weight where the summed weight exceeds
 * options->threshold. The exporter is options->format or the one of path's extension; it must support
 * merging (vdb does), else EGK_ERROR_NOT_FOUND. Inputs that differ in voxel size or lack a grid are
 * EGK_ERROR_FORMAT. An output that is one of the inputs (the same file by device and inode, links
 * followed) is EGK_ERROR_INVALID_ARGUMENT before anything is read. On failure path is untouched. */
EGK_API egk_status egk_merge_files(const char* const* inputs, size_t input_count, const char* path,
                                   const egk_export_options* options);

/* ---------------------------------------------------------------------------------------------- */
/* Option checks: the checks each call makes of its options, without the call (e.g. to refuse a bad value
 * before a long read or fit). EGK_OK, or the status and message the call itself would give. The fit's
 * options are checked here alone; egk_fit also checks them against the input. */
EGK_API egk_status egk_fit_options_check(const egk_fit_options* options);
EGK_API egk_status egk_refine_options_check(const egk_refine_options* options);
EGK_API egk_status egk_eval_options_check(const egk_eval_options* options);
EGK_API egk_status egk_render_options_check(const egk_render_options* options);
EGK_API egk_status egk_export_options_check(const egk_export_options* options);

/* ---------------------------------------------------------------------------------------------- */
/* Output files. Every file egk writes follows these rules (docs/errors.md, "Output files"), and so can  */
/* a plugin's or an application's own files.                                                        */

/* Writes the whole file under temporary_path (a new, empty file in the target's folder; write it by
 * name, or fopen it) and returns EGK_OK, or another status (after egk_plugin_error) to abandon it. */
typedef egk_status (*egk_write_fn)(void* user_data, const char* temporary_path);

/* Writes path atomically: write() fills a temporary file (".egk-XXXXXX.tmp" in path's folder, a name of
 * fixed length); on EGK_OK it is flushed to disk and renamed over path, which keeps its permission bits.
 * A symbolic link is followed (its target is replaced, the link stays). Refused before write() is
 * called, with EGK_ERROR_IO: a folder, device, FIFO or socket; a file without write permission (a file
 * with no write bit at all, even for root); a link to a missing file; a folder that does not exist. On
 * any failure the temporary file is removed and path is untouched. A write past RLIMIT_FSIZE fails with
 * "File too large" only where the process ignores SIGXFSZ (egk never changes signal dispositions). */
EGK_API egk_status egk_write_file(const char* path, egk_write_fn write, void* user_data);

/* The checks of egk_write_file alone: EGK_OK where path could be written now; nothing is written. */
EGK_API egk_status egk_check_output(const char* path);

#ifdef __cplusplus
}
#endif
#endif /* EGK_EGK_H */
