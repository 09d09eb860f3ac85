// Exporter plugin: the kernels as CSV, one row per input point in input order, header
//   id,x,y,z,value,a,b,c,r00,r01,r02,r10,r11,r12,r20,r21,r22,energy,flags
// (R row-major; column j of R is the axis of semi-axis j), then `amplitude` for a refined ensemble and
// `coefficient,gx,gy,gz` (the kernel's first-order term of the reconstruction contract, egk.h) for one
// whose terms are not plain. Numbers are written with %.17g, so doubles
// round-trip exactly. The file is written to a temporary file beside the target and renamed on success:
// on any failure the target is untouched.

#include <cinttypes>
#include <cstdio>

#include "write_atomic.hpp"
#include "write_common.hpp"
#include "egk/egk_plugin.h"

namespace {

egk_status write_rows(egk_ensemble ensemble, std::FILE* file) {
  size_t count = 0;
  egk_status status = egk_ensemble_count(ensemble, &count);
  if (status != EGK_OK) return status;
  egk_fit_stats stats;
  stats.struct_size = sizeof stats;
  status = egk_ensemble_get_stats(ensemble, &stats);
  if (status != EGK_OK) return status;
  const bool amplitude = stats.refined != 0;          // refined ensembles carry an amplitude column
  const bool terms = stats.terms != EGK_TERMS_PLAIN;  // and first-order terms theirs
  std::fputs("id,x,y,z,value,a,b,c,r00,r01,r02,r10,r11,r12,r20,r21,r22,energy,flags", file);
  if (amplitude) std::fputs(",amplitude", file);
  if (terms) std::fputs(",coefficient,gx,gy,gz", file);
  std::fputc('\n', file);
  egk_kernel k;
  k.struct_size = sizeof k;
  for (size_t i = 0; i < count; ++i) {
    status = egk_ensemble_get_kernel(ensemble, i, &k);
    if (status != EGK_OK) return status;
    std::fprintf(file, "%zu,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g", i, k.center[0], k.center[1],
                 k.center[2], k.value, k.axes[0], k.axes[1], k.axes[2]);
    for (double r : k.rotation) std::fprintf(file, ",%.17g", r);
    std::fprintf(file, ",%.17g,%" PRIu32, k.energy, k.flags);
    if (amplitude) std::fprintf(file, ",%.17g", k.amplitude);
    if (terms)
      std::fprintf(file, ",%.17g,%.17g,%.17g,%.17g", k.coefficient, k.gradient[0], k.gradient[1],
                   k.gradient[2]);
    std::fputc('\n', file);
  }
  return EGK_OK;
}

egk_status write_csv(egk_ensemble ensemble, const char* path, const egk_export_options* options) {
  (void)options;
  return egk_write::write_atomically(path, "w", [&](std::FILE* file) { return write_rows(ensemble, file); });
}

const egk_exporter_desc kExporters[] = {
    {"csv", "csv",
     "kernels as CSV: id,x,y,z,value,a,b,c,R row-major,energy,flags[,amplitude][,coefficient,gx,gy,gz]",
     write_csv, nullptr}};

}  // namespace

EGK_EXPORTER_PLUGIN("csv_kernels", kExporters)
