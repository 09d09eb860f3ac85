"""Keyword arguments onto the C option structs. Each keyword is a CLI flag with '-' -> '_' (docs/cli.md;
--no-X flags are X=False); the struct starts from the library's defaults, a keyword sets one field
(or a few), and the ranges are checked by the library's egk_*_options_check with its messages."""

import numbers
import operator

# CLI flags that are spelt positively here.
_NEGATED = {"no_ghosts": "ghosts", "no_refine": "refine", "no_compact": "compact", "no_inside_only": "inside_only",
            "no_clip": "clip"}


def refuse_unknown(function, unknown, known, elsewhere=None):
    """TypeError naming the first unknown keyword (and what it is, where that helps)."""
    name = sorted(unknown)[0]
    if name in _NEGATED:
        hint = "; use %s=False" % _NEGATED[name]
    elif elsewhere and name in elsewhere:
        hint = "; it is a keyword of %s" % elsewhere[name]
    else:
        hint = "; %s takes %s" % (function, ", ".join(sorted(known)))
    raise TypeError("%s() got an unexpected keyword argument '%s'%s" % (function, name, hint))


def number(keyword, value):
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError("%s must be a number, got %r" % (keyword, value))
    return float(value)


def whole(keyword, value, lo, hi):
    """An integer in [lo, hi] (ctypes would wrap a negative number into an unsigned field silently)."""
    try:
        integer = operator.index(value)
    except TypeError:
        raise TypeError("%s must be a whole number, got %r" % (keyword, value)) from None
    if isinstance(value, bool) or not lo <= integer <= hi:
        raise ValueError("%s must be a whole number in [%d, %d], got %r" % (keyword, lo, hi, value))
    return integer


def unsigned(keyword, value):
    return whole(keyword, value, 0, 2**32 - 1)


def size(keyword, value):
    return whole(keyword, value, 0, 2**64 - 1)


def integer(keyword, value):
    return whole(keyword, value, -2**31, 2**31 - 1)


def flag(keyword, value):
    if not isinstance(value, (bool, numbers.Integral)) or value not in (0, 1):
        raise TypeError("%s must be True or False, got %r" % (keyword, value))
    return int(bool(value))


def choice(keyword, value, names):
    """The index of value in names ('-' and '_' alike: terms='first_order' or 'first-order')."""
    if isinstance(value, str):
        wanted = value.replace("_", "-").lower()
        for index, name in enumerate(names):
            if wanted == name.replace("_", "-"):
                return index
    raise ValueError("%s must be one of %s, got %r" % (keyword, ", ".join(names), value))


def vector(keyword, value, count=3):
    try:
        values = [number(keyword, v) for v in value]
    except TypeError:
        raise TypeError("%s must be %d numbers, got %r" % (keyword, count, value)) from None
    if len(values) != count:
        raise ValueError("%s must be %d numbers, got %r" % (keyword, count, value))
    return values


def pair(keyword, value, separator):
    """(a, b) or "AxB" (--size, --sphere) as two whole numbers."""
    if isinstance(value, str):
        parts = value.split(separator)
        if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
            raise ValueError("%s must be 'A%sB' or (A, B), got %r" % (keyword, separator, value))
        value = [int(p) for p in parts]
    if len(value) != 2:
        raise ValueError("%s must be 'A%sB' or (A, B), got %r" % (keyword, separator, value))
    return unsigned(keyword, value[0]), unsigned(keyword, value[1])


def text(keyword, value):
    if not isinstance(value, str):
        raise TypeError("%s must be a string, got %r" % (keyword, value))
    return value.encode()


METHODS = ("lm", "praxis", "pca", "isotropic")
ENERGIES = ("default", "paper")
TOPOLOGIES = ("auto", "delaunay", "cells")
TERMS = ("plain", "first-order", "interpolating")
PHASES = ("triangulate", "guides", "fit", "export")
RENDER_MODES = ("xray", "composite")
CHANNELS = ("weight", "value", "normalised")
FIELDS = ("weight", "value_sum", "density", "inside", "linear")
CELL_DATA = ("average", "centers")


def set_fit(options, keyword, value):
    """One fit keyword onto egk_fit_options; False if keyword is not one."""
    setters = {
        "method": lambda: setattr(options, "method", choice(keyword, value, METHODS)),
        "energy": lambda: setattr(options, "energy", choice(keyword, value, ENERGIES)),
        "topology": lambda: setattr(options, "topology", choice(keyword, value, TOPOLOGIES)),
        "terms": lambda: setattr(options, "terms", choice(keyword, value, TERMS)),
        "threads": lambda: setattr(options, "threads", unsigned(keyword, value)),
        "far_factor": lambda: setattr(options, "far_factor", number(keyword, value)),
        "axis_bound": lambda: setattr(options, "axis_bound", number(keyword, value)),
        "penalty": lambda: setattr(options, "penalty", number(keyword, value)),
        "tolerance": lambda: setattr(options, "tolerance", number(keyword, value)),
        "max_iterations": lambda: setattr(options, "max_iterations", integer(keyword, value)),
        "restarts": lambda: setattr(options, "restarts", integer(keyword, value)),
        "ghosts": lambda: setattr(options, "ghosts", flag(keyword, value)),
        "refine": lambda: setattr(options, "refine", flag(keyword, value)),
        "compact": lambda: setattr(options, "compact", flag(keyword, value)),
    }
    setter = setters.get(keyword)
    if setter is None:
        return False
    setter()
    return True


FIT_KEYWORDS = ("method", "energy", "topology", "terms", "threads", "far_factor", "axis_bound", "penalty",
                "tolerance", "max_iterations", "restarts", "ghosts", "refine", "compact", "faithful",
                "outside_weight", "cutoff", "warm_start", "progress")

# --faithful: the paper's method for every field not given by its own keyword.
FAITHFUL = {"method": "praxis", "energy": "paper", "ghosts": False, "refine": False, "terms": "plain",
            "compact": False}

EXPORT_KEYWORDS = ("format", "voxel_size", "vdb_threshold", "inside_only", "cutoff", "threads", "every",
                   "value_range", "region", "gltf_instancing", "gltf_splats", "sphere", "iso", "progress")


def set_export(options, keyword, value):
    if keyword == "format":
        options.format = None if value is None else text(keyword, value)
    elif keyword == "voxel_size":
        options.voxel_size = number(keyword, value)
    elif keyword == "vdb_threshold":
        options.threshold = number(keyword, value)
    elif keyword == "inside_only":
        options.inside_only = flag(keyword, value)
    elif keyword == "cutoff":
        options.cutoff = number(keyword, value)
    elif keyword == "threads":
        options.threads = unsigned(keyword, value)
    elif keyword == "every":
        options.every = size(keyword, value)
    elif keyword == "value_range":
        options.value_min, options.value_max = vector(keyword, value, 2)
    elif keyword == "region":
        if len(value) != 2:
            raise ValueError("region must be ((x0, y0, z0), (x1, y1, z1)), got %r" % (value,))
        options.region_min[:] = vector(keyword, value[0])
        options.region_max[:] = vector(keyword, value[1])
    elif keyword == "gltf_instancing":
        options.gltf_instancing = flag(keyword, value)
    elif keyword == "gltf_splats":
        options.gltf_splats = flag(keyword, value)
    elif keyword == "sphere":
        options.sphere_rings, options.sphere_segments = pair(keyword, value, "x")
    elif keyword == "iso":
        options.iso_level = number(keyword, value)
    else:
        return False
    return True


RENDER_KEYWORDS = ("mode", "size", "width", "height", "azimuth", "elevation", "zoom", "extent", "target",
                   "perspective", "cutoff", "threads", "sheets", "tf", "opacity_length", "shading",
                   "background", "clip", "channel")


def set_render(options, keyword, value):
    if keyword == "mode":
        options.mode = choice(keyword, value, RENDER_MODES)
    elif keyword == "size":
        options.width, options.height = pair(keyword, value, "x")
    elif keyword in ("width", "height"):
        setattr(options, keyword, unsigned(keyword, value))
    elif keyword in ("azimuth", "elevation", "zoom", "extent", "cutoff", "opacity_length"):
        setattr(options, keyword, number(keyword, value))
    elif keyword == "target":
        if value is None:
            options.use_target = 0
        else:
            options.target[:] = vector(keyword, value)
            options.use_target = 1
    elif keyword == "perspective":
        options.fov = 0.0 if value is None else number(keyword, value)
    elif keyword == "threads":
        options.threads = unsigned(keyword, value)
    elif keyword == "sheets":
        options.sheets = integer(keyword, value)
    elif keyword == "tf":
        options.transfer = None if value is None else text(keyword, value)
    elif keyword in ("shading", "clip"):
        setattr(options, keyword, flag(keyword, value))
    elif keyword == "background":
        options.background[:] = vector(keyword, value)
    else:
        return False
    return True


EVAL_KEYWORDS = ("grid", "dims", "origin", "spacing", "bounds", "resolution", "cutoff", "threads",
                 "density_only", "fields")

# Which function takes a keyword that another refuses (for the TypeError's hint).
ELSEWHERE = {}
for _keyword in EXPORT_KEYWORDS:
    ELSEWHERE.setdefault(_keyword, "Ensemble.export")
for _keyword in RENDER_KEYWORDS:
    ELSEWHERE.setdefault(_keyword, "Ensemble.render")
for _keyword in EVAL_KEYWORDS:
    ELSEWHERE.setdefault(_keyword, "Ensemble.evaluate")
for _keyword in FIT_KEYWORDS:
    ELSEWHERE.setdefault(_keyword, "egk.fit")
for _keyword in ("q", "variable", "step", "cell_data", "input_format"):
    ELSEWHERE[_keyword] = "egk.read"
