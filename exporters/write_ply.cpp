// Exporter plugin: the kernels as a 3D Gaussian-splatting PLY, in the layout of the reference
// Gaussian-splatting code, so splat viewers open it: binary little endian float32 properties
//   x y z nx ny nz f_dc_0..2 f_rest_0..44 opacity scale_0..2 rot_0..3
// with scale_j = ln sigma_j, sigma_j^2 = a_j^2 / (2 ln 4) (our kernel 0.25^q is the Gaussian with those
// standard deviations along its axes), rot = the unit quaternion (w, x, y, z) of R, normals 0,
// f_dc = (rgb - 0.5) / 0.28209479177387814 (the degree-0 spherical-harmonic constant) with rgb from the
// viridis colour map of the value over the ensemble's value range, f_rest = 0, and opacity = logit(alpha),
// alpha = amplitude * (0.05 + 0.9 t) clamped to [1e-4, 0.9999], t the normalised value. Twins (duplicate
// points) are written once; egk_export_options' thinning (every, value range, region) applies.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <vector>

#include "write_atomic.hpp"
#include "write_common.hpp"
#include "egk/egk_plugin.h"

namespace {

void put_float(std::vector<unsigned char>& out, double value) {
  const float f = float(value);
  unsigned char bytes[4];
  std::memcpy(bytes, &f, 4);  // little-endian hosts (x86_64, aarch64)
  out.insert(out.end(), bytes, bytes + 4);
}

egk_status write_ply(egk_ensemble ensemble, const char* path, const egk_export_options* options) {
  std::vector<egk_kernel> kernels;
  double lo = 0.0, hi = 0.0;
  const egk_status status = egk_write::selected_kernels(ensemble, options, kernels, &lo, &hi);
  if (status != EGK_OK) return status;
  const double span = hi > lo ? hi - lo : 1.0;
  const double sigma_factor = 1.0 / std::sqrt(2.0 * std::log(4.0));
  const double sh0 = 0.28209479177387814;
  std::vector<unsigned char> body;
  body.reserve(kernels.size() * 62 * 4);
  for (const egk_kernel& k : kernels) {
    for (int a = 0; a < 3; ++a) put_float(body, k.center[a]);
    for (int a = 0; a < 3; ++a) put_float(body, 0.0);
    const double t = (k.value - lo) / span;
    double rgb[3];
    egk_write::viridis(t, rgb);
    for (int c = 0; c < 3; ++c) put_float(body, (rgb[c] - 0.5) / sh0);
    for (int c = 0; c < 45; ++c) put_float(body, 0.0);
    const double alpha = std::clamp(k.amplitude * (0.05 + 0.9 * t), 1e-4, 0.9999);
    put_float(body, std::log(alpha / (1.0 - alpha)));
    for (int a = 0; a < 3; ++a) put_float(body, std::log(k.axes[a] * sigma_factor));
    double q[4];
    egk_write::kernel_quaternion(k.rotation, q);
    for (int c = 0; c < 4; ++c) put_float(body, q[c]);
  }
  return egk_write::write_atomically(path, "wb", [&](std::FILE* file) {
    std::fprintf(file, "ply\nformat binary_little_endian 1.0\nelement vertex %zu\n", kernels.size());
    const char* const names[] = {"x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2"};
    for (const char* name : names) std::fprintf(file, "property float %s\n", name);
    for (int c = 0; c < 45; ++c) std::fprintf(file, "property float f_rest_%d\n", c);
    std::fprintf(file, "property float opacity\n");
    for (int a = 0; a < 3; ++a) std::fprintf(file, "property float scale_%d\n", a);
    for (int c = 0; c < 4; ++c) std::fprintf(file, "property float rot_%d\n", c);
    std::fprintf(file, "end_header\n");
    std::fwrite(body.data(), 1, body.size(), file);
    return EGK_OK;
  });
}

const egk_exporter_desc kExporters[] = {
    {"ply", "ply", "3D Gaussian-splatting PLY (reference layout) for splat viewers", write_ply, nullptr}};

}  // namespace

EGK_EXPORTER_PLUGIN("ply_3dgs", kExporters)
