// The extern "C" layer: check handles and arguments, call the C++ core, fence every exception.
#include <sys/stat.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <memory>
#include <thread>
#include <limits>
#include <mutex>
#include <unordered_map>

#include "../plugins/loader.hpp"
#include "egk/egk_plugin.h"
#include "../impl/output_file.hpp"
#include "../impl/refine.hpp"
#include "../impl/transfer.hpp"
#include "handles.hpp"
#include "status.hpp"

using egk::capi::fail;
using egk::capi::fenced;

// The numbers the C ABI pins must match the core's.
static_assert(EGK_KERNEL_DUPLICATE == egk::kFlagDuplicate &&
              EGK_KERNEL_PCA_FALLBACK == egk::kFlagPcaFallback && EGK_KERNEL_BOUNDED == egk::kFlagBounded &&
              EGK_KERNEL_DEGENERATE == egk::kFlagDegenerate && EGK_KERNEL_BOUNDARY == egk::kFlagBoundary &&
              EGK_KERNEL_FAR_GUIDE == egk::kFlagFarGuide && EGK_KERNEL_GHOST_POINT == egk::kFlagGhostPoint);

namespace {

// Live handles and their kinds: a released pointer, a foreign one or a handle of another kind (an
// ensemble passed as a context) is refused instead of dereferenced. The kind is the address of a
// per-type tag.
template <class Handle>
const char kHandleKind = 0;

std::mutex handle_mutex;
std::unordered_map<const void*, const void*> live_handles;  // handle -> &kHandleKind<its type>

template <class Handle>
void register_handle(const Handle* handle) {
  std::lock_guard<std::mutex> lock(handle_mutex);
  live_handles[handle] = &kHandleKind<Handle>;
}
template <class Handle>
bool unregister_handle(const Handle* handle) {
  std::lock_guard<std::mutex> lock(handle_mutex);
  const auto found = live_handles.find(handle);
  if (found == live_handles.end() || found->second != &kHandleKind<Handle>) return false;
  live_handles.erase(found);
  return true;
}
template <class Handle>
bool is_live(const Handle* handle) {
  std::lock_guard<std::mutex> lock(handle_mutex);
  const auto found = live_handles.find(handle);
  return found != live_handles.end() && found->second == &kHandleKind<Handle>;
}

template <class Handle>
egk_status check_handle(const Handle* handle, const char* what) {
  if (!handle) return fail(EGK_ERROR_NULL_POINTER, std::string(what) + " is NULL");
  if (!is_live(handle))
    return fail(EGK_ERROR_INVALID_ARGUMENT,
                std::string(what) + " is not a live " + what + " handle (released, or another kind?)");
  return EGK_OK;
}

// The integer a C caller stored in an enum-typed field or argument. C allows any int there; reading an
// out-of-range value through the C++ enum type is undefined (UBSan: invalid enum load), so checks read
// the bits.
template <class Enum>
int enum_bits(const Enum& value) {
  static_assert(sizeof(Enum) == sizeof(int), "C enums are int-sized on the supported ABIs");
  int bits;
  std::memcpy(&bits, &value, sizeof bits);
  return bits;
}

// Zeroes an output struct after its struct_size (padding included) before the fields are filled.
template <class Struct>
void zero_after_size(Struct* out) {
  std::memset(reinterpret_cast<char*>(out) + sizeof out->struct_size, 0,
              sizeof(Struct) - sizeof out->struct_size);
}

egk_status check_struct(const void* options, std::size_t given, std::size_t expected, const char* name) {
  if (!options) return fail(EGK_ERROR_NULL_POINTER, std::string(name) + " is NULL");
  if (given != expected)
    return fail(EGK_ERROR_STRUCT_SIZE, std::string(name) + ".struct_size is " + std::to_string(given) +
                                           ", this library expects " + std::to_string(expected) +
                                           " (use the _default() function)");
  return EGK_OK;
}

// Optional option structs: NULL means the defaults; a given struct must have a known struct_size.
template <class Options>
egk_status options_or_defaults(const Options*& options, Options& defaults,
                               egk_status (*make_defaults)(Options*)) {
  make_defaults(&defaults);
  if (!options) options = &defaults;
  return check_struct(options, options->struct_size, sizeof(Options), "options");
}

#define EGK_TRY(expression)                        \
  do {                                             \
    const egk_status egk_status_ = (expression);   \
    if (egk_status_ != EGK_OK) return egk_status_; \
  } while (0)

// count * factor, or false where the product does not fit a size_t (nor the address space: arrays
// larger than PTRDIFF_MAX bytes cannot exist).
bool checked_product(std::size_t count, std::size_t factor, std::size_t& product) {
  if (factor != 0 && count > std::size_t(PTRDIFF_MAX) / factor) return false;
  product = count * factor;
  return true;
}

egk_status too_large(const char* what, std::size_t count, std::size_t bytes_each) {
  return fail(EGK_ERROR_INVALID_ARGUMENT, std::string(what) + ": count " + std::to_string(count) + " x " +
                                              std::to_string(bytes_each) +
                                              " bytes is beyond the address space");
}

// Element i of a strided array of doubles (stride in bytes).
double strided(const double* base, std::size_t i, std::size_t stride) {
  return *reinterpret_cast<const double*>(reinterpret_cast<const char*>(base) + i * stride);
}

egk::FitInput gather_input(const egk_context_t& context) {
  egk::FitInput input;
  input.points.resize(context.count);
  const std::size_t stride = context.stride;
  for (std::size_t i = 0; i < context.count; ++i)
    input.points[i] = egk::Vec3(strided(context.x, i, stride), strided(context.y, i, stride),
                                strided(context.z, i, stride));
  if (context.values) {
    input.values.resize(context.count);
    for (std::size_t i = 0; i < context.count; ++i)
      input.values[i] = strided(context.values, i, context.value_stride);
  }
  input.cells.resize(context.tet_count);
  for (std::size_t t = 0; t < context.tet_count; ++t)
    for (int v = 0; v < 4; ++v) input.cells[t][v] = context.tets[4 * t + v];
  input.nx = context.nx;
  input.ny = context.ny;
  input.nz = context.nz;
  if (context.ghost_flags) {
    input.ghost_points.resize(context.count);
    for (std::size_t i = 0; i < context.count; ++i)
      input.ghost_points[i] = context.ghost_flags[i * context.ghost_stride] != 0;
  }
  return input;
}

// Twins (later copies of a duplicated point) count once in evaluation, rendering and export; ghost
// points not at all.
std::vector<char> twin_mask(const egk::FitResult& result) {
  std::vector<char> twins(result.kernels.size());
  for (std::size_t i = 0; i < twins.size(); ++i)
    twins[i] = (result.kernels[i].flags & (egk::kFlagDuplicate | egk::kFlagGhostPoint)) != 0;
  return twins;
}

unsigned worker_threads(unsigned requested) {
  return requested ? requested : std::max(1u, std::thread::hardware_concurrency());
}

void clear_cells(egk_context_t& context) {
  context.tets = nullptr;
  context.tet_count = 0;
  context.owned_tets.clear();
  context.nx = context.ny = context.nz = 0;
}

// Every export option is checked here, once, so that the exporter plugins can rely on them.
egk_status check_export_options(const egk_export_options& o) {
  auto bad = [](const std::string& message) {
    return fail(EGK_ERROR_INVALID_ARGUMENT, "options." + message);
  };
  if (!(std::isfinite(o.voxel_size) && o.voxel_size >= 0.0))
    return bad("voxel_size must be 0 (automatic) or a positive number");
  if (!(std::isfinite(o.threshold) && o.threshold >= 0.0)) return bad("threshold must be a number >= 0");
  if (!(o.cutoff > 0.0 && o.cutoff < 1.0)) return bad("cutoff must lie in (0, 1)");
  if (o.inside_only != 0 && o.inside_only != 1) return bad("inside_only must be 0 or 1");
  if (o.gltf_instancing != 0 && o.gltf_instancing != 1) return bad("gltf_instancing must be 0 or 1");
  if (std::isnan(o.value_min) || std::isnan(o.value_max) || o.value_min > o.value_max)
    return bad("value_min must not exceed value_max (and neither may be NaN)");
  for (int a = 0; a < 3; ++a)
    if (std::isnan(o.region_min[a]) || std::isnan(o.region_max[a]) || o.region_min[a] > o.region_max[a])
      return bad("region_min must not exceed region_max on any axis (and neither may be NaN)");
  if (o.sphere_rings < 2 || o.sphere_rings > 64) return bad("sphere_rings must lie in 2..64");
  if (o.sphere_segments < 3 || o.sphere_segments > 128) return bad("sphere_segments must lie in 3..128");
  if (!(o.iso_level > 0.0 && o.iso_level < 1.0)) return bad("iso_level must lie in (0, 1)");
  return EGK_OK;
}

// One array with an entry per point (values, ghost flags): borrowed (pointer and byte stride kept) or
// copied (packed into `owned`). Checked first, so a refused call changes nothing.
template <class T>
egk_status set_point_array(const egk_context_t& context, const T* data, std::size_t count,
                           std::size_t stride_bytes, egk_array_mode mode, const char* what, const T*& pointer,
                           std::size_t& stride, std::vector<T>& owned) {
  if (count != context.count)
    return fail(EGK_ERROR_INVALID_ARGUMENT, std::string(what) + ": count " + std::to_string(count) +
                                                " differs from the point count " +
                                                std::to_string(context.count));
  if (count > 0 && !data) return fail(EGK_ERROR_NULL_POINTER, std::string(what) + " is NULL");
  if (enum_bits(mode) != EGK_ARRAY_BORROW && enum_bits(mode) != EGK_ARRAY_COPY)
    return fail(EGK_ERROR_INVALID_ARGUMENT, "mode must be EGK_ARRAY_BORROW or EGK_ARRAY_COPY");
  const std::size_t step = stride_bytes ? stride_bytes : sizeof(T);
  if (step % alignof(T) != 0)
    return fail(EGK_ERROR_INVALID_ARGUMENT,
                "stride_bytes must be a multiple of " + std::to_string(alignof(T)) + " for " + what);
  std::size_t span = 0;
  if (!checked_product(count, step, span)) return too_large(what, count, step);
  const auto* bytes = reinterpret_cast<const char*>(data);
  if (mode == EGK_ARRAY_COPY) {
    std::vector<T> copy(count);
    for (std::size_t i = 0; i < count; ++i) copy[i] = *reinterpret_cast<const T*>(bytes + i * step);
    owned.swap(copy);
    pointer = owned.data();
    stride = sizeof(T);
  } else {
    owned.clear();
    pointer = data;
    stride = step;
  }
  return EGK_OK;
}

}  // namespace

extern "C" {

egk_status egk_context_create(egk_context* out_context) {
  if (out_context) *out_context = nullptr;  // no partial output: NULL unless the call succeeds
  return fenced([&] {
    if (!out_context) return fail(EGK_ERROR_NULL_POINTER, "out_context is NULL");
    auto* context = new egk_context_t();
    register_handle(context);
    *out_context = context;
    return EGK_OK;
  });
}

void egk_context_release(egk_context context) {
  if (context && unregister_handle(context)) delete context;
}

egk_status egk_context_set_points(egk_context context, const double* x, const double* y, const double* z,
                                  size_t count, size_t stride_bytes, egk_array_mode mode) {
  return fenced([&] {
    EGK_TRY(check_handle(context, "context"));
    if (count > 0 && (!x || !y || !z)) return fail(EGK_ERROR_NULL_POINTER, "x, y or z is NULL");
    if (enum_bits(mode) != EGK_ARRAY_BORROW && enum_bits(mode) != EGK_ARRAY_COPY)
      return fail(EGK_ERROR_INVALID_ARGUMENT, "mode must be EGK_ARRAY_BORROW or EGK_ARRAY_COPY");
    const std::size_t stride = stride_bytes ? stride_bytes : sizeof(double);
    if (stride % alignof(double) != 0)
      return fail(EGK_ERROR_INVALID_ARGUMENT, "stride_bytes must be a multiple of sizeof(double)");
    std::size_t span = 0, copied = 0;
    if (!checked_product(count, stride, span)) return too_large("points", count, stride);
    if (!checked_product(count, 3 * sizeof(double), copied))
      return too_large("points", count, 3 * sizeof(double));
    std::vector<double> owned;
    if (mode == EGK_ARRAY_COPY) {
      owned.resize(3 * count);
      for (std::size_t i = 0; i < count; ++i) {
        owned[i] = strided(x, i, stride);
        owned[count + i] = strided(y, i, stride);
        owned[2 * count + i] = strided(z, i, stride);
      }
    }
    context->owned_points.swap(owned);
    if (mode == EGK_ARRAY_COPY) {
      context->x = context->owned_points.data();
      context->y = context->x + count;
      context->z = context->y + count;
      context->stride = sizeof(double);
    } else {
      context->x = x;
      context->y = y;
      context->z = z;
      context->stride = stride;
    }
    context->count = count;
    context->values = nullptr;
    context->owned_values.clear();
    context->ghost_flags = nullptr;
    context->owned_ghost_flags.clear();
    clear_cells(*context);
    return EGK_OK;
  });
}

egk_status egk_context_set_values(egk_context context, const double* values, size_t count,
                                  size_t stride_bytes, egk_array_mode mode) {
  return fenced([&] {
    EGK_TRY(check_handle(context, "context"));
    return set_point_array(*context, values, count, stride_bytes, mode, "values", context->values,
                           context->value_stride, context->owned_values);
  });
}

egk_status egk_context_set_ghost_points(egk_context context, const unsigned char* flags, size_t count,
                                        size_t stride_bytes, egk_array_mode mode) {
  return fenced([&] {
    EGK_TRY(check_handle(context, "context"));
    return set_point_array(*context, flags, count, stride_bytes, mode, "ghost flags", context->ghost_flags,
                           context->ghost_stride, context->owned_ghost_flags);
  });
}

egk_status egk_context_set_tetrahedra(egk_context context, const int64_t* indices, size_t tet_count,
                                      egk_array_mode mode) {
  return fenced([&] {
    EGK_TRY(check_handle(context, "context"));
    if (tet_count > 0 && !indices) return fail(EGK_ERROR_NULL_POINTER, "indices is NULL");
    if (enum_bits(mode) != EGK_ARRAY_BORROW && enum_bits(mode) != EGK_ARRAY_COPY)
      return fail(EGK_ERROR_INVALID_ARGUMENT, "mode must be EGK_ARRAY_BORROW or EGK_ARRAY_COPY");
    std::size_t bytes = 0;
    if (!checked_product(tet_count, 4 * sizeof(std::int64_t), bytes))
      return too_large("tetrahedra", tet_count, 4 * sizeof(std::int64_t));
    for (std::size_t k = 0; k < 4 * tet_count; ++k)
      if (indices[k] < 0 || std::size_t(indices[k]) >= context->count)
        return fail(EGK_ERROR_OUT_OF_RANGE, "tetrahedron " + std::to_string(k / 4) + " has vertex index " +
                                                std::to_string(indices[k]) + " outside [0, " +
                                                std::to_string(context->count) + ")");
    std::vector<std::int64_t> owned;
    if (mode == EGK_ARRAY_COPY) owned.assign(indices, indices + 4 * tet_count);
    clear_cells(*context);
    context->owned_tets.swap(owned);
    context->tets = mode == EGK_ARRAY_COPY ? context->owned_tets.data() : indices;
    context->tet_count = tet_count;
    return EGK_OK;
  });
}

egk_status egk_context_set_structured(egk_context context, size_t nx, size_t ny, size_t nz) {
  return fenced([&] {
    EGK_TRY(check_handle(context, "context"));
    if (nx < 2 || ny < 2 || nz < 2)
      return fail(EGK_ERROR_INVALID_ARGUMENT, "structured dimensions must each be >= 2");
    if ((unsigned __int128)nx * ny * nz != context->count)  // 128 bits: the product cannot wrap
      return fail(EGK_ERROR_INVALID_ARGUMENT,
                  "structured dimensions " + std::to_string(nx) + "x" + std::to_string(ny) + "x" +
                      std::to_string(nz) + " do not match the point count " + std::to_string(context->count));
    clear_cells(*context);
    context->nx = nx;
    context->ny = ny;
    context->nz = nz;
    return EGK_OK;
  });
}

egk_status egk_context_get_info(egk_context context, size_t* point_count, int* has_values, int* has_cells) {
  return fenced([&] {
    EGK_TRY(check_handle(context, "context"));
    if (point_count) *point_count = context->count;
    if (has_values) *has_values = context->values != nullptr;
    if (has_cells) *has_cells = context->tet_count > 0 || context->nx > 0;
    return EGK_OK;
  });
}

egk_status egk_fit_options_default(egk_fit_options* options) {
  if (!options) return fail(EGK_ERROR_NULL_POINTER, "options is NULL");
  const egk::FitSettings defaults;
  *options = egk_fit_options{};
  options->struct_size = sizeof(egk_fit_options);
  options->method = EGK_METHOD_LM;
  options->energy = EGK_ENERGY_DEFAULT;
  options->topology = EGK_TOPOLOGY_AUTO;
  options->threads = 0;
  options->far_factor = defaults.far_factor;
  options->axis_bound = defaults.axis_bound;
  options->penalty = defaults.penalty;
  options->tolerance = defaults.tolerance;
  options->max_iterations = defaults.max_iterations;
  options->restarts = defaults.restarts;
  return EGK_OK;
}

egk_status egk_fit(egk_context context, const egk_fit_options* options, egk_ensemble* out_ensemble) {
  if (out_ensemble) *out_ensemble = nullptr;  // no partial output: NULL unless the call succeeds
  return fenced([&] {
    EGK_TRY(check_handle(context, "context"));
    egk_fit_options defaults;
    EGK_TRY(options_or_defaults(options, defaults, egk_fit_options_default));
    if (!out_ensemble) return fail(EGK_ERROR_NULL_POINTER, "out_ensemble is NULL");
    if (unsigned(enum_bits(options->method)) > EGK_METHOD_ISOTROPIC)
      return fail(EGK_ERROR_INVALID_ARGUMENT, "options.method is not an egk_method");
    if (unsigned(enum_bits(options->energy)) > EGK_ENERGY_PAPER)
      return fail(EGK_ERROR_INVALID_ARGUMENT, "options.energy is not an egk_energy");
    if (unsigned(enum_bits(options->topology)) > EGK_TOPOLOGY_CELLS)
      return fail(EGK_ERROR_INVALID_ARGUMENT, "options.topology is not an egk_topology");
    if (options->threads > 4096) return fail(EGK_ERROR_INVALID_ARGUMENT, "options.threads is above 4096");

    egk::FitSettings settings;
    settings.method = static_cast<egk::Method>(options->method);
    settings.energy = static_cast<egk::EnergyKind>(options->energy);
    settings.topology = static_cast<egk::Topology>(options->topology);
    settings.threads = options->threads;
    settings.far_factor = options->far_factor;
    settings.axis_bound = options->axis_bound;
    settings.penalty = options->penalty;
    settings.tolerance = options->tolerance;
    settings.max_iterations = options->max_iterations;
    settings.restarts = options->restarts;
    if (options->ghosts != 0 && options->ghosts != 1)
      return fail(EGK_ERROR_INVALID_ARGUMENT, "options.ghosts must be 0 or 1");
    settings.ghosts = options->ghosts == 1;
    // The warm-start kernels are copied: the progress callback may release that ensemble mid-fit.
    std::vector<egk::Kernel> warm_kernels;
    if (options->warm_start) {
      EGK_TRY(check_handle(options->warm_start, "options.warm_start"));
      warm_kernels = options->warm_start->result.kernels;
      settings.warm_start = &warm_kernels;
    }
    if (options->progress) {
      const egk_progress_callback callback = options->progress;
      void* user = options->progress_user_data;
      settings.progress = [callback, user](egk::Phase phase, double fraction) {
        return callback(user, static_cast<egk_phase>(phase), fraction) == 0;
      };
    }
    auto ensemble = std::make_unique<egk_ensemble_t>();
    ensemble->method = options->method;  // before the fit: its callback may free the caller's options
    ensemble->energy = options->energy;
    ensemble->result = egk::fit(gather_input(*context), settings);
    register_handle(ensemble.get());
    *out_ensemble = ensemble.release();
    return EGK_OK;
  });
}

void egk_ensemble_release(egk_ensemble ensemble) {
  if (ensemble && unregister_handle(ensemble)) delete ensemble;
}

egk_status egk_ensemble_count(egk_ensemble ensemble, size_t* out_count) {
  return fenced([&] {
    EGK_TRY(check_handle(ensemble, "ensemble"));
    if (!out_count) return fail(EGK_ERROR_NULL_POINTER, "out_count is NULL");
    *out_count = ensemble->result.kernels.size();
    return EGK_OK;
  });
}

egk_status egk_ensemble_get_kernel(egk_ensemble ensemble, size_t index, egk_kernel* out) {
  return fenced([&] {
    EGK_TRY(check_handle(ensemble, "ensemble"));
    EGK_TRY(check_struct(out, out ? out->struct_size : 0, sizeof(egk_kernel), "kernel"));
    const auto& kernels = ensemble->result.kernels;
    if (index >= kernels.size())
      return fail(EGK_ERROR_OUT_OF_RANGE,
                  "kernel index " + std::to_string(index) + " >= count " + std::to_string(kernels.size()));
    const egk::Kernel& k = kernels[index];
    const egk::Mat3 quadric = egk::quadric_of(k);
    zero_after_size(out);  // padding too: no stale bytes reach the caller
    for (int r = 0; r < 3; ++r) {
      out->center[r] = k.center[r];
      out->axes[r] = k.axes[r];
      for (int c = 0; c < 3; ++c) {
        out->rotation[3 * r + c] = k.rotation(r, c);
        out->quadric[3 * r + c] = quadric(r, c);
      }
    }
    out->value = k.value;
    out->energy = k.energy;
    out->initial_energy = k.initial_energy;
    out->paper_energy = k.paper_energy;
    out->guide_radius = k.guide_radius;
    out->guide_count = k.guide_count;
    out->iterations = k.iterations;
    out->flags = k.flags;
    out->amplitude = k.amplitude;
    return EGK_OK;
  });
}

egk_status egk_ensemble_get_stats(egk_ensemble ensemble, egk_fit_stats* out) {
  return fenced([&] {
    EGK_TRY(check_handle(ensemble, "ensemble"));
    EGK_TRY(check_struct(out, out ? out->struct_size : 0, sizeof(egk_fit_stats), "stats"));
    zero_after_size(out);  // no stale padding bytes reach the caller
    const egk::FitStats& s = ensemble->result.stats;
    out->points = s.points;
    out->unique_points = s.unique_points;
    out->tetrahedra = s.tetrahedra;
    out->topology = static_cast<egk_topology>(s.topology);
    out->method = ensemble->method;
    out->energy = ensemble->energy;
    out->threads = s.threads;
    out->seconds_triangulate = s.seconds_triangulate;
    out->seconds_guides = s.seconds_guides;
    out->seconds_fit = s.seconds_fit;
    out->seconds_total = s.seconds_total;
    out->energy_mean = s.energy_mean;
    out->energy_median = s.energy_median;
    out->paper_energy_mean = s.paper_energy_mean;
    out->initial_energy_mean = s.initial_energy_mean;
    out->fallbacks = s.fallbacks;
    out->degenerate = s.degenerate;
    out->bounded = s.bounded;
    out->boundary = s.boundary;
    out->far_guides = s.far_guides;
    out->ghosts = s.ghosts;
    out->ghost_points = s.ghost_points;
    out->iterations = s.iterations;
    out->refined = ensemble->refined;
    return EGK_OK;
  });
}

egk_status egk_ensemble_from_kernels(egk_context context, const egk_fit_options* options,
                                     const egk_kernel* kernels, size_t count, egk_ensemble* out_ensemble) {
  if (out_ensemble) *out_ensemble = nullptr;  // no partial output: NULL unless the call succeeds
  return fenced([&] {
    EGK_TRY(check_handle(context, "context"));
    egk_fit_options defaults;
    EGK_TRY(options_or_defaults(options, defaults, egk_fit_options_default));
    if (!out_ensemble) return fail(EGK_ERROR_NULL_POINTER, "out_ensemble is NULL");
    if (count > 0 && !kernels) return fail(EGK_ERROR_NULL_POINTER, "kernels is NULL");
    std::size_t bytes = 0;
    if (!checked_product(count, sizeof(egk_kernel), bytes))
      return too_large("kernels", count, sizeof(egk_kernel));
    if (unsigned(enum_bits(options->topology)) > EGK_TOPOLOGY_CELLS)
      return fail(EGK_ERROR_INVALID_ARGUMENT, "options.topology is not an egk_topology");
    std::vector<egk::Kernel> given(count);
    bool refined = false;
    for (std::size_t i = 0; i < count; ++i) {
      const egk_kernel& k = kernels[i];
      EGK_TRY(check_struct(&k, k.struct_size, sizeof(egk_kernel), "kernel"));
      egk::Kernel& g = given[i];
      for (int r = 0; r < 3; ++r) {
        g.center[r] = k.center[r];
        g.axes[r] = k.axes[r];
        for (int c = 0; c < 3; ++c) g.rotation(r, c) = k.rotation[3 * r + c];
      }
      g.value = k.value;
      g.amplitude = k.amplitude;
      g.energy = k.energy;
      g.initial_energy = k.initial_energy;
      g.paper_energy = k.paper_energy;
      g.guide_radius = k.guide_radius;
      g.guide_count = k.guide_count;
      g.flags = k.flags;
      g.iterations = k.iterations;
      refined = refined || k.amplitude != 1.0;
    }
    egk::FitSettings settings;
    settings.topology = static_cast<egk::Topology>(options->topology);
    settings.threads = options->threads;
    auto ensemble = std::make_unique<egk_ensemble_t>();
    ensemble->result = egk::with_kernels(gather_input(*context), settings, std::move(given));
    ensemble->refined = refined;
    register_handle(ensemble.get());
    *out_ensemble = ensemble.release();
    return EGK_OK;
  });
}

egk_status egk_ensemble_set_values(egk_ensemble ensemble, const double* values, size_t count,
                                   size_t stride_bytes) {
  return fenced([&] {
    EGK_TRY(check_handle(ensemble, "ensemble"));
    auto& kernels = ensemble->result.kernels;
    if (count != kernels.size())
      return fail(EGK_ERROR_INVALID_ARGUMENT, "values: count " + std::to_string(count) +
                                                  " differs from the kernel count " +
                                                  std::to_string(kernels.size()));
    if (count > 0 && !values) return fail(EGK_ERROR_NULL_POINTER, "values is NULL");
    const std::size_t stride = stride_bytes ? stride_bytes : sizeof(double);
    if (stride % alignof(double) != 0)
      return fail(EGK_ERROR_INVALID_ARGUMENT, "stride_bytes must be a multiple of sizeof(double)");
    for (std::size_t i = 0; i < count; ++i)
      if (!std::isfinite(strided(values, i, stride)))
        return fail(EGK_ERROR_NONFINITE, "value " + std::to_string(i) + " is NaN or infinite");
    for (std::size_t i = 0; i < count; ++i) kernels[i].value = strided(values, i, stride);
    return EGK_OK;
  });
}

egk_status egk_refine_options_default(egk_refine_options* options) {
  if (!options) return fail(EGK_ERROR_NULL_POINTER, "options is NULL");
  *options = egk_refine_options{};
  options->struct_size = sizeof(egk_refine_options);
  options->cutoff = 1e-3;
  options->max_iterations = 100;
  options->outside_weight = 0.0;
  return EGK_OK;
}

egk_status egk_ensemble_refine(egk_ensemble ensemble, const egk_refine_options* options,
                               egk_refine_stats* out) {
  return fenced([&] {
    EGK_TRY(check_handle(ensemble, "ensemble"));
    egk_refine_options defaults;
    EGK_TRY(options_or_defaults(options, defaults, egk_refine_options_default));
    if (out) EGK_TRY(check_struct(out, out->struct_size, sizeof(egk_refine_stats), "stats"));
    if (!(options->cutoff > 0.0 && options->cutoff < 1.0))
      return fail(EGK_ERROR_INVALID_ARGUMENT, "options.cutoff must be in (0, 1)");
    if (options->max_iterations < 0)
      return fail(EGK_ERROR_INVALID_ARGUMENT, "options.max_iterations must be >= 0");
    if (!(options->outside_weight >= 0.0) || !std::isfinite(options->outside_weight))
      return fail(EGK_ERROR_INVALID_ARGUMENT, "options.outside_weight must be finite and >= 0");
    auto& result = ensemble->result;
    const std::vector<char> twins = twin_mask(result);
    for (auto& k : result.kernels) k.amplitude = 1.0;
    const egk::RefineStats stats =
        egk::refine_amplitudes(result.kernels, twins, result.tets, options->cutoff, options->max_iterations,
                               worker_threads(options->threads), options->outside_weight);
    for (std::size_t i = 0; i < result.kernels.size(); ++i)
      result.kernels[i].amplitude = result.kernels[result.representative[i]].amplitude;
    ensemble->refined = true;
    if (out) {
      out->samples = stats.samples;
      out->iterations = stats.iterations;
      out->rms_before = stats.rms_before;
      out->rms_after = stats.rms_after;
      out->min_amplitude = stats.min_amplitude;
      out->max_amplitude = stats.max_amplitude;
    }
    return EGK_OK;
  });
}

egk_status egk_eval_options_default(egk_eval_options* options) {
  if (!options) return fail(EGK_ERROR_NULL_POINTER, "options is NULL");
  *options = egk_eval_options{};
  options->struct_size = sizeof(egk_eval_options);
  options->grid = 64;
  options->cutoff = 1e-3;
  return EGK_OK;
}

egk_status egk_evaluate(egk_ensemble ensemble, const egk_eval_options* options, egk_volume* out_volume) {
  if (out_volume) *out_volume = nullptr;  // no partial output: NULL unless the call succeeds
  return fenced([&] {
    EGK_TRY(check_handle(ensemble, "ensemble"));
    egk_eval_options defaults;
    EGK_TRY(options_or_defaults(options, defaults, egk_eval_options_default));
    if (!out_volume) return fail(EGK_ERROR_NULL_POINTER, "out_volume is NULL");
    if (!(options->cutoff > 0.0 && options->cutoff < 1.0))
      return fail(EGK_ERROR_INVALID_ARGUMENT, "options.cutoff must be in (0, 1)");
    const auto start = std::chrono::steady_clock::now();
    const auto& result = ensemble->result;
    std::vector<egk::Vec3> centers(result.kernels.size());
    std::vector<double> values(result.kernels.size());
    for (std::size_t i = 0; i < centers.size(); ++i) {
      centers[i] = result.kernels[i].center;
      values[i] = result.kernels[i].value;
    }
    auto volume = std::make_unique<egk_volume_t>();
    egk::Grid& grid = volume->volume.grid;
    if (options->dims[0] != 0) {
      for (int a = 0; a < 3; ++a) {
        if (options->dims[a] < 1 || options->dims[a] > 4096)
          return fail(EGK_ERROR_INVALID_ARGUMENT, "options.dims must each be in [1, 4096]");
        if (!(options->spacing[a] > 0.0) || !std::isfinite(options->spacing[a]) ||
            !std::isfinite(options->origin[a]))
          return fail(EGK_ERROR_INVALID_ARGUMENT, "options.spacing must be finite and > 0, origin finite");
        grid.dims[a] = options->dims[a];
        grid.origin[a] = options->origin[a];
        grid.spacing[a] = options->spacing[a];
      }
    } else {
      if (options->grid < 2 || options->grid > 4096)
        return fail(EGK_ERROR_INVALID_ARGUMENT, "options.grid must be in [2, 4096]");
      grid = egk::grid_over_bounds(centers, options->grid);
    }
    const unsigned threads = worker_threads(options->threads);
    if (options->density_only != 0 && options->density_only != 1)
      return fail(EGK_ERROR_INVALID_ARGUMENT, "options.density_only must be 0 or 1");
    egk::splat_kernels(result.kernels, twin_mask(result), options->cutoff, threads, volume->volume);
    volume->density_only = options->density_only == 1;
    if (volume->density_only) {
      const double nan = std::numeric_limits<double>::quiet_NaN();
      volume->stats = egk::VolumeStats{0, nan, nan, nan, nan, nan};
    } else {
      egk::mark_inside(centers, values, result.tets, threads, volume->volume);
      volume->stats = egk::volume_stats(volume->volume);
    }
    volume->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    register_handle(volume.get());
    *out_volume = volume.release();
    return EGK_OK;
  });
}

egk_status egk_volume_get_stats(egk_volume volume, egk_eval_stats* out) {
  return fenced([&] {
    EGK_TRY(check_handle(volume, "volume"));
    EGK_TRY(check_struct(out, out ? out->struct_size : 0, sizeof(egk_eval_stats), "stats"));
    zero_after_size(out);  // no stale padding bytes reach the caller
    const egk::Grid& grid = volume->volume.grid;
    for (int a = 0; a < 3; ++a) {
      out->dims[a] = grid.dims[a];
      out->origin[a] = grid.origin[a];
      out->spacing[a] = grid.spacing[a];
    }
    const egk::VolumeStats& s = volume->stats;
    out->inside_points = s.inside_points;
    out->S = s.S;
    out->max_weight = s.max_weight;
    out->min_weight = s.min_weight;
    out->mean_weight = s.mean_weight;
    out->leakage = s.leakage;
    out->seconds = volume->seconds;
    return EGK_OK;
  });
}

egk_status egk_volume_copy_field(egk_volume volume, egk_volume_field field, double* out, size_t count) {
  return fenced([&] {
    EGK_TRY(check_handle(volume, "volume"));
    const egk::Volume& v = volume->volume;
    if (count != v.grid.size())
      return fail(
          EGK_ERROR_INVALID_ARGUMENT,
          "count " + std::to_string(count) + " differs from the grid size " + std::to_string(v.grid.size()));
    if (count > 0 && !out) return fail(EGK_ERROR_NULL_POINTER, "out is NULL");
    if (unsigned(enum_bits(field)) > EGK_FIELD_LINEAR)
      return fail(EGK_ERROR_INVALID_ARGUMENT, "field is not an egk_volume_field");
    if (volume->density_only && (field == EGK_FIELD_INSIDE || field == EGK_FIELD_LINEAR))
      return fail(EGK_ERROR_INVALID_ARGUMENT,
                  "this volume was evaluated with density_only: no INSIDE or LINEAR field");
    for (std::size_t i = 0; i < count; ++i) {
      switch (field) {
        case EGK_FIELD_WEIGHT:
          out[i] = v.weight[i];
          break;
        case EGK_FIELD_VALUE_SUM:
          out[i] = v.value_sum[i];
          break;
        case EGK_FIELD_DENSITY:
          out[i] = v.weight[i] > 1e-9 ? v.value_sum[i] / v.weight[i] : 0.0;
          break;
        case EGK_FIELD_INSIDE:
          out[i] = v.inside[i] ? 1.0 : 0.0;
          break;
        case EGK_FIELD_LINEAR:
          out[i] = v.linear[i];
          break;
        default:
          return fail(EGK_ERROR_INVALID_ARGUMENT, "field is not an egk_volume_field");
      }
    }
    return EGK_OK;
  });
}

void egk_volume_release(egk_volume volume) {
  if (volume && unregister_handle(volume)) delete volume;
}

egk_status egk_render_options_default(egk_render_options* options) {
  if (!options) return fail(EGK_ERROR_NULL_POINTER, "options is NULL");
  *options = egk_render_options{};
  options->struct_size = sizeof(egk_render_options);
  options->mode = EGK_RENDER_XRAY;
  options->width = options->height = 512;
  options->azimuth = 30.0;
  options->elevation = 20.0;
  options->zoom = 1.0;
  options->cutoff = 1e-4;
  options->sheets = 128;
  options->shading = 1;
  return EGK_OK;
}

egk_status egk_render(egk_ensemble ensemble, const egk_render_options* options, egk_image* out_image) {
  if (out_image) *out_image = nullptr;  // no partial output: NULL unless the call succeeds
  return fenced([&] {
    EGK_TRY(check_handle(ensemble, "ensemble"));
    egk_render_options defaults;
    EGK_TRY(options_or_defaults(options, defaults, egk_render_options_default));
    if (!out_image) return fail(EGK_ERROR_NULL_POINTER, "out_image is NULL");
    if (enum_bits(options->mode) != EGK_RENDER_XRAY && enum_bits(options->mode) != EGK_RENDER_COMPOSITE)
      return fail(EGK_ERROR_INVALID_ARGUMENT, "options.mode is not an egk_render_mode");
    if (options->mode == EGK_RENDER_COMPOSITE && (options->sheets < 1 || options->sheets > 100000))
      return fail(EGK_ERROR_INVALID_ARGUMENT, "options.sheets must be in [1, 100000]");
    if (!(options->opacity_length >= 0.0) || !std::isfinite(options->opacity_length))
      return fail(EGK_ERROR_INVALID_ARGUMENT, "options.opacity_length must be finite and >= 0");
    if (options->width < 1 || options->height < 1 || options->width > 16384 || options->height > 16384)
      return fail(EGK_ERROR_INVALID_ARGUMENT, "options.width and height must be in [1, 16384]");
    if (!(options->zoom > 0.0) || !std::isfinite(options->zoom) || !std::isfinite(options->extent) ||
        !std::isfinite(options->azimuth) || !std::isfinite(options->elevation))
      return fail(EGK_ERROR_INVALID_ARGUMENT, "options.zoom must be > 0; angles and extent finite");
    if (!(options->cutoff > 0.0 && options->cutoff < 1.0))
      return fail(EGK_ERROR_INVALID_ARGUMENT, "options.cutoff must be in (0, 1)");
    const auto start = std::chrono::steady_clock::now();
    const auto& result = ensemble->result;
    std::vector<egk::Vec3> centers(result.kernels.size());
    for (std::size_t i = 0; i < centers.size(); ++i) centers[i] = result.kernels[i].center;
    auto image = std::make_unique<egk_image_t>();
    if (!(options->fov >= 0.0 && options->fov < 179.0))
      return fail(EGK_ERROR_INVALID_ARGUMENT, "options.fov must be in [0, 179) degrees");
    egk::Camera& camera = image->camera;
    camera = egk::orbit_camera(centers, options->azimuth, options->elevation, int(options->width),
                               int(options->height), options->zoom, options->fov);
    if (options->use_target) {
      const egk::Vec3 target(options->target[0], options->target[1], options->target[2]);
      camera.eye += target - camera.target;
      camera.target = target;
    }
    if (options->extent > 0.0) {
      camera.pixel_size = options->extent / double(std::min(options->width, options->height));
      if (camera.perspective) camera.focal = (camera.eye - camera.target).norm() / camera.pixel_size;
    }
    const std::vector<char> twins = twin_mask(result);
    if (options->mode == EGK_RENDER_XRAY) {
      image->image = egk::render_xray(result.kernels, twins, image->camera, options->cutoff,
                                      worker_threads(options->threads));
    } else {
      double lo = HUGE_VAL, hi = -HUGE_VAL;
      egk::Vec3 box_lo = centers.empty() ? egk::Vec3::Zero() : centers[0], box_hi = box_lo;
      for (std::size_t i = 0; i < centers.size(); ++i) {
        lo = std::min(lo, result.kernels[i].value), hi = std::max(hi, result.kernels[i].value);
        box_lo = box_lo.cwiseMin(centers[i]), box_hi = box_hi.cwiseMax(centers[i]);
      }
      const double length =
          options->opacity_length > 0.0 ? options->opacity_length : (box_hi - box_lo).norm() / 64.0;
      const egk::TransferFunction transfer =
          egk::transfer_from_spec(options->transfer ? options->transfer : "viridis", lo, hi, length);
      egk::CompositeSettings composite;
      composite.sheets = options->sheets;
      composite.cutoff = options->cutoff;
      composite.shading = options->shading != 0;
      composite.threads = worker_threads(options->threads);
      image->composite = egk::render_composite(result.kernels, twins, image->camera, transfer, composite);
      image->is_composite = true;
      image->image.width = image->composite.width;
      image->image.height = image->composite.height;
      image->image.pixel_size = image->composite.pixel_size;
      image->image.weight = image->composite.weight_sum;
      image->image.value_sum.assign(image->image.weight.size(), 0.0);
    }
    for (int c = 0; c < 3; ++c) image->background[c] = std::clamp(options->background[c], 0.0, 1.0);
    image->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    register_handle(image.get());
    *out_image = image.release();
    return EGK_OK;
  });
}

egk_status egk_image_get_info(egk_image image, egk_image_info* out) {
  return fenced([&] {
    EGK_TRY(check_handle(image, "image"));
    EGK_TRY(check_struct(out, out ? out->struct_size : 0, sizeof(egk_image_info), "info"));
    zero_after_size(out);  // no stale padding bytes reach the caller
    out->width = unsigned(image->image.width);
    out->height = unsigned(image->image.height);
    out->pixel_size = image->image.pixel_size;
    for (int r = 0; r < 3; ++r) {
      out->target[r] = image->camera.target[r];
      for (int c = 0; c < 3; ++c) out->view[3 * r + c] = image->camera.view(r, c);
    }
    out->seconds = image->seconds;
    return EGK_OK;
  });
}

egk_status egk_image_copy_channel(egk_image image, egk_image_channel channel, double* out, size_t count) {
  return fenced([&] {
    EGK_TRY(check_handle(image, "image"));
    const egk::XrayImage& x = image->image;
    if (count != x.weight.size())
      return fail(EGK_ERROR_INVALID_ARGUMENT, "count " + std::to_string(count) +
                                                  " differs from the pixel count " +
                                                  std::to_string(x.weight.size()));
    if (count > 0 && !out) return fail(EGK_ERROR_NULL_POINTER, "out is NULL");
    if (unsigned(enum_bits(channel)) > EGK_IMAGE_NORMALISED)
      return fail(EGK_ERROR_INVALID_ARGUMENT, "channel is not an egk_image_channel");
    if (image->is_composite && channel != EGK_IMAGE_WEIGHT)
      return fail(EGK_ERROR_INVALID_ARGUMENT,
                  "a composited image has the weight channel only (use egk_image_copy_rgba8)");
    const double peak = count ? *std::max_element(x.weight.begin(), x.weight.end()) : 0.0;
    for (std::size_t i = 0; i < count; ++i)
      out[i] = channel == EGK_IMAGE_WEIGHT ? x.weight[i]
               : channel == EGK_IMAGE_VALUE
                   ? x.value_sum[i]
                   : (x.weight[i] > 1e-12 * peak ? x.value_sum[i] / x.weight[i] : 0.0);
    return EGK_OK;
  });
}

egk_status egk_image_copy_rgba8(egk_image image, unsigned char* out, size_t stride_bytes) {
  return fenced([&] {
    EGK_TRY(check_handle(image, "image"));
    if (!out) return fail(EGK_ERROR_NULL_POINTER, "out is NULL");
    const int width = image->image.width, height = image->image.height;
    const std::size_t stride = stride_bytes ? stride_bytes : 4 * std::size_t(width);
    if (stride < 4 * std::size_t(width))
      return fail(EGK_ERROR_INVALID_ARGUMENT, "stride_bytes is below 4 * width");
    std::size_t bytes = 0;
    if (!checked_product(std::size_t(height), stride, bytes)) return too_large("image rows", height, stride);
    auto byte = [](double x) {
      return static_cast<unsigned char>(std::lround(255.0 * std::clamp(x, 0.0, 1.0)));
    };
    double peak = 0.0;
    for (double w : image->image.weight) peak = std::max(peak, w);
    double lo = HUGE_VAL, hi = -HUGE_VAL;
    if (!image->is_composite)
      for (std::size_t v = 0; v < image->image.weight.size(); ++v)
        if (image->image.weight[v] > 1e-12 * peak) {
          const double n = image->image.value_sum[v] / image->image.weight[v];
          lo = std::min(lo, n), hi = std::max(hi, n);
        }
    for (int j = 0; j < height; ++j)
      for (int i = 0; i < width; ++i) {
        const std::size_t v = std::size_t(j) * std::size_t(width) + std::size_t(i);
        unsigned char* p = out + std::size_t(j) * stride + 4 * std::size_t(i);
        if (image->is_composite) {
          const float* c = &image->composite.rgba[4 * v];
          for (int k = 0; k < 3; ++k) p[k] = byte(c[k] + (1.0 - c[3]) * image->background[k]);
          p[3] = byte(c[3]);
        } else {
          const double w = image->image.weight[v];
          double t = 0.0;
          if (w > 1e-12 * peak && hi > lo) t = (image->image.value_sum[v] / w - lo) / (hi - lo);
          double rgb[3];
          egk::viridis(t, rgb);
          for (int k = 0; k < 3; ++k) p[k] = w > 1e-12 * peak ? byte(rgb[k]) : byte(image->background[k]);
          p[3] = 255;
        }
      }
    return EGK_OK;
  });
}

void egk_image_release(egk_image image) {
  if (image && unregister_handle(image)) delete image;
}

/* ---- plugins -------------------------------------------------------------------------------- */

egk_status egk_plugin_count(size_t* out_count) {
  return fenced([&] {
    if (!out_count) return fail(EGK_ERROR_NULL_POINTER, "out_count is NULL");
    *out_count = egk::plugins::registry().entries.size();
    return EGK_OK;
  });
}

egk_status egk_plugin_get_info(size_t index, egk_plugin_info* out) {
  return fenced([&] {
    EGK_TRY(check_struct(out, out ? out->struct_size : 0, sizeof(egk_plugin_info), "info"));
    zero_after_size(out);  // no stale padding bytes reach the caller
    const auto& entries = egk::plugins::registry().entries;
    if (index >= entries.size())
      return fail(EGK_ERROR_OUT_OF_RANGE,
                  "plugin index " + std::to_string(index) + " >= count " + std::to_string(entries.size()));
    const auto& entry = entries[index];
    out->kind = entry.kind;
    out->name = entry.name;
    out->extensions = entry.extensions;
    out->description = entry.description;
    out->path = entry.path.c_str();
    return EGK_OK;
  });
}

egk_status egk_read_options_default(egk_read_options* options) {
  if (!options) return fail(EGK_ERROR_NULL_POINTER, "options is NULL");
  *options = egk_read_options{};
  options->struct_size = sizeof(egk_read_options);
  return EGK_OK;
}

egk_status egk_export_options_default(egk_export_options* options) {
  if (!options) return fail(EGK_ERROR_NULL_POINTER, "options is NULL");
  *options = egk_export_options{};
  options->struct_size = sizeof(egk_export_options);
  options->threshold = 1e-3;
  options->cutoff = 1e-3;
  options->value_min = -HUGE_VAL;
  options->value_max = HUGE_VAL;
  for (int a = 0; a < 3; ++a) options->region_min[a] = -HUGE_VAL, options->region_max[a] = HUGE_VAL;
  options->sphere_rings = 6;
  options->sphere_segments = 8;
  options->iso_level = 0.25;
  return EGK_OK;
}

egk_status egk_read_file(egk_context context, const char* path, const egk_read_options* options) {
  return fenced([&] {
    EGK_TRY(check_handle(context, "context"));
    if (!path) return fail(EGK_ERROR_NULL_POINTER, "path is NULL");
    egk_read_options defaults;
    EGK_TRY(options_or_defaults(options, defaults, egk_read_options_default));
    struct stat status_of_path;
    if (stat(path, &status_of_path) == 0 && S_ISDIR(status_of_path.st_mode))
      return fail(EGK_ERROR_IO, std::string(path) + " is a folder, not a file");
    const auto* entry = egk::plugins::find(EGK_PLUGIN_READER, options->format, path);
    if (!entry)
      return fail(EGK_ERROR_NOT_FOUND,
                  egk::plugins::not_found_message(EGK_PLUGIN_READER, options->format, path));
    // Read into a scratch context so that a failing reader leaves the caller's context unchanged.
    auto scratch = std::make_unique<egk_context_t>();
    register_handle(scratch.get());
    const egk_status status = entry->read(scratch.get(), path, options);
    unregister_handle(scratch.get());
    if (status != EGK_OK) {
      if (egk_last_error_message()[0] == '\0')
        fail(status, std::string("reader '") + entry->name + "' failed");
      return status;
    }
    *context = std::move(*scratch);
    return EGK_OK;
  });
}

egk_status egk_export_file(egk_ensemble ensemble, const char* path, const egk_export_options* options) {
  return fenced([&] {
    EGK_TRY(check_handle(ensemble, "ensemble"));
    if (!path) return fail(EGK_ERROR_NULL_POINTER, "path is NULL");
    egk_export_options defaults;
    EGK_TRY(options_or_defaults(options, defaults, egk_export_options_default));
    EGK_TRY(check_export_options(*options));
    const auto* entry = egk::plugins::find(EGK_PLUGIN_EXPORTER, options->format, path);
    if (!entry)
      return fail(EGK_ERROR_NOT_FOUND,
                  egk::plugins::not_found_message(EGK_PLUGIN_EXPORTER, options->format, path));
    const egk_status status = entry->write(ensemble, path, options);
    if (status != EGK_OK && egk_last_error_message()[0] == '\0')
      fail(status, std::string("exporter '") + entry->name + "' failed");
    return status;
  });
}

egk_status egk_merge_files(const char* const* inputs, size_t input_count, const char* path,
                           const egk_export_options* options) {
  return fenced([&] {
    if (!path) return fail(EGK_ERROR_NULL_POINTER, "path is NULL");
    if (input_count == 0) return fail(EGK_ERROR_INVALID_ARGUMENT, "no input files to merge");
    if (!inputs) return fail(EGK_ERROR_NULL_POINTER, "inputs is NULL");
    for (std::size_t i = 0; i < input_count; ++i)
      if (!inputs[i]) return fail(EGK_ERROR_NULL_POINTER, "inputs[" + std::to_string(i) + "] is NULL");
    for (std::size_t i = 0; i < input_count; ++i)
      if (egk::same_file(inputs[i], path))
        return fail(EGK_ERROR_INVALID_ARGUMENT, std::string("the output ") + path + " is the input " +
                                                    inputs[i] + ": egk never overwrites an input");
    egk_export_options defaults;
    EGK_TRY(options_or_defaults(options, defaults, egk_export_options_default));
    EGK_TRY(check_export_options(*options));
    const auto* entry = egk::plugins::find(EGK_PLUGIN_EXPORTER, options->format, path);
    if (!entry)
      return fail(EGK_ERROR_NOT_FOUND,
                  egk::plugins::not_found_message(EGK_PLUGIN_EXPORTER, options->format, path));
    if (!entry->merge)
      return fail(EGK_ERROR_NOT_FOUND, std::string("exporter '") + entry->name + "' cannot merge files");
    const egk_status status = entry->merge(inputs, input_count, path, options);
    if (status != EGK_OK && egk_last_error_message()[0] == '\0')
      fail(status, std::string("merging with exporter '") + entry->name + "' failed");
    return status;
  });
}

/* ---- output files ---------------------------------------------------------------------------- */

egk_status egk_write_file(const char* path, egk_write_fn write, void* user_data) {
  return fenced([&] {
    if (!path) return fail(EGK_ERROR_NULL_POINTER, "path is NULL");
    if (!write) return fail(EGK_ERROR_NULL_POINTER, "write is NULL");
    egk_status written = EGK_OK;
    egk::write_atomically(path, [&](const std::string& temporary) {
      written = write(user_data, temporary.c_str());
      return written == EGK_OK;
    });
    if (written != EGK_OK && egk_last_error_message()[0] == '\0')
      fail(written, std::string("writing ") + path + " failed");
    return written;
  });
}

egk_status egk_check_output(const char* path) {
  return fenced([&] {
    if (!path) return fail(EGK_ERROR_NULL_POINTER, "path is NULL");
    egk::resolve_output(path);
    return EGK_OK;
  });
}

}  // extern "C"
