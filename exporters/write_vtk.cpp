// Exporter plugin: the kernels as a legacy VTK file (and, as "vtu", the same as VTK XML) (ASCII, version 4.2)
// for ParaView: POLYDATA with one vertex per kernel (twins once; egk_export_options' thinning applies) and
// POINT_DATA
//   SCALARS value, SCALARS amplitude, SCALARS coefficient, VECTORS gradient (the kernel's first-order
//   term of the reconstruction contract, egk.h), TENSORS kernel = R diag(a, b, c) R^T, SCALARS size =
//   max(a, b, c)
// The tensor's eigenvalues are the semi-axes and it maps the unit sphere onto the fitted (0.25 iso-value)
// ellipsoid. ParaView's Tensor Glyph filter scales its glyph by the eigenvalues times Scale Factor, and its
// sphere glyph has radius 0.5, so Scale Factor 2 draws each fitted ellipsoid (docs/plugins.md, "ParaView").
// The tensor is not written doubled to make that factor 1: ParaView's default Scale Factor comes from the
// data's bounds, not 1, so a recipe sets it anyway, and readers of `kernel` take its eigenvalues as the
// semi-axes. `size`, the largest semi-axis, is the radius for the Point Gaussian representation's scale
// array: an isotropic splat of that radius encloses the ellipsoid.
#include <algorithm>
#include <cstdio>
#include <vector>

#include "write_atomic.hpp"
#include "write_common.hpp"
#include "egk/egk_plugin.h"

namespace {

// R diag(a, b, c) R^T, row-major: its eigenvalues are the semi-axes.
struct Tensor {
  double m[9];
};
Tensor kernel_tensor(const egk_kernel& k) {
  Tensor t{};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c)
      for (int a = 0; a < 3; ++a) t.m[3 * r + c] += k.rotation[3 * r + a] * k.axes[a] * k.rotation[3 * c + a];
  return t;
}

// The largest semi-axis, whatever the order of axes[].
double largest_axis(const egk_kernel& k) {
  return std::max(k.axes[0], std::max(k.axes[1], k.axes[2]));
}

egk_status write_vtk(egk_ensemble ensemble, const char* path, const egk_export_options* options) {
  return egk_write::write_selected_kernels(
      ensemble, path, options, [&](std::FILE* f, const std::vector<egk_kernel>& kernels) {
        const size_t n = kernels.size();
        std::fprintf(
            f, "# vtk DataFile Version 4.2\negk kernels\nASCII\nDATASET POLYDATA\nPOINTS %zu double\n", n);
        for (const egk_kernel& k : kernels)
          std::fprintf(f, "%.17g %.17g %.17g\n", k.center[0], k.center[1], k.center[2]);
        std::fprintf(f, "VERTICES %zu %zu\n", n, 2 * n);
        for (size_t i = 0; i < n; ++i) std::fprintf(f, "1 %zu\n", i);
        std::fprintf(f, "POINT_DATA %zu\nSCALARS value double 1\nLOOKUP_TABLE default\n", n);
        for (const egk_kernel& k : kernels) std::fprintf(f, "%.17g\n", k.value);
        std::fprintf(f, "SCALARS amplitude double 1\nLOOKUP_TABLE default\n");
        for (const egk_kernel& k : kernels) std::fprintf(f, "%.17g\n", k.amplitude);
        std::fprintf(f, "SCALARS coefficient double 1\nLOOKUP_TABLE default\n");
        for (const egk_kernel& k : kernels) std::fprintf(f, "%.17g\n", k.coefficient);
        std::fprintf(f, "VECTORS gradient double\n");
        for (const egk_kernel& k : kernels)
          std::fprintf(f, "%.17g %.17g %.17g\n", k.gradient[0], k.gradient[1], k.gradient[2]);
        std::fprintf(f, "TENSORS kernel double\n");
        for (const egk_kernel& k : kernels) {
          const Tensor t = kernel_tensor(k);
          for (int r = 0; r < 3; ++r)
            std::fprintf(f, "%.17g %.17g %.17g\n", t.m[3 * r], t.m[3 * r + 1], t.m[3 * r + 2]);
        }
        std::fprintf(f, "SCALARS size double 1\nLOOKUP_TABLE default\n");
        for (const egk_kernel& k : kernels) std::fprintf(f, "%.17g\n", largest_axis(k));
        return EGK_OK;
      });
}

// The same content as VTK XML (.vtu, ASCII): an UnstructuredGrid of VTK_VERTEX cells.
egk_status write_vtu(egk_ensemble ensemble, const char* path, const egk_export_options* options) {
  return egk_write::write_selected_kernels(
      ensemble, path, options, [&](std::FILE* f, const std::vector<egk_kernel>& kernels) {
        const size_t n = kernels.size();
        std::fprintf(f,
                     "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" "
                     "byte_order=\"LittleEndian\">\n"
                     "<UnstructuredGrid>\n<Piece NumberOfPoints=\"%zu\" NumberOfCells=\"%zu\">\n<Points>\n"
                     "<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n",
                     n, n);
        for (const egk_kernel& k : kernels)
          std::fprintf(f, "%.17g %.17g %.17g\n", k.center[0], k.center[1], k.center[2]);
        std::fprintf(f,
                     "</DataArray>\n</Points>\n<Cells>\n<DataArray type=\"Int64\" Name=\"connectivity\" "
                     "format=\"ascii\">\n");
        for (size_t i = 0; i < n; ++i) std::fprintf(f, "%zu\n", i);
        std::fprintf(f, "</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n");
        for (size_t i = 0; i < n; ++i) std::fprintf(f, "%zu\n", i + 1);
        std::fprintf(f, "</DataArray>\n<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n");
        for (size_t i = 0; i < n; ++i) std::fputs("1\n", f);
        std::fprintf(f,
                     "</DataArray>\n</Cells>\n<PointData Scalars=\"value\" Tensors=\"kernel\">\n"
                     "<DataArray type=\"Float64\" Name=\"value\" format=\"ascii\">\n");
        for (const egk_kernel& k : kernels) std::fprintf(f, "%.17g\n", k.value);
        std::fprintf(f, "</DataArray>\n<DataArray type=\"Float64\" Name=\"amplitude\" format=\"ascii\">\n");
        for (const egk_kernel& k : kernels) std::fprintf(f, "%.17g\n", k.amplitude);
        std::fprintf(f, "</DataArray>\n<DataArray type=\"Float64\" Name=\"coefficient\" format=\"ascii\">\n");
        for (const egk_kernel& k : kernels) std::fprintf(f, "%.17g\n", k.coefficient);
        std::fprintf(f,
                     "</DataArray>\n<DataArray type=\"Float64\" Name=\"gradient\" NumberOfComponents=\"3\" "
                     "format=\"ascii\">\n");
        for (const egk_kernel& k : kernels)
          std::fprintf(f, "%.17g %.17g %.17g\n", k.gradient[0], k.gradient[1], k.gradient[2]);
        std::fprintf(f,
                     "</DataArray>\n<DataArray type=\"Float64\" Name=\"kernel\" NumberOfComponents=\"9\" "
                     "format=\"ascii\">\n");
        for (const egk_kernel& k : kernels) {
          const Tensor t = kernel_tensor(k);
          for (int c = 0; c < 9; ++c) std::fprintf(f, "%.17g%c", t.m[c], c == 8 ? '\n' : ' ');
        }
        std::fprintf(f, "</DataArray>\n<DataArray type=\"Float64\" Name=\"size\" format=\"ascii\">\n");
        for (const egk_kernel& k : kernels) std::fprintf(f, "%.17g\n", largest_axis(k));
        std::fprintf(f, "</DataArray>\n</PointData>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n");
        return EGK_OK;
      });
}

const egk_exporter_desc kExporters[] = {{"vtu", "vtu",
                                         "VTK XML UnstructuredGrid of vertices: value, amplitude, "
                                         "coefficient, gradient, kernel tensor, size (ParaView)",
                                         write_vtu, nullptr},
                                        {"vtk", "vtk",
                                         "legacy VTK POLYDATA: value, amplitude, coefficient, gradient, a "
                                         "kernel tensor for ParaView's Tensor Glyph and a size",
                                         write_vtk, nullptr}};

}  // namespace

EGK_EXPORTER_PLUGIN("vtk_kernels", kExporters)
