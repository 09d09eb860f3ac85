"""libegk through ctypes: finding the library, the C ABI's structs (capi/include/egk/egk.h, field for
field) and the prototypes of the functions the package calls."""

import ctypes
import os
from ctypes import (CFUNCTYPE, POINTER, Structure, c_char_p, c_double, c_int, c_size_t, c_uint,
                    c_uint32, c_uint64, c_void_p)

try:
    from . import _config  # written by python/python.cmake (build tree and install)
except ImportError:  # the source folder itself: $EGK_LIBRARY or the loader's search
    _config = None

# ---- the structs of egk.h ------------------------------------------------------------------------
# Enums are C ints (4 bytes on every ABI egk supports; tests/test_abi_layout.c pins it).

PROGRESS_CALLBACK = CFUNCTYPE(c_int, c_void_p, c_int, c_double)


class FitOptions(Structure):
    _fields_ = [
        ("struct_size", c_size_t),
        ("method", c_int),
        ("energy", c_int),
        ("topology", c_int),
        ("threads", c_uint),
        ("far_factor", c_double),
        ("axis_bound", c_double),
        ("penalty", c_double),
        ("tolerance", c_double),
        ("max_iterations", c_int),
        ("restarts", c_int),
        ("progress", PROGRESS_CALLBACK),
        ("progress_user_data", c_void_p),
        ("ghosts", c_int),
        ("warm_start", c_void_p),
        ("refine", c_int),
        ("terms", c_int),
        ("compact", c_int),
    ]


class Kernel(Structure):
    _fields_ = [
        ("struct_size", c_size_t),
        ("center", c_double * 3),
        ("value", c_double),
        ("rotation", c_double * 9),
        ("axes", c_double * 3),
        ("quadric", c_double * 9),
        ("energy", c_double),
        ("initial_energy", c_double),
        ("paper_energy", c_double),
        ("guide_radius", c_double),
        ("guide_count", c_uint32),
        ("flags", c_uint32),
        ("amplitude", c_double),
        ("iterations", c_uint32),
        ("coefficient", c_double),
        ("gradient", c_double * 3),
    ]


class FitStats(Structure):
    _fields_ = [
        ("struct_size", c_size_t),
        ("points", c_size_t),
        ("unique_points", c_size_t),
        ("tetrahedra", c_size_t),
        ("topology", c_int),
        ("method", c_int),
        ("energy", c_int),
        ("threads", c_uint),
        ("seconds_triangulate", c_double),
        ("seconds_guides", c_double),
        ("seconds_fit", c_double),
        ("seconds_total", c_double),
        ("energy_mean", c_double),
        ("energy_median", c_double),
        ("paper_energy_mean", c_double),
        ("initial_energy_mean", c_double),
        ("fallbacks", c_size_t),
        ("degenerate", c_size_t),
        ("bounded", c_size_t),
        ("boundary", c_size_t),
        ("far_guides", c_size_t),
        ("ghosts", c_size_t),
        ("refined", c_int),
        ("ghost_points", c_size_t),
        ("iterations", c_size_t),
        ("terms", c_int),
        ("sweeps", c_int),
        ("seconds_terms", c_double),
        ("residual_before", c_double),
        ("residual_after", c_double),
        ("flat_gradients", c_size_t),
        ("pulled_in", c_size_t),
        ("flattened", c_size_t),
        ("oversized", c_size_t),
        ("median_spacing", c_double),
    ]


class RefineOptions(Structure):
    _fields_ = [
        ("struct_size", c_size_t),
        ("cutoff", c_double),
        ("max_iterations", c_int),
        ("threads", c_uint),
        ("outside_weight", c_double),
    ]


class RefineStats(Structure):
    _fields_ = [
        ("struct_size", c_size_t),
        ("samples", c_size_t),
        ("iterations", c_int),
        ("rms_before", c_double),
        ("rms_after", c_double),
        ("min_amplitude", c_double),
        ("max_amplitude", c_double),
    ]


class EvalOptions(Structure):
    _fields_ = [
        ("struct_size", c_size_t),
        ("grid", c_size_t),
        ("dims", c_size_t * 3),
        ("origin", c_double * 3),
        ("spacing", c_double * 3),
        ("cutoff", c_double),
        ("threads", c_uint),
        ("density_only", c_int),
    ]


class EvalStats(Structure):
    _fields_ = [
        ("struct_size", c_size_t),
        ("dims", c_size_t * 3),
        ("origin", c_double * 3),
        ("spacing", c_double * 3),
        ("inside_points", c_size_t),
        ("S", c_double),
        ("max_weight", c_double),
        ("min_weight", c_double),
        ("mean_weight", c_double),
        ("leakage", c_double),
        ("seconds", c_double),
    ]


class RenderOptions(Structure):
    _fields_ = [
        ("struct_size", c_size_t),
        ("mode", c_int),
        ("width", c_uint),
        ("height", c_uint),
        ("azimuth", c_double),
        ("elevation", c_double),
        ("zoom", c_double),
        ("extent", c_double),
        ("target", c_double * 3),
        ("use_target", c_int),
        ("cutoff", c_double),
        ("threads", c_uint),
        ("sheets", c_int),
        ("transfer", c_char_p),
        ("opacity_length", c_double),
        ("shading", c_int),
        ("background", c_double * 3),
        ("fov", c_double),
        ("clip", c_int),
    ]


class ImageInfo(Structure):
    _fields_ = [
        ("struct_size", c_size_t),
        ("width", c_uint),
        ("height", c_uint),
        ("pixel_size", c_double),
        ("view", c_double * 9),
        ("target", c_double * 3),
        ("seconds", c_double),
        ("clipped", c_int),
    ]


class PluginInfo(Structure):
    _fields_ = [
        ("struct_size", c_size_t),
        ("kind", c_int),
        ("name", c_char_p),
        ("extensions", c_char_p),
        ("description", c_char_p),
        ("path", c_char_p),
    ]


class ReadOptions(Structure):
    _fields_ = [
        ("struct_size", c_size_t),
        ("format", c_char_p),
        ("aux_path", c_char_p),
        ("variable", c_char_p),
        ("step", c_int),
        ("cell_data", c_int),
    ]


class LoadOptions(Structure):
    _fields_ = [
        ("struct_size", c_size_t),
        ("format", c_char_p),
    ]


class ExportOptions(Structure):
    _fields_ = [
        ("struct_size", c_size_t),
        ("format", c_char_p),
        ("voxel_size", c_double),
        ("threshold", c_double),
        ("inside_only", c_int),
        ("cutoff", c_double),
        ("threads", c_uint),
        ("every", c_size_t),
        ("value_min", c_double),
        ("value_max", c_double),
        ("region_min", c_double * 3),
        ("region_max", c_double * 3),
        ("gltf_instancing", c_int),
        ("sphere_rings", c_int),
        ("sphere_segments", c_int),
        ("iso_level", c_double),
        ("progress", PROGRESS_CALLBACK),
        ("progress_user_data", c_void_p),
        ("gltf_splats", c_int),
    ]


STRUCTS = {
    "egk_fit_options": FitOptions,
    "egk_kernel": Kernel,
    "egk_fit_stats": FitStats,
    "egk_refine_options": RefineOptions,
    "egk_refine_stats": RefineStats,
    "egk_eval_options": EvalOptions,
    "egk_eval_stats": EvalStats,
    "egk_render_options": RenderOptions,
    "egk_image_info": ImageInfo,
    "egk_plugin_info": PluginInfo,
    "egk_read_options": ReadOptions,
    "egk_load_options": LoadOptions,
    "egk_export_options": ExportOptions,
}

# ---- finding libegk ------------------------------------------------------------------------------


def _candidates():
    """Where libegk may be, in the order tried: beside the package (the folder _config.py names,
    relative to the package after an install, absolute in the build tree), $EGK_LIBRARY (a file, or a
    folder holding libegk.so.MAJOR), and last the dynamic loader's own search."""
    here = os.path.dirname(os.path.abspath(__file__))
    name = _config.LIBRARY_NAME if _config else "libegk.so.0"
    if _config and _config.LIBRARY_DIR:
        yield os.path.normpath(os.path.join(here, _config.LIBRARY_DIR, name))
    env = os.environ.get("EGK_LIBRARY")
    if env:
        yield os.path.join(env, name) if os.path.isdir(env) else env
    yield name


def _load():
    tried = []
    for path in _candidates():
        if os.sep in path and not os.path.exists(path):
            tried.append(path + " (no such file)")
            continue
        try:
            return ctypes.CDLL(path), path
        except OSError as error:
            tried.append("%s (%s)" % (path, error))
    raise ImportError("egk: libegk not found; tried " + "; ".join(tried) +
                      ". Set EGK_LIBRARY to libegk.so.0 or to its folder.")


lib, library_path = _load()

# ---- prototypes ----------------------------------------------------------------------------------

_S = c_int  # egk_status
_H = c_void_p  # every handle
_P = c_void_p  # data pointers are passed as addresses (numpy arrays' .ctypes.data)


def _proto(name, restype, *argtypes):
    function = getattr(lib, name)
    function.restype = restype
    function.argtypes = list(argtypes)


_proto("egk_status_string", c_char_p, c_int)
_proto("egk_last_error_message", c_char_p)
_proto("egk_version", c_uint)
_proto("egk_version_string", c_char_p)
_proto("egk_context_create", _S, POINTER(_H))
_proto("egk_context_release", None, _H)
_proto("egk_context_set_points", _S, _H, _P, _P, _P, c_size_t, c_size_t, c_int)
_proto("egk_context_set_values", _S, _H, _P, c_size_t, c_size_t, c_int)
_proto("egk_context_set_ghost_points", _S, _H, _P, c_size_t, c_size_t, c_int)
_proto("egk_context_set_tetrahedra", _S, _H, _P, c_size_t, c_int)
_proto("egk_context_set_structured", _S, _H, c_size_t, c_size_t, c_size_t)
_proto("egk_context_get_info", _S, _H, POINTER(c_size_t), POINTER(c_int), POINTER(c_int))
for _name, _struct in (("egk_fit_options_default_v2", FitOptions), ("egk_refine_options_default", RefineOptions),
                       ("egk_eval_options_default", EvalOptions),
                       ("egk_render_options_default_v2", RenderOptions),
                       ("egk_read_options_default_v2", ReadOptions), ("egk_load_options_default", LoadOptions),
                       ("egk_export_options_default_v2", ExportOptions)):
    _proto(_name, _S, POINTER(_struct))
for _name, _struct in (("egk_fit_options_check", FitOptions), ("egk_refine_options_check", RefineOptions),
                       ("egk_eval_options_check", EvalOptions), ("egk_render_options_check", RenderOptions),
                       ("egk_export_options_check", ExportOptions)):
    _proto(_name, _S, POINTER(_struct))
_proto("egk_fit", _S, _H, POINTER(FitOptions), POINTER(_H))
_proto("egk_ensemble_release", None, _H)
_proto("egk_ensemble_count", _S, _H, POINTER(c_size_t))
_proto("egk_ensemble_get_kernel", _S, _H, c_size_t, _P)
_proto("egk_ensemble_get_stats", _S, _H, POINTER(FitStats))
_proto("egk_ensemble_from_kernels", _S, _H, POINTER(FitOptions), _P, c_size_t, POINTER(_H))
_proto("egk_ensemble_set_values", _S, _H, _P, c_size_t, c_size_t)
_proto("egk_ensemble_refine", _S, _H, POINTER(RefineOptions), POINTER(RefineStats))
_proto("egk_evaluate", _S, _H, POINTER(EvalOptions), POINTER(_H))
_proto("egk_volume_get_stats", _S, _H, POINTER(EvalStats))
_proto("egk_volume_copy_field", _S, _H, c_int, _P, c_size_t)
_proto("egk_volume_release", None, _H)
_proto("egk_ensemble_sample", _S, _H, POINTER(EvalOptions), _P, _P, _P, c_size_t, c_size_t, _P, _P)
_proto("egk_ensemble_cell_points", _S, _H, c_size_t, c_uint64, _P, _P)
_proto("egk_render", _S, _H, POINTER(RenderOptions), POINTER(_H))
_proto("egk_image_get_info", _S, _H, POINTER(ImageInfo))
_proto("egk_image_copy_channel", _S, _H, c_int, _P, c_size_t)
_proto("egk_image_copy_rgba8", _S, _H, _P, c_size_t)
_proto("egk_image_release", None, _H)
_proto("egk_plugin_count", _S, POINTER(c_size_t))
_proto("egk_plugin_get_info", _S, c_size_t, POINTER(PluginInfo))
_proto("egk_read_file", _S, _H, c_char_p, POINTER(ReadOptions))
_proto("egk_ensemble_load", _S, _H, c_char_p, POINTER(LoadOptions), POINTER(FitOptions), POINTER(_H))
_proto("egk_export_file", _S, _H, c_char_p, POINTER(ExportOptions))
_proto("egk_merge_files", _S, POINTER(c_char_p), c_size_t, c_char_p, POINTER(ExportOptions))

_DEFAULTS = {
    FitOptions: lib.egk_fit_options_default_v2,
    RefineOptions: lib.egk_refine_options_default,
    EvalOptions: lib.egk_eval_options_default,
    RenderOptions: lib.egk_render_options_default_v2,
    ReadOptions: lib.egk_read_options_default_v2,
    LoadOptions: lib.egk_load_options_default,
    ExportOptions: lib.egk_export_options_default_v2,
}


def defaults(struct):
    """A new option struct filled by the library's own default function (the _v2 one where there is
    one), refused if the library's struct_size is not the size ctypes built (a library of another
    version than this package)."""
    options = struct()
    status = _DEFAULTS[struct](ctypes.byref(options))
    if status != 0:
        raise RuntimeError("egk: %s failed (status %d)" % (_DEFAULTS[struct].__name__, status))
    if options.struct_size != ctypes.sizeof(struct):
        raise RuntimeError("egk: %s sets struct_size %d, this package's %s has %d bytes (library %s)" %
                           (_DEFAULTS[struct].__name__, options.struct_size, struct.__name__,
                            ctypes.sizeof(struct), library_path))
    return options


def sized(struct):
    """An output struct with its struct_size set."""
    out = struct()
    out.struct_size = ctypes.sizeof(struct)
    return out


def as_bytes(text):
    """A path or name for a const char*: None stays NULL."""
    return None if text is None else os.fsencode(text)
