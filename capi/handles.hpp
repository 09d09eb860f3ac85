// What the opaque C handles hold. Private to the library (capi/ and plugins/loader).
#pragma once
#include <memory>
#include <vector>

#include "../impl/evaluate.hpp"
#include "../impl/pipeline.hpp"
#include "../impl/ray_domain.hpp"
#include "../impl/render.hpp"
#include "egk/egk.h"

struct egk_context_t {
  // Points and values either borrowed (pointers into the caller's arrays) or owned (copied below).
  const double* x = nullptr;
  const double* y = nullptr;
  const double* z = nullptr;
  std::size_t count = 0;
  std::size_t stride = sizeof(double);
  std::vector<double> owned_points;  // x..., y..., z... when copied

  const double* values = nullptr;
  std::size_t value_stride = sizeof(double);
  std::vector<double> owned_values;

  const std::int64_t* tets = nullptr;
  std::size_t tet_count = 0;
  std::vector<std::int64_t> owned_tets;

  std::size_t nx = 0, ny = 0, nz = 0;

  const unsigned char* ghost_flags = nullptr;  // borrowed or owned_ghost_flags.data(); NULL = none
  std::size_t ghost_stride = 1;
  std::vector<unsigned char> owned_ghost_flags;
};

struct egk_ensemble_t {
  egk::FitResult result;
  // Its mesh's boundary for the clipped X-ray: the centres and tetrahedra do not change after the fit.
  std::unique_ptr<egk::BoundaryCache> boundary = std::make_unique<egk::BoundaryCache>();
  egk_method method = EGK_METHOD_LM;
  egk_energy energy = EGK_ENERGY_DEFAULT;
};

struct egk_volume_t {
  egk::Volume volume;
  bool density_only = false;  // inside and linear were not computed
  egk::VolumeStats stats;
  double seconds = 0.0;
};

struct egk_image_t {
  egk::RenderedImage rendered;
  double seconds = 0.0;
};
