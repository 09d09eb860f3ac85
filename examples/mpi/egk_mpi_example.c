/* egk under MPI: a curvilinear grid of NX x NY x NZ points split into slabs of k-planes, one per rank.
 * Each rank passes its slab plus a halo of at least 2 planes on each side to egk, flags the halo as
 * ghost points (they shape the tetrahedra and guide points but get no kernel), fits, and writes
 *   OUTDIR/kernels_rank<R>.txt  its owned kernels, one line per point: global index, then centre, value,
 *                               semi-axes and R row-major (%.17g)
 *   OUTDIR/rank<R>.vdb          its kernels' volume with the voxel size every rank agrees on (from the
 *                               global bounding box, MPI_Allreduce) and threshold 0, for `egk merge`
 * With one rank it also writes OUTDIR/whole.vdb (the serial reference, default threshold).
 *
 *   mpirun -np 3 egk_mpi_example OUTDIR [NX NY NZ]
 *   egk merge OUTDIR/rank*.vdb -o merged.vdb
 *
 * The hexahedra of a structured grid are split into 5 tetrahedra in a pattern that alternates with the
 * parity of i + j + k: each slab therefore starts at an even plane, so that its split equals the whole
 * grid's and the owned kernels are exactly the serial ones (docs/embedding.md). */
#include <egk/egk.h>
#include <mpi.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../common/curvilinear.h"

static int check(egk_status status, const char* what, int rank) {
  if (status == EGK_OK) return 0;
  fprintf(stderr, "rank %d: %s failed: %s (%s)\n", rank, what, egk_last_error_message(),
          egk_status_string(status));
  return 1;
}

int main(int argc, char** argv) {
  MPI_Init(&argc, &argv);
  int rank = 0, ranks = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &ranks);
  if (argc != 2 && argc != 5) {
    if (rank == 0) fprintf(stderr, "usage: egk_mpi_example OUTDIR [NX NY NZ]\n");
    MPI_Finalize();
    return 2;
  }
  const char* out = argv[1];
  const size_t nx = argc == 5 ? (size_t)atol(argv[2]) : 20, ny = argc == 5 ? (size_t)atol(argv[3]) : 16,
               nz = argc == 5 ? (size_t)atol(argv[4]) : 30;
  const size_t halo = 2;
  /* owned planes [k0, k1); the slab [b0, b1) adds the halo and starts at an even plane */
  const size_t k0 = nz * (size_t)rank / (size_t)ranks, k1 = nz * (size_t)(rank + 1) / (size_t)ranks;
  size_t b0 = k0 > halo ? k0 - halo : 0;
  if (b0 % 2) --b0;
  const size_t b1 = k1 + halo < nz ? k1 + halo : nz;
  const size_t plane = nx * ny, count = (b1 - b0) * plane;
  double* xyz = malloc(3 * count * sizeof(double));
  double* values = malloc(count * sizeof(double));
  unsigned char* ghost = malloc(count);
  if (!xyz || !values || !ghost) MPI_Abort(MPI_COMM_WORLD, 1);
  example_grid(nx, ny, b0, b1, 0.0, xyz, values);
  for (size_t n = 0; n < count; ++n) {
    const size_t k = b0 + n / plane;
    ghost[n] = k < k0 || k >= k1;
  }

  /* One voxel size on every rank: the global bounding box's longest side / 128. */
  double lo[3] = {1e300, 1e300, 1e300}, hi[3] = {-1e300, -1e300, -1e300}, glo[3], ghi[3];
  for (size_t n = 0; n < count; ++n)
    for (int a = 0; a < 3; ++a) {
      if (xyz[3 * n + a] < lo[a]) lo[a] = xyz[3 * n + a];
      if (xyz[3 * n + a] > hi[a]) hi[a] = xyz[3 * n + a];
    }
  MPI_Allreduce(lo, glo, 3, MPI_DOUBLE, MPI_MIN, MPI_COMM_WORLD);
  MPI_Allreduce(hi, ghi, 3, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
  double longest = 0.0;
  for (int a = 0; a < 3; ++a)
    if (ghi[a] - glo[a] > longest) longest = ghi[a] - glo[a];

  int failed = 0;
  egk_context context = NULL;
  egk_ensemble ensemble = NULL;
  failed |= check(egk_context_create(&context), "context", rank);
  failed |= failed || check(egk_context_set_points(context, xyz, xyz + 1, xyz + 2, count, 3 * sizeof(double),
                                                   EGK_ARRAY_BORROW),
                            "points", rank);
  failed |=
      failed || check(egk_context_set_values(context, values, count, 0, EGK_ARRAY_BORROW), "values", rank);
  failed |= failed || check(egk_context_set_structured(context, nx, ny, b1 - b0), "grid", rank);
  failed |= failed ||
            check(egk_context_set_ghost_points(context, ghost, count, 0, EGK_ARRAY_BORROW), "ghosts", rank);
  egk_fit_options fit;
  egk_fit_options_default_v2(&fit);
  fit.topology = EGK_TOPOLOGY_CELLS;
  fit.threads = 1; /* one core per rank */
  /* Refinement and interpolating coefficients are solves over the whole ensemble: a rank that sees only
   * its slab and halo would get other amplitudes and coefficients near its slab's faces. First-order
   * terms need only each point's mesh neighbours, which the halo provides: every owned kernel and the
   * merged volume then equal the serial ones. */
  fit.refine = 0;
  fit.terms = EGK_TERMS_FIRST_ORDER;
  failed |= failed || check(egk_fit(context, &fit, &ensemble), "fit", rank);

  char path[4096];
  if (!failed) {
    snprintf(path, sizeof path, "%s/kernels_rank%d.txt", out, rank);
    FILE* f = fopen(path, "w");
    if (!f) {
      fprintf(stderr, "rank %d: cannot write %s\n", rank, path);
      failed = 1;
    }
    for (size_t n = 0; f && n < count; ++n) {
      if (ghost[n]) continue;
      egk_kernel k;
      k.struct_size = sizeof k;
      failed |= check(egk_ensemble_get_kernel(ensemble, n, &k), "kernel", rank);
      fprintf(f, "%zu", b0 * plane + n);
      const double* fields[4] = {k.center, &k.value, k.axes, k.rotation};
      const int sizes[4] = {3, 1, 3, 9};
      for (int g = 0; g < 4; ++g)
        for (int c = 0; c < sizes[g]; ++c) fprintf(f, " %.17g", fields[g][c]);
      fputc('\n', f);
    }
    if (f) fclose(f);
  }
  if (!failed) {
    egk_export_options options;
    egk_export_options_default_v2(&options);
    options.voxel_size = longest / 128.0;
    options.threads = 1;
    options.threshold = 0.0; /* keep every contribution: egk merge applies the threshold to the sum */
    options.inside_only = 0; /* and beyond the rank's own cells: the merge has no mesh to clip to */
    snprintf(path, sizeof path, "%s/rank%d.vdb", out, rank);
    failed |= check(egk_export_file(ensemble, path, &options), "export", rank);
    if (ranks == 1 && !failed) {
      egk_export_options_default_v2(&options);
      options.voxel_size = longest / 128.0;
      options.inside_only = 0; /* as the parts, so that the merged file equals it */
      snprintf(path, sizeof path, "%s/whole.vdb", out);
      failed |= check(egk_export_file(ensemble, path, &options), "export", rank);
    }
  }
  size_t fitted = 0;
  if (!failed) {
    egk_fit_stats stats;
    stats.struct_size = sizeof stats;
    egk_ensemble_get_stats(ensemble, &stats);
    fitted = stats.points - stats.ghost_points;
    printf(
        "rank %d of %d: planes [%zu, %zu) + halo [%zu, %zu): %zu points, %zu ghost, %zu kernels, fit %.3f "
        "s\n",
        rank, ranks, k0, k1, b0, b1, stats.points, stats.ghost_points, fitted, stats.seconds_total);
  }
  size_t total = 0;
  int any_failed = 0;
  MPI_Reduce(&fitted, &total, 1, MPI_UNSIGNED_LONG, MPI_SUM, 0, MPI_COMM_WORLD);
  MPI_Allreduce(&failed, &any_failed, 1, MPI_INT, MPI_LOR, MPI_COMM_WORLD);
  if (rank == 0 && !any_failed)
    printf("%zu kernels for %zu points on %d ranks; voxel size %.9g\n", total, nx * ny * nz, ranks,
           longest / 128.0);
  egk_ensemble_release(ensemble);
  egk_context_release(context);
  free(xyz), free(values), free(ghost);
  MPI_Finalize();
  return any_failed ? 1 : 0;
}
