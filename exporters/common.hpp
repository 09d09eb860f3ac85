// Helpers shared by the exporter plugins (header-only, public API only).
#pragma once
#include <algorithm>
#include <cmath>
#include <vector>

#include "egk/egk_plugin.h"

namespace egk_exporters {

// The kernels without twins (duplicate points are exported once), and their value range.
inline egk_status data_kernels(egk_ensemble ensemble, std::vector<egk_kernel>& kernels, double* lo = nullptr,
                               double* hi = nullptr) {
  size_t count = 0;
  egk_status status = egk_ensemble_count(ensemble, &count);
  double low = HUGE_VAL, high = -HUGE_VAL;
  for (size_t i = 0; status == EGK_OK && i < count; ++i) {
    egk_kernel k;
    k.struct_size = sizeof k;
    if ((status = egk_ensemble_get_kernel(ensemble, i, &k)) != EGK_OK || (k.flags & EGK_KERNEL_DUPLICATE))
      continue;
    low = std::min(low, k.value), high = std::max(high, k.value);
    kernels.push_back(k);
  }
  if (lo) *lo = low;
  if (hi) *hi = high;
  return status;
}

// The viridis colour map (anchors at t = 0, 1/9, ..., 1), sRGB in [0, 1].
inline void viridis(double t, double rgb[3]) {
  static const double anchors[10][3] = {{68, 1, 84},    {72, 40, 120},  {62, 73, 137},  {49, 104, 142},
                                        {38, 130, 142}, {31, 158, 137}, {53, 183, 121}, {110, 206, 88},
                                        {181, 222, 43}, {253, 231, 37}};
  t = std::clamp(t, 0.0, 1.0) * 9.0;
  const int i = std::min(8, int(t));
  for (int c = 0; c < 3; ++c)
    rgb[c] = (anchors[i][c] * (1.0 - (t - i)) + anchors[i + 1][c] * (t - i)) / 255.0;
}

}  // namespace egk_exporters
