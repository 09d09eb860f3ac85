// Exporter plugin: the kernels as a legacy VTK file (ASCII, version 4.2) for ParaView: POLYDATA with one
// vertex per kernel (twins once) and POINT_DATA
//   SCALARS value, SCALARS amplitude, TENSORS kernel = R diag(a, b, c) R^T
// The tensor's eigenvalues are the semi-axes, so ParaView's Tensor Glyph filter (sphere glyph, "extract
// eigenvalues" on, scale factor 1) draws each fitted (0.25 iso-value) ellipsoid.
#include <cstdio>
#include <vector>

#include "atomic_file.hpp"
#include "egk/egk_plugin.h"

namespace {

egk_status write_vtk(egk_ensemble ensemble, const char* path, const egk_export_options* options) {
  (void)options;
  size_t count = 0;
  egk_status status = egk_ensemble_count(ensemble, &count);
  if (status != EGK_OK) return status;
  std::vector<egk_kernel> kernels;
  for (size_t i = 0; i < count; ++i) {
    egk_kernel k;
    k.struct_size = sizeof k;
    if ((status = egk_ensemble_get_kernel(ensemble, i, &k)) != EGK_OK) return status;
    if (!(k.flags & EGK_KERNEL_DUPLICATE)) kernels.push_back(k);
  }
  return egk_exporters::write_atomically(path, "w", [&](std::FILE* f) {
    const size_t n = kernels.size();
    std::fprintf(f, "# vtk DataFile Version 4.2\negk kernels\nASCII\nDATASET POLYDATA\nPOINTS %zu double\n",
                 n);
    for (const egk_kernel& k : kernels)
      std::fprintf(f, "%.17g %.17g %.17g\n", k.center[0], k.center[1], k.center[2]);
    std::fprintf(f, "VERTICES %zu %zu\n", n, 2 * n);
    for (size_t i = 0; i < n; ++i) std::fprintf(f, "1 %zu\n", i);
    std::fprintf(f, "POINT_DATA %zu\nSCALARS value double 1\nLOOKUP_TABLE default\n", n);
    for (const egk_kernel& k : kernels) std::fprintf(f, "%.17g\n", k.value);
    std::fprintf(f, "SCALARS amplitude double 1\nLOOKUP_TABLE default\n");
    for (const egk_kernel& k : kernels) std::fprintf(f, "%.17g\n", k.amplitude);
    std::fprintf(f, "TENSORS kernel double\n");
    for (const egk_kernel& k : kernels)
      for (int r = 0; r < 3; ++r) {
        double row[3] = {0, 0, 0};
        for (int c = 0; c < 3; ++c)
          for (int a = 0; a < 3; ++a) row[c] += k.rotation[3 * r + a] * k.axes[a] * k.rotation[3 * c + a];
        std::fprintf(f, "%.17g %.17g %.17g\n", row[0], row[1], row[2]);
      }
    return EGK_OK;
  });
}

const egk_exporter_desc kExporters[] = {
    {"vtk", "vtk", "legacy VTK POLYDATA: value, amplitude and a kernel tensor for ParaView's Tensor Glyph",
     write_vtk}};
const egk_plugin_desc kPlugin = {EGK_PLUGIN_ABI_VERSION, "vtk_kernels", 0, nullptr, 1, kExporters};

}  // namespace

extern "C" EGK_PLUGIN_EXPORT const egk_plugin_desc* egk_plugin_entry(void) {
  return &kPlugin;
}
