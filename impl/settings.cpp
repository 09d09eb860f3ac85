#include "settings.hpp"

#include <algorithm>
#include <thread>

#include "errors.hpp"

namespace egk {
namespace {

[[noreturn]] void invalid(const std::string& message) {
  throw Error(ErrorCode::InvalidArgument, "options." + message);
}

bool in_open_unit_interval(double x) {
  return x > 0.0 && x < 1.0;
}

bool finite_at_least(double x, double lowest) {
  return std::isfinite(x) && x >= lowest;
}

void check_threads(unsigned threads) {
  if (threads > kMaxThreads) invalid("threads is above " + std::to_string(kMaxThreads));
}

}  // namespace

unsigned worker_threads(unsigned requested) {
  return requested ? requested : std::max(1u, std::thread::hardware_concurrency());
}

void check(const RefineSettings& s) {
  if (!in_open_unit_interval(s.cutoff)) invalid("cutoff must be in (0, 1)");
  if (s.max_iterations < 0) invalid("max_iterations must be >= 0");
  if (!finite_at_least(s.outside_weight, 0.0)) invalid("outside_weight must be finite and >= 0");
  check_threads(s.threads);
}

void check(const EvalSettings& s) {
  if (!in_open_unit_interval(s.cutoff)) invalid("cutoff must be in (0, 1)");
  check_threads(s.threads);
  if (s.dims[0] != 0) {
    for (int a = 0; a < 3; ++a) {
      if (s.dims[a] < 1 || s.dims[a] > kMaxGridPoints) invalid("dims must each be in [1, 4096]");
      if (!(s.spacing[a] > 0.0) || !std::isfinite(s.spacing[a]) || !std::isfinite(s.origin[a]))
        invalid("spacing must be finite and > 0, origin finite");
    }
  } else if (s.grid < 2 || s.grid > kMaxGridPoints) {
    invalid("grid must be in [2, 4096]");
  }
}

void check(const RenderSettings& s) {
  if (s.composite && (s.sheets < 1 || s.sheets > kMaxSheets)) invalid("sheets must be in [1, 100000]");
  if (!finite_at_least(s.opacity_length, 0.0)) invalid("opacity_length must be finite and >= 0");
  if (s.width < 1 || s.height < 1 || s.width > kMaxImageSide || s.height > kMaxImageSide)
    invalid("width and height must be in [1, 16384]");
  if (!(s.zoom > 0.0) || !std::isfinite(s.zoom) || !std::isfinite(s.extent) || !std::isfinite(s.azimuth) ||
      !std::isfinite(s.elevation))
    invalid("zoom must be > 0; angles and extent finite");
  if (!in_open_unit_interval(s.cutoff)) invalid("cutoff must be in (0, 1)");
  if (!(s.fov >= 0.0 && s.fov < 179.0)) invalid("fov must be in [0, 179) degrees");
  if (s.use_target && !s.target.allFinite()) invalid("target must be finite");
  check_threads(s.threads);
}

void check(const ReadSettings& s) {
  if (s.step < -1) invalid("step must be a time step index >= 0, or -1 for the last");
}

void check(const ExportSettings& s) {
  if (!finite_at_least(s.voxel_size, 0.0)) invalid("voxel_size must be 0 (automatic) or a positive number");
  if (!finite_at_least(s.threshold, 0.0)) invalid("threshold must be a number >= 0");
  if (!in_open_unit_interval(s.cutoff)) invalid("cutoff must lie in (0, 1)");
  if (std::isnan(s.value_min) || std::isnan(s.value_max) || s.value_min > s.value_max)
    invalid("value_min must not exceed value_max (and neither may be NaN)");
  for (int a = 0; a < 3; ++a)
    if (std::isnan(s.region_min[a]) || std::isnan(s.region_max[a]) || s.region_min[a] > s.region_max[a])
      invalid("region_min must not exceed region_max on any axis (and neither may be NaN)");
  if (s.sphere_rings < 2 || s.sphere_rings > 64) invalid("sphere_rings must lie in 2..64");
  if (s.sphere_segments < 3 || s.sphere_segments > 128) invalid("sphere_segments must lie in 3..128");
  if (!in_open_unit_interval(s.iso_level)) invalid("iso_level must lie in (0, 1)");
  if (s.gltf_splats && s.gltf_instancing)
    invalid("gltf_splats and gltf_instancing exclude each other (splats are points, not instanced spheres)");
}

}  // namespace egk
