// Helpers shared by the exporter plugins (header-only, public API only).
#pragma once
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

#include "egk/egk_plugin.h"
#include "write_atomic.hpp"

namespace egk_write {

// The kernels without twins (duplicate points are exported once) and ghost points, and their value range.
inline egk_status data_kernels(egk_ensemble ensemble, std::vector<egk_kernel>& kernels, double* lo = nullptr,
                               double* hi = nullptr) {
  size_t count = 0;
  egk_status status = egk_ensemble_count(ensemble, &count);
  double low = HUGE_VAL, high = -HUGE_VAL;
  for (size_t i = 0; status == EGK_OK && i < count; ++i) {
    egk_kernel k;
    k.struct_size = sizeof k;
    if ((status = egk_ensemble_get_kernel(ensemble, i, &k)) != EGK_OK ||
        (k.flags & (EGK_KERNEL_DUPLICATE | EGK_KERNEL_GHOST_POINT)))
      continue;
    low = std::min(low, k.value), high = std::max(high, k.value);
    kernels.push_back(k);
  }
  if (lo) *lo = low;
  if (hi) *hi = high;
  return status;
}

// Reports an exporter's progress through options->progress (phase EGK_PHASE_EXPORT), if the options are
// large enough to hold it (a library older than the plugin hands a smaller struct) and one is set. False
// if the callback asks to cancel: the exporter then returns EGK_ERROR_CANCELLED and writes nothing.
inline bool report_progress(const egk_export_options* options, double fraction) {
  if (options->struct_size < offsetof(egk_export_options, progress_user_data) + sizeof(void*) ||
      !options->progress)
    return true;
  return options->progress(options->progress_user_data, EGK_PHASE_EXPORT, fraction) == 0;
}

inline egk_status cancelled() {
  return egk_plugin_error(EGK_ERROR_CANCELLED, "cancelled by the progress callback");
}

// The kernels an exporter of kernels writes: data_kernels thinned by the options (every k-th, value range,
// region; see egk_export_options). lo and hi stay the whole ensemble's value range, so thinned files colour
// like the full one. INVALID_ARGUMENT if none is left.
inline egk_status selected_kernels(egk_ensemble ensemble, const egk_export_options* options,
                                   std::vector<egk_kernel>& kernels, double* lo, double* hi) {
  std::vector<egk_kernel> all;
  const egk_status status = data_kernels(ensemble, all, lo, hi);
  if (status != EGK_OK) return status;
  const std::size_t every = options->every > 1 ? options->every : 1;
  for (std::size_t n = 0; n < all.size(); n += every) {
    const egk_kernel& k = all[n];
    bool keep = k.value >= options->value_min && k.value <= options->value_max;
    for (int a = 0; a < 3; ++a)
      keep = keep && k.center[a] >= options->region_min[a] && k.center[a] <= options->region_max[a];
    if (keep) kernels.push_back(k);
  }
  // One rule for every kernel exporter: a selection that keeps no kernel is refused, and nothing is
  // written (an empty file is no valid answer for the viewers: splat tools reject an empty PLY).
  if (kernels.empty())
    return egk_plugin_error(EGK_ERROR_INVALID_ARGUMENT,
                            all.empty() ? "no kernels to write (the ensemble holds only ghost points)"
                                        : "no kernels left to write: --every, --value-range and --region "
                                          "(egk_export_options every, value_min/max, region_min/max) "
                                          "keep none of the %zu",
                            all.size());
  return EGK_OK;
}

// Writes path atomically (write_atomic.hpp, text mode) with write(file, kernels), kernels the ones
// selected_kernels keeps.
template <class Write>
egk_status write_selected_kernels(egk_ensemble ensemble, const char* path, const egk_export_options* options,
                                  Write&& write) {
  std::vector<egk_kernel> kernels;
  const egk_status status = selected_kernels(ensemble, options, kernels, nullptr, nullptr);
  if (status != EGK_OK) return status;
  return write_atomically(path, "w", [&](std::FILE* file) { return write(file, kernels); });
}

// Unit quaternion (w, x, y, z) of the kernel's rotation R (row-major). An improper R (det -1, possible for
// kernels a caller passed in) is replaced by -R, which describes the same ellipsoid. Largest-diagonal branch.
inline void kernel_quaternion(const double* rotation, double q[4]) {
  const double det = rotation[0] * (rotation[4] * rotation[8] - rotation[5] * rotation[7]) -
                     rotation[1] * (rotation[3] * rotation[8] - rotation[5] * rotation[6]) +
                     rotation[2] * (rotation[3] * rotation[7] - rotation[4] * rotation[6]);
  double r[9];
  for (int k = 0; k < 9; ++k) r[k] = det < 0.0 ? -rotation[k] : rotation[k];
  const double trace = r[0] + r[4] + r[8];
  if (trace > 0.0) {
    const double s = 2.0 * std::sqrt(1.0 + trace);
    q[0] = 0.25 * s, q[1] = (r[7] - r[5]) / s, q[2] = (r[2] - r[6]) / s, q[3] = (r[3] - r[1]) / s;
  } else if (r[0] > r[4] && r[0] > r[8]) {
    const double s = 2.0 * std::sqrt(1.0 + r[0] - r[4] - r[8]);
    q[0] = (r[7] - r[5]) / s, q[1] = 0.25 * s, q[2] = (r[1] + r[3]) / s, q[3] = (r[2] + r[6]) / s;
  } else if (r[4] > r[8]) {
    const double s = 2.0 * std::sqrt(1.0 + r[4] - r[0] - r[8]);
    q[0] = (r[2] - r[6]) / s, q[1] = (r[1] + r[3]) / s, q[2] = 0.25 * s, q[3] = (r[5] + r[7]) / s;
  } else {
    const double s = 2.0 * std::sqrt(1.0 + r[8] - r[0] - r[4]);
    q[0] = (r[3] - r[1]) / s, q[1] = (r[2] + r[6]) / s, q[2] = (r[5] + r[7]) / s, q[3] = 0.25 * s;
  }
  const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  for (int k = 0; k < 4; ++k) q[k] /= n;
}

// The library's viridis colour map (egk_viridis), sRGB in [0, 1].
inline void viridis(double t, double rgb[3]) {
  egk_viridis(t, rgb);
}

// The descriptor of a plugin of exporters only.
template <std::size_t N>
constexpr egk_plugin_desc exporter_plugin(const char* name, const egk_exporter_desc (&exporters)[N]) {
  return {EGK_PLUGIN_ABI_VERSION, name, 0, nullptr, N, exporters, sizeof(egk_plugin_desc), 0, nullptr};
}

}  // namespace egk_write

// Defines the plugin's entry symbol, whose descriptor lists the exporters (an array) under name.
#define EGK_EXPORTER_PLUGIN(name, exporters)                                               \
  extern "C" EGK_PLUGIN_EXPORT const egk_plugin_desc* egk_plugin_entry(void) {             \
    static constexpr egk_plugin_desc plugin = egk_write::exporter_plugin(name, exporters); \
    return &plugin;                                                                        \
  }
