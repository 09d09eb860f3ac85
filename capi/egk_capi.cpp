// The extern "C" layer: check handles and arguments, call the C++ core, fence every exception.
#include <sys/stat.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstddef>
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
#include "../impl/reconstruct.hpp"
#include "../impl/refine.hpp"
#include "../impl/sampling.hpp"
#include "../impl/settings.hpp"
#include "../impl/transfer.hpp"
#include "handles.hpp"
#include "last_error.hpp"

using egk::capi::fail;
using egk::capi::fenced;

// The numbers the C ABI pins must match the core's.
static_assert(EGK_KERNEL_DUPLICATE == egk::kFlagDuplicate &&
              EGK_KERNEL_PCA_FALLBACK == egk::kFlagPcaFallback && EGK_KERNEL_BOUNDED == egk::kFlagBounded &&
              EGK_KERNEL_DEGENERATE == egk::kFlagDegenerate && EGK_KERNEL_BOUNDARY == egk::kFlagBoundary &&
              EGK_KERNEL_FAR_GUIDE == egk::kFlagFarGuide && EGK_KERNEL_GHOST_POINT == egk::kFlagGhostPoint &&
              EGK_KERNEL_FLATTENED == egk::kFlagFlattened);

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

#define EGK_TRY(expression)                        \
  do {                                             \
    const egk_status egk_status_ = (expression);   \
    if (egk_status_ != EGK_OK) return egk_status_; \
  } while (0)

// The struct_size an older caller's struct has (fields are only ever appended): 0.2's where it differs.
template <class Struct>
constexpr std::size_t kOlderSize = sizeof(Struct);
template <>
constexpr std::size_t kOlderSize<egk_fit_options> = offsetof(egk_fit_options, refine);
template <>
constexpr std::size_t kOlderSize<egk_kernel> = offsetof(egk_kernel, coefficient);
template <>
constexpr std::size_t kOlderSize<egk_fit_stats> = offsetof(egk_fit_stats, terms);
template <>
constexpr std::size_t kOlderSize<egk_render_options> = offsetof(egk_render_options, clip);
template <>
constexpr std::size_t kOlderSize<egk_export_options> = offsetof(egk_export_options, progress);
template <>
constexpr std::size_t kOlderSize<egk_read_options> = offsetof(egk_read_options, step);
template <>
constexpr std::size_t kOlderSize<egk_image_info> = offsetof(egk_image_info, clipped);
// A struct that grew twice within 0.3 also takes the size it had between the two (the 0.3 previews').
template <class Struct>
constexpr std::size_t kInterimSize = kOlderSize<Struct>;
template <>
constexpr std::size_t kInterimSize<egk_export_options> = offsetof(egk_export_options, gltf_splats);

template <class Struct>
egk_status check_struct(const Struct* given, const char* name) {
  if (!given) return fail(EGK_ERROR_NULL_POINTER, std::string(name) + " is NULL");
  const std::size_t size = given->struct_size;
  if (size != sizeof(Struct) && size != kOlderSize<Struct> && size != kInterimSize<Struct>)
    return fail(EGK_ERROR_STRUCT_SIZE, std::string(name) + ".struct_size is " + std::to_string(size) +
                                           ", this library expects " + std::to_string(sizeof(Struct)) +
                                           " (use the _default() function)");
  return EGK_OK;
}

// A caller's struct as this library's: an older one's fields, `full`'s (defaults) for the rest.
template <class Struct>
const Struct& widened(const Struct& given, Struct& full) {
  if (given.struct_size == sizeof(Struct)) return given;
  std::memcpy(static_cast<void*>(&full), &given, given.struct_size);
  full.struct_size = sizeof(Struct);
  return full;
}

// Hands `full` out to a caller's struct of its own struct_size (an older one gets the fields it has).
template <class Struct>
void hand_out(Struct* out, Struct full) {
  full.struct_size = out->struct_size;
  std::memcpy(static_cast<void*>(out), &full, out->struct_size);
}

// Each option struct's defaults.
egk_status make_defaults(egk_fit_options* o) {
  return egk_fit_options_default_v2(o);
}
egk_status make_defaults(egk_refine_options* o) {
  return egk_refine_options_default(o);
}
egk_status make_defaults(egk_eval_options* o) {
  return egk_eval_options_default(o);
}
egk_status make_defaults(egk_render_options* o) {
  return egk_render_options_default_v2(o);
}
egk_status make_defaults(egk_read_options* o) {
  return egk_read_options_default_v2(o);
}
egk_status make_defaults(egk_load_options* o) {
  return egk_load_options_default(o);
}
egk_status make_defaults(egk_export_options* o) {
  return egk_export_options_default_v2(o);
}

// The start of every _default() function: NULL is refused, else *options is zeroed (padding too) and
// given this library's struct_size.
template <class Options>
egk_status cleared(Options* options) {
  if (!options) return fail(EGK_ERROR_NULL_POINTER, "options is NULL");
  *options = Options{};
  options->struct_size = sizeof(Options);
  return EGK_OK;
}

// Optional option structs: NULL means the defaults; a given struct must have a known struct_size.
template <class Options>
egk_status options_or_defaults(const Options*& options, Options& defaults) {
  make_defaults(&defaults);
  if (!options) options = &defaults;
  EGK_TRY(check_struct(options, "options"));
  options = &widened(*options, defaults);
  return EGK_OK;
}

// The frame of a call that makes a handle (*out) from another handle and optional options: *out is NULL
// first (no partial output: it stays NULL unless the call succeeds), then the handle, the options (NULL =
// the defaults, an older struct widened) and out are checked, then body(options) runs, fenced.
template <class Handle, class Options, class Out, class Body>
egk_status making(const Handle* handle, const char* handle_name, const Options* options, Out** out,
                  const char* out_name, Body&& body) {
  if (out) *out = nullptr;
  return fenced([&] {
    EGK_TRY(check_handle(handle, handle_name));
    Options defaults;
    EGK_TRY(options_or_defaults(options, defaults));
    if (!out) return fail(EGK_ERROR_NULL_POINTER, std::string(out_name) + " is NULL");
    return body(*options);
  });
}

// The frame of a call that fills a caller's struct from a handle: the handle and the struct's struct_size
// are checked, then body() runs, fenced.
template <class Handle, class Out, class Body>
egk_status filling(const Handle* handle, const char* handle_name, const Out* out, const char* out_name,
                   Body&& body) {
  return fenced([&] {
    EGK_TRY(check_handle(handle, handle_name));
    EGK_TRY(check_struct(out, out_name));
    return body();
  });
}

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

void clear_cells(egk_context_t& context) {
  context.tets = nullptr;
  context.tet_count = 0;
  context.owned_tets.clear();
  context.nx = context.ny = context.nz = 0;
}

// The options of each call as the core's settings; the C-level checks (enum values, 0/1 flags) are made
// here, where C ints become C++ types, every range check by egk::check in the core.
egk_status fit_settings_of(const egk_fit_options& o, egk::FitSettings& settings) {
  if (unsigned(enum_bits(o.method)) > EGK_METHOD_ISOTROPIC)
    return fail(EGK_ERROR_INVALID_ARGUMENT, "options.method is not an egk_method");
  if (unsigned(enum_bits(o.energy)) > EGK_ENERGY_PAPER)
    return fail(EGK_ERROR_INVALID_ARGUMENT, "options.energy is not an egk_energy");
  if (unsigned(enum_bits(o.topology)) > EGK_TOPOLOGY_CELLS)
    return fail(EGK_ERROR_INVALID_ARGUMENT, "options.topology is not an egk_topology");

  settings.method = static_cast<egk::Method>(o.method);
  settings.energy = static_cast<egk::EnergyKind>(o.energy);
  settings.topology = static_cast<egk::Topology>(o.topology);
  settings.threads = o.threads;
  settings.far_factor = o.far_factor;
  settings.axis_bound = o.axis_bound;
  settings.penalty = o.penalty;
  settings.tolerance = o.tolerance;
  settings.max_iterations = o.max_iterations;
  settings.restarts = o.restarts;
  if (o.ghosts != 0 && o.ghosts != 1)
    return fail(EGK_ERROR_INVALID_ARGUMENT, "options.ghosts must be 0 or 1");
  settings.ghosts = o.ghosts == 1;
  if (o.refine != 0 && o.refine != 1)
    return fail(EGK_ERROR_INVALID_ARGUMENT, "options.refine must be 0 or 1");
  settings.refine = o.refine == 1;
  if (unsigned(enum_bits(o.terms)) > EGK_TERMS_INTERPOLATING)
    return fail(EGK_ERROR_INVALID_ARGUMENT, "options.terms is not an egk_terms");
  settings.terms = static_cast<egk::Terms>(o.terms);
  if (o.compact != 0 && o.compact != 1)
    return fail(EGK_ERROR_INVALID_ARGUMENT, "options.compact must be 0 or 1");
  settings.compact = o.compact == 1;
  return EGK_OK;
}

egk_status refine_settings_of(const egk_refine_options& o, egk::RefineSettings& settings) {
  settings.cutoff = o.cutoff;
  settings.max_iterations = o.max_iterations;
  settings.threads = o.threads;
  settings.outside_weight = o.outside_weight;
  return EGK_OK;
}

egk_status eval_settings_of(const egk_eval_options& o, egk::EvalSettings& settings) {
  if (o.density_only != 0 && o.density_only != 1)
    return fail(EGK_ERROR_INVALID_ARGUMENT, "options.density_only must be 0 or 1");
  settings.grid = o.grid;
  for (int a = 0; a < 3; ++a) {
    settings.dims[a] = o.dims[a];
    settings.origin[a] = o.origin[a];
    settings.spacing[a] = o.spacing[a];
  }
  settings.cutoff = o.cutoff;
  settings.threads = o.threads;
  settings.density_only = o.density_only == 1;
  return EGK_OK;
}

egk_status render_settings_of(const egk_render_options& o, egk::RenderSettings& settings) {
  if (enum_bits(o.mode) != EGK_RENDER_XRAY && enum_bits(o.mode) != EGK_RENDER_COMPOSITE)
    return fail(EGK_ERROR_INVALID_ARGUMENT, "options.mode is not an egk_render_mode");
  settings.composite = o.mode == EGK_RENDER_COMPOSITE;
  // Sides beyond int are refused by the check as beyond the limit.
  settings.width = int(std::min<unsigned>(o.width, unsigned(egk::kMaxImageSide) + 1));
  settings.height = int(std::min<unsigned>(o.height, unsigned(egk::kMaxImageSide) + 1));
  settings.azimuth = o.azimuth;
  settings.elevation = o.elevation;
  settings.zoom = o.zoom;
  settings.extent = o.extent;
  settings.use_target = o.use_target != 0;
  settings.target = egk::Vec3(o.target[0], o.target[1], o.target[2]);
  settings.cutoff = o.cutoff;
  settings.threads = o.threads;
  settings.sheets = o.sheets;
  if (o.transfer) settings.transfer = o.transfer;
  settings.opacity_length = o.opacity_length;
  settings.shading = o.shading != 0;
  settings.background = egk::Vec3(o.background[0], o.background[1], o.background[2]);
  settings.fov = o.fov;
  if (o.clip != 0 && o.clip != 1) return fail(EGK_ERROR_INVALID_ARGUMENT, "options.clip must be 0 or 1");
  settings.clip = o.clip == 1;
  return EGK_OK;
}

egk_status read_settings_of(const egk_read_options& o, egk::ReadSettings& settings) {
  const int cell_data = enum_bits(o.cell_data);
  if (cell_data != EGK_CELL_DATA_AVERAGE && cell_data != EGK_CELL_DATA_CENTERS)
    return fail(EGK_ERROR_INVALID_ARGUMENT,
                "options.cell_data must be EGK_CELL_DATA_AVERAGE or "
                "EGK_CELL_DATA_CENTERS, not " +
                    std::to_string(cell_data));
  settings.step = o.step;
  settings.cell_centers = cell_data == EGK_CELL_DATA_CENTERS;
  return EGK_OK;
}

egk_status export_settings_of(const egk_export_options& o, egk::ExportSettings& settings) {
  if (o.inside_only != 0 && o.inside_only != 1)
    return fail(EGK_ERROR_INVALID_ARGUMENT, "options.inside_only must be 0 or 1");
  if (o.gltf_instancing != 0 && o.gltf_instancing != 1)
    return fail(EGK_ERROR_INVALID_ARGUMENT, "options.gltf_instancing must be 0 or 1");
  if (o.gltf_splats != 0 && o.gltf_splats != 1)
    return fail(EGK_ERROR_INVALID_ARGUMENT, "options.gltf_splats must be 0 or 1");
  settings.voxel_size = o.voxel_size;
  settings.threshold = o.threshold;
  settings.cutoff = o.cutoff;
  settings.inside_only = o.inside_only == 1;
  settings.gltf_instancing = o.gltf_instancing == 1;
  settings.gltf_splats = o.gltf_splats == 1;
  settings.value_min = o.value_min;
  settings.value_max = o.value_max;
  for (int a = 0; a < 3; ++a)
    settings.region_min[a] = o.region_min[a], settings.region_max[a] = o.region_max[a];
  settings.sphere_rings = o.sphere_rings;
  settings.sphere_segments = o.sphere_segments;
  settings.iso_level = o.iso_level;
  return EGK_OK;
}

// An option struct checked as its call checks it: struct_size, the C-level checks, the core's ranges.
template <class Settings, class Options>
egk_status check_options(const Options* options, egk_status (*convert)(const Options&, Settings&)) {
  if (!options) return fail(EGK_ERROR_NULL_POINTER, "options is NULL");
  Options defaults;
  EGK_TRY(options_or_defaults(options, defaults));
  Settings settings;
  EGK_TRY(convert(*options, settings));
  egk::check(settings);
  return EGK_OK;
}

// Every export option is checked once, here and in the core, so that exporter plugins can rely on them.
egk_status check_export_options(const egk_export_options& o) {
  egk::ExportSettings settings;
  EGK_TRY(export_settings_of(o, settings));
  egk::check(settings);
  return EGK_OK;
}

// The plugin for options' format, or else for the path's extension; NOT_FOUND naming what is known and
// what was refused.
egk_status find_plugin(egk_plugin_kind kind, const char* format, const char* path,
                       const egk::loader::Entry*& entry) {
  entry = egk::loader::find(kind, format, path);
  if (!entry) return fail(EGK_ERROR_NOT_FOUND, egk::loader::not_found_message(kind, format, path));
  return EGK_OK;
}

// The plugin that reads path (a reader or a kernel reader), a folder refused first.
egk_status find_file_plugin(egk_plugin_kind kind, const char* format, const char* path,
                            const egk::loader::Entry*& entry) {
  struct stat status_of_path;
  if (stat(path, &status_of_path) == 0 && S_ISDIR(status_of_path.st_mode))
    return fail(EGK_ERROR_IO, std::string(path) + " is a folder, not a file");
  return find_plugin(kind, format, path, entry);
}

// A plugin's failure that left no message of its own gets one naming the plugin.
egk_status plugin_status(egk_status status, const char* what, const egk::loader::Entry& entry) {
  if (status != EGK_OK && egk_last_error_message()[0] == '\0')
    fail(status, std::string(what) + " '" + entry.name + "' failed");
  return status;
}

egk_status check_mode(egk_array_mode mode) {
  if (enum_bits(mode) != EGK_ARRAY_BORROW && enum_bits(mode) != EGK_ARRAY_COPY)
    return fail(EGK_ERROR_INVALID_ARGUMENT, "mode must be EGK_ARRAY_BORROW or EGK_ARRAY_COPY");
  return EGK_OK;
}

// The byte step of a strided array of count elements of T (stride_bytes 0 = packed): a multiple of T's
// alignment, and count * step within the address space.
template <class T>
egk_status array_step(std::size_t count, std::size_t stride_bytes, const char* what, std::size_t& step) {
  step = stride_bytes ? stride_bytes : sizeof(T);
  if (step % alignof(T) != 0)
    return fail(EGK_ERROR_INVALID_ARGUMENT,
                "stride_bytes must be a multiple of " + std::to_string(alignof(T)) + " for " + what);
  std::size_t span = 0;
  if (!checked_product(count, step, span)) return too_large(what, count, step);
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
  EGK_TRY(check_mode(mode));
  std::size_t step = 0;
  EGK_TRY(array_step<T>(count, stride_bytes, what, step));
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

// Kernel i of an array whose elements are `element` bytes (this library's egk_kernel or an older one) as
// this library's egk_kernel: an older struct gets the paper's normalised sum (coefficient = value,
// gradient 0).
egk_status kernel_at(const egk_kernel* kernels, std::size_t element, std::size_t i, egk_kernel& k) {
  const auto* bytes_i = reinterpret_cast<const unsigned char*>(kernels) + i * element;
  std::size_t size_i = 0;
  std::memcpy(&size_i, bytes_i, sizeof size_i);
  if (size_i != element)
    return fail(EGK_ERROR_STRUCT_SIZE, "kernel " + std::to_string(i) + ".struct_size is " +
                                           std::to_string(size_i) + ", kernel 0's is " +
                                           std::to_string(element) + " (one size for the array)");
  k = egk_kernel{};
  std::memcpy(static_cast<void*>(&k), bytes_i, element);
  if (element < sizeof(egk_kernel)) {
    k.coefficient = k.value;
    k.gradient[0] = k.gradient[1] = k.gradient[2] = 0.0;
  }
  k.struct_size = sizeof(egk_kernel);
  return EGK_OK;
}

// The size of the elements of a kernel array (kernel 0's struct_size), checked with the array's size.
egk_status kernel_element(const egk_kernel* kernels, std::size_t count, std::size_t& element) {
  std::size_t bytes = 0;
  element = sizeof(egk_kernel);
  if (count > 0) {
    EGK_TRY(check_struct(kernels, "kernel"));
    element = kernels->struct_size;
  }
  if (!checked_product(count, element, bytes)) return too_large("kernels", count, element);
  return EGK_OK;
}

// What a kernel reader hands over (egk_kernel_sink_fn), as this library's egk_kernel.
struct KernelSink {
  std::vector<egk_kernel> kernels;
};

egk_status take_kernels(void* sink_data, const egk_kernel* kernels, size_t count) {
  return fenced([&] {
    if (!sink_data) return fail(EGK_ERROR_NULL_POINTER, "sink_data is NULL");
    if (count > 0 && !kernels) return fail(EGK_ERROR_NULL_POINTER, "kernels is NULL");
    std::size_t element = 0;
    EGK_TRY(kernel_element(kernels, count, element));
    auto& list = static_cast<KernelSink*>(sink_data)->kernels;
    if (list.capacity() - list.size() < count)  // grown geometrically: a kernel per call stays linear
      list.reserve(std::max(list.size() + count, 2 * list.capacity()));
    for (std::size_t i = 0; i < count; ++i) {
      egk_kernel k;
      EGK_TRY(kernel_at(kernels, element, i, k));
      list.push_back(k);
    }
    return EGK_OK;
  });
}

// A 0.2 _default() function: the defaults of the fields a 0.2 struct has, and its struct_size; never a
// byte past that struct (the caller's is that small).
template <class Options>
egk_status older_defaults(Options* options, egk_status (*full_defaults)(Options*)) {
  if (!options) return fail(EGK_ERROR_NULL_POINTER, "options is NULL");
  Options full;
  full_defaults(&full);
  full.struct_size = kOlderSize<Options>;
  std::memcpy(static_cast<void*>(options), &full, kOlderSize<Options>);
  return EGK_OK;
}

// egk_export_options.progress around an exporter: fraction 0 before it (which may cancel), 1 after it.
egk_status export_started(const egk_export_options& o) {
  if (o.progress && o.progress(o.progress_user_data, EGK_PHASE_EXPORT, 0.0) != 0)
    return fail(EGK_ERROR_CANCELLED, "cancelled by the progress callback");
  return EGK_OK;
}
void export_finished(const egk_export_options& o) {
  if (o.progress) o.progress(o.progress_user_data, EGK_PHASE_EXPORT, 1.0);  // the file is written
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
    EGK_TRY(check_mode(mode));
    std::size_t stride = 0, copied = 0;
    EGK_TRY(array_step<double>(count, stride_bytes, "points", stride));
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
    EGK_TRY(check_mode(mode));
    std::size_t bytes = 0;
    if (!checked_product(tet_count, 4 * sizeof(std::int64_t), bytes))
      return too_large("tetrahedra", tet_count, 4 * sizeof(std::int64_t));
    for (std::size_t k = 0; k < 4 * tet_count; ++k) egk::check_cell_vertex(k / 4, indices[k], context->count);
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
    egk::check_structured(nx, ny, nz, context->count);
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

egk_status egk_fit_options_default_v2(egk_fit_options* options) {
  EGK_TRY(cleared(options));
  const egk::FitSettings defaults;
  options->method = static_cast<egk_method>(defaults.method);
  options->energy = static_cast<egk_energy>(defaults.energy);
  options->topology = static_cast<egk_topology>(defaults.topology);
  options->threads = defaults.threads;
  options->far_factor = defaults.far_factor;
  options->axis_bound = defaults.axis_bound;
  options->penalty = defaults.penalty;
  options->tolerance = defaults.tolerance;
  options->max_iterations = defaults.max_iterations;
  options->restarts = defaults.restarts;
  options->ghosts = defaults.ghosts ? 1 : 0;
  options->refine = defaults.refine ? 1 : 0;
  options->terms = static_cast<egk_terms>(defaults.terms);
  options->compact = defaults.compact ? 1 : 0;
  return EGK_OK;
}

egk_status egk_fit_options_default(egk_fit_options* options) {
  return older_defaults(options, egk_fit_options_default_v2);
}

egk_status egk_render_options_default(egk_render_options* options) {
  return older_defaults(options, egk_render_options_default_v2);
}

egk_status egk_export_options_default(egk_export_options* options) {
  EGK_TRY(older_defaults(options, egk_export_options_default_v2));
  options->inside_only = 0;  // 0.2's default: a 0.2 program's parts to merge keep their whole support
  return EGK_OK;
}

egk_status egk_fit(egk_context context, const egk_fit_options* options, egk_ensemble* out_ensemble) {
  return making(context, "context", options, out_ensemble, "out_ensemble", [&](const egk_fit_options& o) {
    egk::FitSettings settings;
    EGK_TRY(fit_settings_of(o, settings));
    // The warm-start kernels are copied: the progress callback may release that ensemble mid-fit.
    std::vector<egk::Kernel> warm_kernels;
    if (o.warm_start) {
      EGK_TRY(check_handle(o.warm_start, "options.warm_start"));
      warm_kernels = o.warm_start->result.kernels;
      settings.warm_start = &warm_kernels;
    }
    if (o.progress) {
      const egk_progress_callback callback = o.progress;
      void* user = o.progress_user_data;
      settings.progress = [callback, user](egk::Phase phase, double fraction) {
        return callback(user, static_cast<egk_phase>(phase), fraction) == 0;
      };
    }
    auto ensemble = std::make_unique<egk_ensemble_t>();
    ensemble->method = o.method;  // before the fit: its callback may free the caller's options
    ensemble->energy = o.energy;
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
  return filling(ensemble, "ensemble", out, "kernel", [&] {
    const auto& kernels = ensemble->result.kernels;
    if (index >= kernels.size())
      return fail(EGK_ERROR_OUT_OF_RANGE,
                  "kernel index " + std::to_string(index) + " >= count " + std::to_string(kernels.size()));
    const egk::Kernel& k = kernels[index];
    const egk::Mat3 quadric = egk::quadric_of(k);
    egk_kernel full{};  // padding zeroed too: no stale bytes reach the caller
    for (int r = 0; r < 3; ++r) {
      full.center[r] = k.center[r];
      full.axes[r] = k.axes[r];
      full.gradient[r] = k.gradient[r];
      for (int c = 0; c < 3; ++c) {
        full.rotation[3 * r + c] = k.rotation(r, c);
        full.quadric[3 * r + c] = quadric(r, c);
      }
    }
    full.value = k.value;
    full.energy = k.energy;
    full.initial_energy = k.initial_energy;
    full.paper_energy = k.paper_energy;
    full.guide_radius = k.guide_radius;
    full.guide_count = k.guide_count;
    full.iterations = k.iterations;
    full.flags = k.flags;
    full.amplitude = k.amplitude;
    full.coefficient = k.coefficient;
    hand_out(out, full);
    return EGK_OK;
  });
}

egk_status egk_ensemble_get_stats(egk_ensemble ensemble, egk_fit_stats* out) {
  return filling(ensemble, "ensemble", out, "stats", [&] {
    egk_fit_stats full{};  // padding zeroed too: no stale bytes reach the caller
    const egk::FitStats& s = ensemble->result.stats;
    const egk::ReconstructStats& terms = ensemble->result.terms_stats;
    full.terms = static_cast<egk_terms>(ensemble->result.terms);
    full.sweeps = terms.sweeps;
    full.seconds_terms = s.seconds_terms;
    full.residual_before = terms.residual_before;
    full.residual_after = terms.residual_after;
    full.flat_gradients = terms.flat_gradients;
    full.pulled_in = s.pulled_in;
    full.flattened = s.flattened;
    full.oversized = s.oversized;
    full.median_spacing = s.median_spacing;
    full.points = s.points;
    full.unique_points = s.unique_points;
    full.tetrahedra = s.tetrahedra;
    full.topology = static_cast<egk_topology>(s.topology);
    full.method = ensemble->method;
    full.energy = ensemble->energy;
    full.threads = s.threads;
    full.seconds_triangulate = s.seconds_triangulate;
    full.seconds_guides = s.seconds_guides;
    full.seconds_fit = s.seconds_fit;
    full.seconds_total = s.seconds_total;
    full.energy_mean = s.energy_mean;
    full.energy_median = s.energy_median;
    full.paper_energy_mean = s.paper_energy_mean;
    full.initial_energy_mean = s.initial_energy_mean;
    full.fallbacks = s.fallbacks;
    full.degenerate = s.degenerate;
    full.bounded = s.bounded;
    full.boundary = s.boundary;
    full.far_guides = s.far_guides;
    full.ghosts = s.ghosts;
    full.ghost_points = s.ghost_points;
    full.iterations = s.iterations;
    full.refined = ensemble->result.refined;
    hand_out(out, full);
    return EGK_OK;
  });
}

egk_status egk_ensemble_from_kernels(egk_context context, const egk_fit_options* options,
                                     const egk_kernel* kernels, size_t count, egk_ensemble* out_ensemble) {
  return making(context, "context", options, out_ensemble, "out_ensemble", [&](const egk_fit_options& o) {
    if (count > 0 && !kernels) return fail(EGK_ERROR_NULL_POINTER, "kernels is NULL");
    // The array's element size is the first kernel's struct_size (this library's, or an older one).
    std::size_t element = 0;
    EGK_TRY(kernel_element(kernels, count, element));
    if (unsigned(enum_bits(o.topology)) > EGK_TOPOLOGY_CELLS)
      return fail(EGK_ERROR_INVALID_ARGUMENT, "options.topology is not an egk_topology");
    std::vector<egk::Kernel> given(count);
    for (std::size_t i = 0; i < count; ++i) {
      egk_kernel k;
      EGK_TRY(kernel_at(kernels, element, i, k));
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
      g.coefficient = k.coefficient;
      g.gradient = egk::Vec3(k.gradient[0], k.gradient[1], k.gradient[2]);
    }
    egk::FitSettings settings;
    settings.topology = static_cast<egk::Topology>(o.topology);
    settings.threads = o.threads;
    auto ensemble = std::make_unique<egk_ensemble_t>();
    ensemble->result = egk::with_kernels(gather_input(*context), settings, std::move(given));
    register_handle(ensemble.get());
    *out_ensemble = ensemble.release();
    return EGK_OK;
  });
}

egk_status egk_ensemble_set_values(egk_ensemble ensemble, const double* values, size_t count,
                                   size_t stride_bytes) {
  return fenced([&] {
    EGK_TRY(check_handle(ensemble, "ensemble"));
    if (count > 0 && !values) return fail(EGK_ERROR_NULL_POINTER, "values is NULL");
    std::size_t stride = 0;
    EGK_TRY(array_step<double>(count, stride_bytes, "values", stride));
    std::vector<double> given(count);
    for (std::size_t i = 0; i < count; ++i) given[i] = strided(values, i, stride);
    egk::set_values(ensemble->result, given);
    return EGK_OK;
  });
}

egk_status egk_refine_options_default(egk_refine_options* options) {
  EGK_TRY(cleared(options));
  const egk::RefineSettings defaults;
  options->cutoff = defaults.cutoff;
  options->max_iterations = defaults.max_iterations;
  options->threads = defaults.threads;
  options->outside_weight = defaults.outside_weight;
  return EGK_OK;
}

egk_status egk_ensemble_refine(egk_ensemble ensemble, const egk_refine_options* options,
                               egk_refine_stats* out) {
  return fenced([&] {
    EGK_TRY(check_handle(ensemble, "ensemble"));
    egk_refine_options defaults;
    EGK_TRY(options_or_defaults(options, defaults));
    if (out) EGK_TRY(check_struct(out, "stats"));
    egk::RefineSettings settings;
    EGK_TRY(refine_settings_of(*options, settings));
    const egk::RefineStats stats =
        egk::refine_ensemble(ensemble->result, twin_mask(ensemble->result), settings);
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
  EGK_TRY(cleared(options));
  const egk::EvalSettings defaults;
  options->grid = defaults.grid;
  options->cutoff = defaults.cutoff;
  options->threads = defaults.threads;
  options->density_only = defaults.density_only ? 1 : 0;
  return EGK_OK;
}

egk_status egk_evaluate(egk_ensemble ensemble, const egk_eval_options* options, egk_volume* out_volume) {
  return making(ensemble, "ensemble", options, out_volume, "out_volume", [&](const egk_eval_options& o) {
    egk::EvalSettings settings;
    EGK_TRY(eval_settings_of(o, settings));
    const auto start = std::chrono::steady_clock::now();
    auto volume = std::make_unique<egk_volume_t>();
    volume->volume = egk::evaluate_ensemble(ensemble->result, twin_mask(ensemble->result), settings);
    volume->density_only = settings.density_only;
    if (volume->density_only) {
      const double nan = std::numeric_limits<double>::quiet_NaN();
      volume->stats = egk::VolumeStats{0, nan, nan, nan, nan, nan};
    } else {
      volume->stats = egk::volume_stats(volume->volume);
    }
    volume->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    register_handle(volume.get());
    *out_volume = volume.release();
    return EGK_OK;
  });
}

egk_status egk_volume_get_stats(egk_volume volume, egk_eval_stats* out) {
  return filling(volume, "volume", out, "stats", [&] {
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

egk_status egk_ensemble_sample(egk_ensemble ensemble, const egk_eval_options* options, const double* x,
                               const double* y, const double* z, size_t count, size_t stride_bytes,
                               double* values, double* weights) {
  return fenced([&] {
    EGK_TRY(check_handle(ensemble, "ensemble"));
    egk_eval_options defaults;
    EGK_TRY(options_or_defaults(options, defaults));
    egk::EvalSettings settings;
    EGK_TRY(eval_settings_of(*options, settings));
    egk::check(settings);
    if (count > 0 && (!x || !y || !z)) return fail(EGK_ERROR_NULL_POINTER, "x, y or z is NULL");
    if (count > 0 && !values) return fail(EGK_ERROR_NULL_POINTER, "values is NULL");
    std::size_t stride = 0, bytes = 0;
    EGK_TRY(array_step<double>(count, stride_bytes, "points", stride));
    if (!checked_product(count, sizeof(double), bytes)) return too_large("values", count, sizeof(double));
    std::vector<egk::Vec3> points(count);
    for (std::size_t i = 0; i < count; ++i) {
      points[i] = egk::Vec3(strided(x, i, stride), strided(y, i, stride), strided(z, i, stride));
      egk::check_point(i, points[i]);
    }
    std::vector<double> sampled, sampled_weights;
    egk::sample_ensemble(ensemble->result, twin_mask(ensemble->result), settings, points, sampled,
                         weights ? &sampled_weights : nullptr);
    std::copy(sampled.begin(), sampled.end(), values);
    if (weights) std::copy(sampled_weights.begin(), sampled_weights.end(), weights);
    return EGK_OK;
  });
}

egk_status egk_ensemble_cell_points(egk_ensemble ensemble, size_t count, uint64_t seed, double* xyz,
                                    double* linear) {
  return fenced([&] {
    EGK_TRY(check_handle(ensemble, "ensemble"));
    if (count > 0 && !xyz) return fail(EGK_ERROR_NULL_POINTER, "xyz is NULL");
    std::size_t bytes = 0;
    if (!checked_product(count, 3 * sizeof(double), bytes))
      return too_large("xyz", count, 3 * sizeof(double));
    const egk::CellSamples samples = egk::sample_cells(ensemble->result, count, seed);
    for (std::size_t i = 0; i < count; ++i) {
      for (int a = 0; a < 3; ++a) xyz[3 * i + a] = samples.points[i][a];
      if (linear) linear[i] = samples.linear[i];
    }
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
          out[i] = egk::density_at(v, i);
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

egk_status egk_render_options_default_v2(egk_render_options* options) {
  EGK_TRY(cleared(options));
  const egk::RenderSettings defaults;
  options->mode = defaults.composite ? EGK_RENDER_COMPOSITE : EGK_RENDER_XRAY;
  options->width = unsigned(defaults.width);
  options->height = unsigned(defaults.height);
  options->azimuth = defaults.azimuth;
  options->elevation = defaults.elevation;
  options->zoom = defaults.zoom;
  options->extent = defaults.extent;
  options->cutoff = defaults.cutoff;
  options->threads = defaults.threads;
  options->sheets = defaults.sheets;
  options->opacity_length = defaults.opacity_length;
  options->shading = defaults.shading ? 1 : 0;
  options->fov = defaults.fov;
  options->clip = defaults.clip ? 1 : 0;
  for (int c = 0; c < 3; ++c) options->background[c] = defaults.background[c];
  return EGK_OK;
}

egk_status egk_render(egk_ensemble ensemble, const egk_render_options* options, egk_image* out_image) {
  return making(ensemble, "ensemble", options, out_image, "out_image", [&](const egk_render_options& o) {
    egk::RenderSettings settings;
    EGK_TRY(render_settings_of(o, settings));
    const auto start = std::chrono::steady_clock::now();
    auto image = std::make_unique<egk_image_t>();
    static const std::vector<egk::Tet> no_mesh;
    const bool clip = settings.clip && !settings.composite && !ensemble->result.tets.empty();
    const std::shared_ptr<const egk::Boundary> boundary =
        clip ? ensemble->boundary->get(ensemble->result.kernels, ensemble->result.tets) : nullptr;
    image->rendered = egk::render(ensemble->result.kernels, twin_mask(ensemble->result), settings,
                                  clip ? ensemble->result.tets : no_mesh, boundary.get());
    image->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    register_handle(image.get());
    *out_image = image.release();
    return EGK_OK;
  });
}

egk_status egk_image_get_info(egk_image image, egk_image_info* out) {
  return filling(image, "image", out, "info", [&] {
    egk_image_info full{};  // padding zeroed too: no stale bytes reach the caller
    const egk::RenderedImage& rendered = image->rendered;
    full.width = unsigned(rendered.image.width);
    full.height = unsigned(rendered.image.height);
    full.pixel_size = rendered.image.pixel_size;
    for (int r = 0; r < 3; ++r) {
      full.target[r] = rendered.camera.target[r];
      for (int c = 0; c < 3; ++c) full.view[3 * r + c] = rendered.camera.view(r, c);
    }
    full.seconds = image->seconds;
    full.clipped = rendered.image.length.empty() ? 0 : 1;
    const std::size_t size = out->struct_size;
    full.struct_size = size;
    std::memcpy(static_cast<void*>(out), &full, size);
    return EGK_OK;
  });
}

egk_status egk_image_copy_channel(egk_image image, egk_image_channel channel, double* out, size_t count) {
  return fenced([&] {
    EGK_TRY(check_handle(image, "image"));
    const egk::XrayImage& x = image->rendered.image;
    if (count != x.weight.size())
      return fail(EGK_ERROR_INVALID_ARGUMENT, "count " + std::to_string(count) +
                                                  " differs from the pixel count " +
                                                  std::to_string(x.weight.size()));
    if (count > 0 && !out) return fail(EGK_ERROR_NULL_POINTER, "out is NULL");
    if (unsigned(enum_bits(channel)) > EGK_IMAGE_NORMALISED)
      return fail(EGK_ERROR_INVALID_ARGUMENT, "channel is not an egk_image_channel");
    if (image->rendered.is_composite && channel != EGK_IMAGE_WEIGHT)
      return fail(EGK_ERROR_INVALID_ARGUMENT,
                  "a composited image has the weight channel only (use egk_image_copy_rgba8)");
    const double peak = egk::peak_weight(x);
    for (std::size_t i = 0; i < count; ++i)
      out[i] = channel == EGK_IMAGE_WEIGHT  ? x.weight[i]
               : channel == EGK_IMAGE_VALUE ? x.value_sum[i]
                                            : egk::normalised_at(x, i, peak);
    return EGK_OK;
  });
}

egk_status egk_image_copy_rgba8(egk_image image, unsigned char* out, size_t stride_bytes) {
  return fenced([&] {
    EGK_TRY(check_handle(image, "image"));
    if (!out) return fail(EGK_ERROR_NULL_POINTER, "out is NULL");
    const int width = image->rendered.image.width, height = image->rendered.image.height;
    const std::size_t stride = stride_bytes ? stride_bytes : 4 * std::size_t(width);
    if (stride < 4 * std::size_t(width))
      return fail(EGK_ERROR_INVALID_ARGUMENT, "stride_bytes is below 4 * width");
    std::size_t bytes = 0;
    if (!checked_product(std::size_t(height), stride, bytes)) return too_large("image rows", height, stride);
    egk::copy_rgba8(image->rendered, out, stride);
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
    *out_count = egk::loader::registry().entries.size();
    return EGK_OK;
  });
}

egk_status egk_plugin_get_info(size_t index, egk_plugin_info* out) {
  return fenced([&] {
    EGK_TRY(check_struct(out, "info"));
    zero_after_size(out);  // no stale padding bytes reach the caller
    const auto& entries = egk::loader::registry().entries;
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

egk_status egk_read_options_default_v2(egk_read_options* options) {
  EGK_TRY(cleared(options));
  options->step = 0;
  options->cell_data = EGK_CELL_DATA_AVERAGE;
  return EGK_OK;
}

egk_status egk_read_options_default(egk_read_options* options) {
  return older_defaults(options, egk_read_options_default_v2);
}

egk_status egk_export_options_default_v2(egk_export_options* options) {
  EGK_TRY(cleared(options));
  const egk::ExportSettings defaults;
  options->voxel_size = defaults.voxel_size;
  options->threshold = defaults.threshold;
  options->cutoff = defaults.cutoff;
  options->inside_only = defaults.inside_only ? 1 : 0;
  options->gltf_instancing = defaults.gltf_instancing ? 1 : 0;
  options->gltf_splats = defaults.gltf_splats ? 1 : 0;
  options->value_min = defaults.value_min;
  options->value_max = defaults.value_max;
  for (int a = 0; a < 3; ++a)
    options->region_min[a] = defaults.region_min[a], options->region_max[a] = defaults.region_max[a];
  options->sphere_rings = defaults.sphere_rings;
  options->sphere_segments = defaults.sphere_segments;
  options->iso_level = defaults.iso_level;
  return EGK_OK;
}

egk_status egk_read_file(egk_context context, const char* path, const egk_read_options* options) {
  return fenced([&] {
    EGK_TRY(check_handle(context, "context"));
    if (!path) return fail(EGK_ERROR_NULL_POINTER, "path is NULL");
    egk_read_options defaults;
    EGK_TRY(options_or_defaults(options, defaults));
    egk::ReadSettings settings;
    EGK_TRY(read_settings_of(*options, settings));
    egk::check(settings);
    const egk::loader::Entry* entry = nullptr;
    EGK_TRY(find_file_plugin(EGK_PLUGIN_READER, options->format, path, entry));
    // Read into a scratch context so that a failing reader leaves the caller's context unchanged.
    auto scratch = std::make_unique<egk_context_t>();
    register_handle(scratch.get());
    const egk_status status = plugin_status(entry->read(scratch.get(), path, options), "reader", *entry);
    unregister_handle(scratch.get());
    if (status != EGK_OK) return status;
    *context = std::move(*scratch);
    return EGK_OK;
  });
}

egk_status egk_load_options_default(egk_load_options* options) {
  return cleared(options);
}

egk_status egk_ensemble_load(egk_context context, const char* path, const egk_load_options* options,
                             const egk_fit_options* fit_options, egk_ensemble* out_ensemble) {
  return making(context, "context", options, out_ensemble, "out_ensemble", [&](const egk_load_options& o) {
    if (!path) return fail(EGK_ERROR_NULL_POINTER, "path is NULL");
    if (fit_options) EGK_TRY(check_struct(fit_options, "fit_options"));
    const egk::loader::Entry* entry = nullptr;
    EGK_TRY(find_file_plugin(EGK_PLUGIN_KERNEL_READER, o.format, path, entry));
    KernelSink sink;
    const egk_status status =
        plugin_status(entry->read_kernels(path, &o, take_kernels, &sink), "kernel reader", *entry);
    if (status != EGK_OK) return status;
    if (sink.kernels.empty())
      return fail(EGK_ERROR_FORMAT,
                  std::string(path) + ": kernel reader '" + entry->name + "' found no kernels");
    egk_ensemble made = nullptr;
    EGK_TRY(egk_ensemble_from_kernels(context, fit_options, sink.kernels.data(), sink.kernels.size(), &made));
    *out_ensemble = made;
    return EGK_OK;
  });
}

egk_status egk_export_file(egk_ensemble ensemble, const char* path, const egk_export_options* options) {
  return fenced([&] {
    EGK_TRY(check_handle(ensemble, "ensemble"));
    if (!path) return fail(EGK_ERROR_NULL_POINTER, "path is NULL");
    egk_export_options defaults;
    EGK_TRY(options_or_defaults(options, defaults));
    EGK_TRY(check_export_options(*options));
    const egk::loader::Entry* entry = nullptr;
    EGK_TRY(find_plugin(EGK_PLUGIN_EXPORTER, options->format, path, entry));
    EGK_TRY(export_started(*options));
    EGK_TRY(plugin_status(entry->write(ensemble, path, options), "exporter", *entry));
    export_finished(*options);
    return EGK_OK;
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
    EGK_TRY(options_or_defaults(options, defaults));
    EGK_TRY(check_export_options(*options));
    const egk::loader::Entry* entry = nullptr;
    EGK_TRY(find_plugin(EGK_PLUGIN_EXPORTER, options->format, path, entry));
    if (!entry->merge)
      return fail(EGK_ERROR_NOT_FOUND, std::string("exporter '") + entry->name + "' cannot merge files");
    EGK_TRY(export_started(*options));
    EGK_TRY(plugin_status(entry->merge(inputs, input_count, path, options), "merging with exporter", *entry));
    export_finished(*options);
    return EGK_OK;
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

/* ---- option checks -------------------------------------------------------------------------- */

egk_status egk_fit_options_check(const egk_fit_options* options) {
  return fenced([&] { return check_options<egk::FitSettings>(options, fit_settings_of); });
}

egk_status egk_refine_options_check(const egk_refine_options* options) {
  return fenced([&] { return check_options<egk::RefineSettings>(options, refine_settings_of); });
}

egk_status egk_eval_options_check(const egk_eval_options* options) {
  return fenced([&] { return check_options<egk::EvalSettings>(options, eval_settings_of); });
}

egk_status egk_render_options_check(const egk_render_options* options) {
  return fenced([&] { return check_options<egk::RenderSettings>(options, render_settings_of); });
}

egk_status egk_export_options_check(const egk_export_options* options) {
  return fenced([&] {
    EGK_TRY(check_struct(options, "options"));
    return check_export_options(*options);
  });
}

egk_status egk_viridis(double t, double* rgb) {
  if (!rgb) return fail(EGK_ERROR_NULL_POINTER, "rgb is NULL");
  egk::viridis(std::isnan(t) ? 0.0 : t, rgb);
  return EGK_OK;
}

}  // extern "C"
