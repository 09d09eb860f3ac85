// The defaults and range checks of every option the C API takes (egk_*_options): each *_default()
// copies one of these structs, and each call converts its options into one and calls check(), so a
// default or a limit lives here only. The fit's settings are FitSettings (pipeline.hpp), checked with its
// input by fit().
#pragma once
#include <cmath>
#include <string>

#include "types.hpp"

namespace egk {

// Worker threads asked for: 0 = the hardware's.
constexpr unsigned kMaxThreads = 4096;
unsigned worker_threads(unsigned requested);

// egk_ensemble_refine (refine.hpp).
struct RefineSettings {
  double cutoff = 1e-3;  // kernels truncated where g < cutoff * amplitude
  int max_iterations = 100;
  double outside_weight = 0.0;  // weight of the mirrored outside samples (target 0); 0 = none
  unsigned threads = 0;
};
void check(const RefineSettings& settings);

// egk_evaluate (evaluate.hpp).
struct EvalSettings {
  std::size_t grid = 64;            // points per axis over the kernel centres' box
  std::size_t dims[3] = {0, 0, 0};  // an explicit grid instead, where dims[0] != 0
  Vec3 origin = Vec3::Zero(), spacing = Vec3::Ones();
  double cutoff = 1e-3;
  unsigned threads = 0;
  bool density_only = false;  // only the kernel sums: no inside test, no linear field
};
constexpr std::size_t kMaxGridPoints = 4096;  // per axis
void check(const EvalSettings& settings);

// egk_render (render.hpp).
struct RenderSettings {
  bool composite = false;
  int width = 512, height = 512;
  double azimuth = 30.0, elevation = 20.0;  // degrees
  double zoom = 1.0;
  double extent = 0.0;  // > 0: the world length across the shorter side (overrides zoom)
  bool use_target = false;
  Vec3 target = Vec3::Zero();
  double cutoff = 1e-3;
  unsigned threads = 0;
  int sheets = 128;
  std::string transfer = "viridis";
  double opacity_length = 0.0;  // 0 = 1/64 of the kernel centres' box diagonal
  bool shading = true;
  Vec3 background = Vec3::Zero();  // rgb, clamped to [0, 1]
  double fov = 0.0;                // degrees; 0 = orthographic
  bool clip = true;                // the X-ray inside the mesh only (render with tets)
};
constexpr int kMaxImageSide = 16384;
constexpr int kMaxSheets = 100000;
void check(const RenderSettings& settings);

// egk_read_file: checked here, once, so that reader plugins can rely on them.
struct ReadSettings {
  int step = 0;               // time step of a file that holds several: 0-based, -1 = the last
  bool cell_centers = false;  // a cell field: one point per cell (true) or averaged to the points
};
void check(const ReadSettings& settings);

// egk_export_file and egk_merge_files: checked here, once, so that exporter plugins can rely on them.
struct ExportSettings {
  double voxel_size = 0.0;  // vdb: 0 = automatic
  double threshold = 1e-3;  // vdb: active where the weight exceeds it
  double cutoff = 1e-3;
  bool inside_only = true;  // vdb: only voxels inside the mesh are active
  bool gltf_instancing = false;
  bool gltf_splats = false;  // glb: KHR_gaussian_splatting points instead of ellipsoid meshes
  double value_min = -HUGE_VAL, value_max = HUGE_VAL;
  Vec3 region_min = Vec3::Constant(-HUGE_VAL), region_max = Vec3::Constant(HUGE_VAL);
  int sphere_rings = 6, sphere_segments = 8;
  double iso_level = 0.25;
};
void check(const ExportSettings& settings);

}  // namespace egk
