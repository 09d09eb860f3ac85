"""Dataset, Ensemble, Volume: numpy arrays over egk's handles (egk_context, egk_ensemble, egk_volume,
egk_image)."""

import ctypes
import os
from ctypes import byref, c_int, c_size_t, c_void_p

import numpy as np

from . import _lib
from . import _options as opt
from ._lib import lib
from .errors import check

_BORROW, _COPY = 0, 1
_KERNEL_SIZE = ctypes.sizeof(_lib.Kernel)
KERNEL_DTYPE = np.dtype(_lib.Kernel)

_FLAG_NAMES = {1: "duplicate", 2: "pca_fallback", 4: "bounded", 8: "degenerate", 16: "boundary",
               32: "far_guide", 64: "ghost_point", 128: "flattened"}


class _Progress:
    """A Python callable as egk_progress_callback: progress(phase, fraction) with phase a name
    ("triangulate", "guides", "fit", "export"); a true result cancels. An exception raised by the
    callable never reaches C: the call is cancelled and the exception raised again after it returns."""

    def __init__(self, function):
        if function is not None and not callable(function):
            raise TypeError("progress must be callable, got %r" % (function,))
        self.function = function
        self.error = None
        self.pointer = _lib.PROGRESS_CALLBACK(self._call) if function else _lib.PROGRESS_CALLBACK()

    def _call(self, user_data, phase, fraction):
        if self.error is not None:
            return 1
        try:
            name = opt.PHASES[phase] if 0 <= phase < len(opt.PHASES) else str(phase)
            return 1 if self.function(name, fraction) else 0
        except BaseException as error:  # noqa: B902 (KeyboardInterrupt too: it must not cross into C)
            self.error = error
            return 1

    def finish(self, code, function):
        """Raises the callable's exception if it raised one, else checks the status."""
        if self.error is not None:
            error, self.error = self.error, None
            raise error
        check(code, function)


def _enum_name(names, value):
    return names[value] if 0 <= value < len(names) else value


def _struct_dict(struct, enums=None):
    out = {}
    for name, _ in struct._fields_:
        if name == "struct_size":
            continue
        value = getattr(struct, name)
        if isinstance(value, ctypes.Array):
            value = list(value)
        if enums and name in enums:
            value = _enum_name(enums[name], value)
        out[name] = value
    return out


def _points_array(points):
    """An (n, 3) float64 C-contiguous array: the caller's own array where it already is one."""
    array = np.ascontiguousarray(points, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError("points must be an (n, 3) array, got shape %s" % (array.shape,))
    return array


def _vector_array(values, count, name, dtype=np.float64):
    array = np.ascontiguousarray(values, dtype=dtype)
    if array.ndim != 1 or array.shape[0] != count:
        raise ValueError("%s must have one entry per point (%d), got shape %s" % (name, count, array.shape))
    return array


class Dataset:
    """The input of a fit (an egk_context): points, optional values, optional cells.

    Made by egk.read (a file, through egk's reader plugins) or by Dataset(points, values, cells, dims,
    ghost_points) from numpy arrays, which egk borrows without a copy where they are float64 (int64
    for cells) and C-contiguous: the Dataset keeps them alive, and they must not change until the fit.
    The C ABI has no getter for a context's arrays: a read Dataset knows only its counts (the fitted
    Ensemble's centers are the points, its values the point values)."""

    def __init__(self, points=None, values=None, cells=None, dims=None, ghost_points=None):
        handle = c_void_p()
        check(lib.egk_context_create(byref(handle)), "egk_context_create")
        self._handle = handle
        self._arrays = {}
        self.path = None
        if points is None:
            if values is not None or cells is not None or dims is not None or ghost_points is not None:
                raise ValueError("values, cells, dims and ghost_points need points")
            return
        self.set_points(points)
        if values is not None:
            self.set_values(values)
        if cells is not None and dims is not None:
            raise ValueError("give cells (tetrahedra) or dims (a structured grid), not both")
        if cells is not None:
            self.set_tetrahedra(cells)
        if dims is not None:
            self.set_structured(dims)
        if ghost_points is not None:
            self.set_ghost_points(ghost_points)

    # -- filling ----------------------------------------------------------------------------------
    def set_points(self, points):
        array = _points_array(points)
        base = array.ctypes.data
        check(lib.egk_context_set_points(self._handle, base, base + 8, base + 16, array.shape[0], 24, _BORROW),
              "egk_context_set_points")
        self._arrays = {"points": array}  # replacing the points clears the rest

    def set_values(self, values):
        array = _vector_array(values, self.count, "values")
        check(lib.egk_context_set_values(self._handle, array.ctypes.data, array.shape[0], 8, _BORROW),
              "egk_context_set_values")
        self._arrays["values"] = array

    def set_tetrahedra(self, cells):
        array = np.ascontiguousarray(cells, dtype=np.int64)
        if array.ndim != 2 or array.shape[1] != 4:
            raise ValueError("cells must be an (m, 4) array of point indices, got shape %s" % (array.shape,))
        check(lib.egk_context_set_tetrahedra(self._handle, array.ctypes.data, array.shape[0], _BORROW),
              "egk_context_set_tetrahedra")
        self._arrays["cells"] = array

    def set_structured(self, dims):
        nx, ny, nz = (opt.size("dims", d) for d in dims)
        check(lib.egk_context_set_structured(self._handle, nx, ny, nz), "egk_context_set_structured")
        self._arrays["dims"] = (nx, ny, nz)

    def set_ghost_points(self, flags):
        array = _vector_array(np.asarray(flags) != 0, self.count, "ghost_points", np.uint8)
        check(lib.egk_context_set_ghost_points(self._handle, array.ctypes.data, array.shape[0], 1, _BORROW),
              "egk_context_set_ghost_points")
        self._arrays["ghost_points"] = array

    # -- what it holds ----------------------------------------------------------------------------
    def _info(self):
        count, has_values, has_cells = c_size_t(), c_int(), c_int()
        check(lib.egk_context_get_info(self._handle, byref(count), byref(has_values), byref(has_cells)),
              "egk_context_get_info")
        return count.value, bool(has_values.value), bool(has_cells.value)

    @property
    def count(self):
        return self._info()[0]

    def __len__(self):
        return self.count

    @property
    def has_values(self):
        return self._info()[1]

    @property
    def has_cells(self):
        return self._info()[2]

    @property
    def points(self):
        """The (n, 3) points given as an array (None for a read Dataset: the C ABI does not give them)."""
        return self._arrays.get("points")

    @property
    def values(self):
        return self._arrays.get("values")

    @property
    def cells(self):
        return self._arrays.get("cells")

    @property
    def dims(self):
        return self._arrays.get("dims")

    def __repr__(self):
        count, has_values, has_cells = self._info()
        return "<egk.Dataset %s%d points%s%s>" % (self.path + ": " if self.path else "", count,
                                                   ", values" if has_values else "",
                                                   ", cells" if has_cells else "")

    def close(self):
        if self._handle:
            lib.egk_context_release(self._handle)
            self._handle = None
            self._arrays = {}

    def __del__(self):
        if getattr(self, "_handle", None) and lib is not None:
            lib.egk_context_release(self._handle)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def read(path, q=None, variable=None, step=0, cell_data="average", input_format=None):
    """Reads a file into a Dataset with egk's reader plugins (egk_read_file): the CLI's --q, --variable,
    --step (an index, -1 or "last" for the last), --cell-data ("average" or "centers") and
    --input-format (a reader's name; None = by the file's extension)."""
    options = _lib.defaults(_lib.ReadOptions)
    options.format = None if input_format is None else opt.text("input_format", input_format)
    options.aux_path = _lib.as_bytes(q)
    options.variable = None if variable is None else str(variable).encode()
    options.step = -1 if step == "last" else opt.integer("step", step)
    options.cell_data = opt.choice("cell_data", cell_data, opt.CELL_DATA)
    dataset = Dataset()
    check(lib.egk_read_file(dataset._handle, os.fsencode(path), byref(options)), "egk_read_file")
    dataset.path = os.fspath(path)
    return dataset


def _as_dataset(data, values, cells, dims):
    if isinstance(data, Dataset):
        if values is not None or cells is not None or dims is not None:
            raise ValueError("values, cells and dims go with points, not with a Dataset")
        return data
    if isinstance(data, (str, bytes, os.PathLike)):
        raise TypeError("fit takes a Dataset or points; read a file with egk.read(path)")
    return Dataset(data, values, cells, dims)


def _fit_options(kwargs):
    """egk_fit_options and egk_refine_options from fit's keywords; the refine options are None where
    egk_fit's own refinement (the defaults) applies."""
    unknown = set(kwargs) - set(opt.FIT_KEYWORDS)
    if unknown:
        opt.refuse_unknown("fit", unknown, opt.FIT_KEYWORDS, opt.ELSEWHERE)
    kwargs = dict(kwargs)
    if opt.flag("faithful", kwargs.pop("faithful", False)):
        for keyword, value in opt.FAITHFUL.items():
            kwargs.setdefault(keyword, value)
    options = _lib.defaults(_lib.FitOptions)
    refine = _lib.defaults(_lib.RefineOptions)
    defaults = (refine.outside_weight, refine.cutoff)
    for keyword, value in kwargs.items():
        if keyword == "outside_weight":
            refine.outside_weight = opt.number(keyword, value)
        elif keyword == "cutoff":
            refine.cutoff = opt.number(keyword, value)
        elif keyword == "warm_start":
            if value is not None and not isinstance(value, Ensemble):
                raise TypeError("warm_start must be an Ensemble or None, got %r" % (value,))
            options.warm_start = value._handle if value is not None else None
        elif keyword != "progress":
            opt.set_fit(options, keyword, value)
    refine.threads = options.threads
    check(lib.egk_fit_options_check(byref(options)), "egk_fit_options_check")
    if not options.refine:
        # as the CLI refuses --outside-weight and --cutoff with --no-refine: they would not act
        given = [keyword for keyword in ("outside_weight", "cutoff") if keyword in kwargs]
        if given:
            raise ValueError("%s acts only with refinement (refine is off here)" % " and ".join(given))
        return options, None
    if (refine.outside_weight, refine.cutoff) == defaults:
        return options, None
    check(lib.egk_refine_options_check(byref(refine)), "egk_refine_options_check")
    options.refine = 0  # refined below with these options instead of egk_fit's defaults
    return options, refine


def fit(data, values=None, cells=None, dims=None, **options):
    """Fits one kernel per point (egk_fit): data is a Dataset (egk.read) or an (n, 3) array of points,
    with values (n), cells ((m, 4) tetrahedra) or dims ((nx, ny, nz): the points are a structured grid,
    i fastest). Keywords are egk fit's flags (docs/python.md): method, energy, topology, terms, threads,
    far_factor, axis_bound, penalty, restarts, ghosts, refine, compact, faithful, outside_weight,
    cutoff, tolerance, max_iterations, warm_start, progress."""
    dataset = _as_dataset(data, values, cells, dims)
    fit_options, refine_options = _fit_options(options)
    progress = _Progress(options.get("progress"))
    fit_options.progress = progress.pointer
    handle = c_void_p()
    code = lib.egk_fit(dataset._handle, byref(fit_options), byref(handle))
    progress.finish(code, "egk_fit")
    ensemble = Ensemble(handle)
    if refine_options is not None:
        ensemble.refine(**{"cutoff": refine_options.cutoff, "outside_weight": refine_options.outside_weight,
                           "threads": refine_options.threads})
    return ensemble


def load_kernels(data, path, format=None, topology="auto", threads=0):
    """An Ensemble from a kernel file (the csv exporter's kernel CSV) for the points of data
    (egk_ensemble_load): the kernels as written, the mesh of topology built again."""
    dataset = _as_dataset(data, None, None, None)
    options = _lib.defaults(_lib.LoadOptions)
    options.format = None if format is None else opt.text("format", format)
    fit_options = _lib.defaults(_lib.FitOptions)
    opt.set_fit(fit_options, "topology", topology)
    opt.set_fit(fit_options, "threads", threads)
    handle = c_void_p()
    check(lib.egk_ensemble_load(dataset._handle, os.fsencode(path), byref(options), byref(fit_options),
                                byref(handle)), "egk_ensemble_load")
    return Ensemble(handle)


class Volume:
    """egk_evaluate's result: 3-D float64 arrays indexed [i, j, k] (point origin + (i, j, k) * spacing),
    one attribute per field evaluated (density, weight, value_sum, inside, linear), and .stats (the
    eq. 10 statistics of egk_eval_stats)."""

    def __init__(self, fields, stats):
        self.fields = fields
        self.stats = stats
        self.dims = tuple(stats["dims"])
        self.origin = tuple(stats["origin"])
        self.spacing = tuple(stats["spacing"])
        for name, array in fields.items():
            setattr(self, name, array)

    def __getitem__(self, name):
        return self.fields[name]

    def coordinates(self):
        """The grid's x, y, z axes (1-D arrays)."""
        return tuple(self.origin[a] + self.spacing[a] * np.arange(self.dims[a]) for a in range(3))

    def __repr__(self):
        return "<egk.Volume %dx%dx%d: %s>" % (self.dims + (", ".join(self.fields),))


class Ensemble:
    """Fitted kernels (an egk_ensemble), one per input point in input order. The kernel arrays
    (centers, axes, rotations, values, amplitudes, coefficients, gradients, ...) are read from the
    library in one pass on first use and read again after update_values or refine."""

    def __init__(self, handle):
        self._handle = handle
        self._kernels = None

    def close(self):
        if self._handle:
            lib.egk_ensemble_release(self._handle)
            self._handle = None

    def __del__(self):
        if getattr(self, "_handle", None) and lib is not None:
            lib.egk_ensemble_release(self._handle)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __len__(self):
        count = c_size_t()
        check(lib.egk_ensemble_count(self._handle, byref(count)), "egk_ensemble_count")
        return count.value

    def __repr__(self):
        return "<egk.Ensemble %d kernels>" % len(self)

    # -- the kernels ------------------------------------------------------------------------------
    @property
    def kernels(self):
        """Every egk_kernel as one numpy structured array (dtype KERNEL_DTYPE = egk.h's egk_kernel)."""
        if self._kernels is None:
            count = len(self)
            kernels = np.zeros(count, dtype=KERNEL_DTYPE)
            kernels["struct_size"] = _KERNEL_SIZE
            get, handle, base = lib.egk_ensemble_get_kernel, self._handle, kernels.ctypes.data
            for index in range(count):
                code = get(handle, index, base + index * _KERNEL_SIZE)
                if code:
                    check(code, "egk_ensemble_get_kernel")
            self._kernels = kernels
        return self._kernels

    def _field(self, name, shape=None):
        column = self.kernels[name]
        return np.ascontiguousarray(column if shape is None else column.reshape((-1,) + shape))

    @property
    def centers(self):
        return self._field("center")

    @property
    def axes(self):
        """(n, 3) semi-axes a >= b >= c of the 0.25 iso-surface."""
        return self._field("axes")

    @property
    def rotations(self):
        """(n, 3, 3): rotations[k][:, j] is the direction of axes[k][j] (world = center + R @ local)."""
        return self._field("rotation", (3, 3))

    @property
    def quadrics(self):
        return self._field("quadric", (3, 3))

    @property
    def values(self):
        return self._field("value")

    @property
    def amplitudes(self):
        return self._field("amplitude")

    @property
    def coefficients(self):
        return self._field("coefficient")

    @property
    def gradients(self):
        return self._field("gradient")

    @property
    def flags(self):
        """(n,) uint32 EGK_KERNEL_* bits (egk.KERNEL_FLAGS names them)."""
        return self._field("flags")

    @property
    def energies(self):
        return self._field("energy")

    @property
    def stats(self):
        """egk_fit_stats as a dict (enum fields by name)."""
        stats = _lib.sized(_lib.FitStats)
        check(lib.egk_ensemble_get_stats(self._handle, byref(stats)), "egk_ensemble_get_stats")
        return _struct_dict(stats, {"topology": opt.TOPOLOGIES, "method": opt.METHODS, "energy": opt.ENERGIES,
                                    "terms": opt.TERMS})

    # -- changing it ------------------------------------------------------------------------------
    def update_values(self, values):
        """New values, one per point, without refitting (egk_ensemble_set_values): the kernels' terms are
        computed again as the ensemble's were made."""
        array = _vector_array(values, len(self), "values")
        check(lib.egk_ensemble_set_values(self._handle, array.ctypes.data, array.shape[0], 8),
              "egk_ensemble_set_values")
        self._kernels = None

    def refine(self, cutoff=None, max_iterations=None, threads=None, outside_weight=None):
        """Partition-of-unity amplitudes (egk_ensemble_refine) with these options (None = default);
        returns egk_refine_stats as a dict."""
        options = _lib.defaults(_lib.RefineOptions)
        if cutoff is not None:
            options.cutoff = opt.number("cutoff", cutoff)
        if max_iterations is not None:
            options.max_iterations = opt.integer("max_iterations", max_iterations)
        if threads is not None:
            options.threads = opt.unsigned("threads", threads)
        if outside_weight is not None:
            options.outside_weight = opt.number("outside_weight", outside_weight)
        stats = _lib.sized(_lib.RefineStats)
        check(lib.egk_ensemble_refine(self._handle, byref(options), byref(stats)), "egk_ensemble_refine")
        self._kernels = None
        return _struct_dict(stats)

    # -- using it ---------------------------------------------------------------------------------
    def export(self, path, **options):
        """Writes the kernels with the exporter of path's extension or format= (egk_export_file).
        Keywords: egk fit's export flags (docs/python.md): format, voxel_size, vdb_threshold,
        inside_only, cutoff, threads, every, value_range, region, gltf_instancing, sphere, iso, progress."""
        unknown = set(options) - set(opt.EXPORT_KEYWORDS)
        if unknown:
            opt.refuse_unknown("export", unknown, opt.EXPORT_KEYWORDS, opt.ELSEWHERE)
        export_options = _lib.defaults(_lib.ExportOptions)
        for keyword, value in options.items():
            if keyword != "progress":
                opt.set_export(export_options, keyword, value)
        check(lib.egk_export_options_check(byref(export_options)), "egk_export_options_check")
        progress = _Progress(options.get("progress"))
        export_options.progress = progress.pointer
        code = lib.egk_export_file(self._handle, os.fsencode(path), byref(export_options))
        progress.finish(code, "egk_export_file")

    def _eval_options(self, cutoff=None, threads=None):
        options = _lib.defaults(_lib.EvalOptions)
        if cutoff is not None:
            options.cutoff = opt.number("cutoff", cutoff)
        if threads is not None:
            options.threads = opt.unsigned("threads", threads)
        return options

    def evaluate(self, grid=None, dims=None, origin=None, spacing=None, bounds=None, resolution=None,
                 cutoff=None, threads=None, density_only=False, fields=None, **unknown):
        """Resamples onto a regular grid (egk_evaluate) and returns a Volume. The grid: grid=N points
        per axis over the kernel centres' box (default 64, as egk eval --grid), or dims=(nx, ny, nz)
        with origin and spacing, or bounds=((x0, y0, z0), (x1, y1, z1)) with resolution=N or (nx, ny,
        nz) points per axis or spacing=h or (hx, hy, hz). fields: names of the arrays to copy (default
        all: density, weight, value_sum, inside, linear; density_only=True: the first three)."""
        if unknown:
            opt.refuse_unknown("evaluate", unknown, opt.EVAL_KEYWORDS, opt.ELSEWHERE)
        options = self._eval_options(cutoff, threads)
        options.density_only = opt.flag("density_only", density_only)
        if grid is not None:
            if dims is not None or bounds is not None:
                raise ValueError("give grid, dims or bounds, not several")
            options.grid = opt.size("grid", grid)
        elif dims is not None:
            if bounds is not None or origin is None or spacing is None:
                raise ValueError("dims needs origin and spacing (and no bounds)")
            options.dims[:] = [opt.size("dims", d) for d in dims]
            options.origin[:] = opt.vector("origin", origin)
            options.spacing[:] = opt.vector("spacing", np.broadcast_to(spacing, 3))
        elif bounds is not None:
            lo, hi = (np.asarray(opt.vector("bounds", b)) for b in bounds)
            if (resolution is None) == (spacing is None):
                raise ValueError("bounds needs resolution or spacing (one of them)")
            if resolution is not None:
                counts = [opt.size("resolution", r) for r in np.broadcast_to(resolution, 3)]
                if min(counts) < 2:
                    raise ValueError("resolution must be at least 2 points per axis")
                step = (hi - lo) / (np.asarray(counts) - 1)
            else:
                step = np.asarray(opt.vector("spacing", np.broadcast_to(spacing, 3)))
                if (step <= 0).any():
                    raise ValueError("spacing must be > 0")
                counts = [int(n) for n in np.floor((hi - lo) / step + 1e-9) + 1]
            options.dims[:] = counts
            options.origin[:] = list(lo)
            options.spacing[:] = list(step)
        elif origin is not None or spacing is not None or resolution is not None:
            raise ValueError("origin and spacing go with dims, resolution with bounds")
        names = list(fields) if fields is not None else list(opt.FIELDS[:3] if density_only else opt.FIELDS)
        # names as the library spells them ('value-sum' and 'Density' mean value_sum and density)
        names = [opt.FIELDS[opt.choice("fields", name, opt.FIELDS)] for name in names]
        check(lib.egk_eval_options_check(byref(options)), "egk_eval_options_check")
        volume = c_void_p()
        check(lib.egk_evaluate(self._handle, byref(options), byref(volume)), "egk_evaluate")
        try:
            stats = _lib.sized(_lib.EvalStats)
            check(lib.egk_volume_get_stats(volume, byref(stats)), "egk_volume_get_stats")
            dims = tuple(stats.dims)
            arrays = {}
            for name in names:
                # i fastest in memory: an [i, j, k] array is the buffer in Fortran order (no copy).
                array = np.empty(dims, dtype=np.float64, order="F")
                check(lib.egk_volume_copy_field(volume, opt.FIELDS.index(name), array.ctypes.data, array.size),
                      "egk_volume_copy_field")
                arrays[name] = array
            return Volume(arrays, _struct_dict(stats))
        finally:
            lib.egk_volume_release(volume)

    def sample(self, points, cutoff=None, threads=None, weights=False):
        """The ensemble's field at (n, 3) points (egk_ensemble_sample): values (n,), and with
        weights=True also the kernel sums (values, weights)."""
        array = _points_array(points)
        count = array.shape[0]
        values = np.empty(count)
        weight = np.empty(count) if weights else None
        base = array.ctypes.data
        options = self._eval_options(cutoff, threads)
        check(lib.egk_ensemble_sample(self._handle, byref(options), base, base + 8, base + 16, count, 24,
                                      values.ctypes.data, weight.ctypes.data if weights else None),
              "egk_ensemble_sample")
        return (values, weight) if weights else values

    def cell_points(self, count, seed=1):
        """count points drawn uniformly by volume inside the fit's tetrahedra, and the piecewise-linear
        interpolation of the values there (egk_ensemble_cell_points): (points (count, 3), linear)."""
        count = opt.size("count", count)
        points = np.empty((count, 3))
        linear = np.empty(count)
        check(lib.egk_ensemble_cell_points(self._handle, count, opt.size("seed", seed), points.ctypes.data,
                                           linear.ctypes.data), "egk_ensemble_cell_points")
        return points, linear

    def render(self, info=False, **options):
        """An image (egk_render): RGBA uint8 (height, width, 4), row 0 at the top, or with
        channel="value" / "weight" / "normalised" (X-ray) that channel as float64 (height, width).
        Keywords: egk render's flags (docs/python.md). info=True returns (image, egk_image_info dict)."""
        unknown = set(options) - set(opt.RENDER_KEYWORDS)
        if unknown:
            opt.refuse_unknown("render", unknown, opt.RENDER_KEYWORDS, opt.ELSEWHERE)
        render_options = _lib.defaults(_lib.RenderOptions)
        channel = options.get("channel")
        for keyword, value in options.items():
            if keyword != "channel":
                opt.set_render(render_options, keyword, value)
        if channel is not None and channel != "rgba":
            if render_options.mode != 0:
                raise ValueError("channel %r is an X-ray channel; composite images are RGBA" % (channel,))
            channel_index = opt.choice("channel", channel, opt.CHANNELS)
        check(lib.egk_render_options_check(byref(render_options)), "egk_render_options_check")
        image = c_void_p()
        check(lib.egk_render(self._handle, byref(render_options), byref(image)), "egk_render")
        try:
            image_info = _lib.sized(_lib.ImageInfo)
            check(lib.egk_image_get_info(image, byref(image_info)), "egk_image_get_info")
            shape = (image_info.height, image_info.width)
            if channel is None or channel == "rgba":
                pixels = np.empty(shape + (4,), dtype=np.uint8)
                check(lib.egk_image_copy_rgba8(image, pixels.ctypes.data, 0), "egk_image_copy_rgba8")
            else:
                pixels = np.empty(shape)
                check(lib.egk_image_copy_channel(image, channel_index, pixels.ctypes.data, pixels.size),
                      "egk_image_copy_channel")
        finally:
            lib.egk_image_release(image)
        return (pixels, _struct_dict(image_info)) if info else pixels


def plugins():
    """The loaded reader, exporter and kernel-reader plugins (egk_plugin_get_info), as dicts."""
    count = c_size_t()
    check(lib.egk_plugin_count(byref(count)), "egk_plugin_count")
    kinds = ("reader", "exporter", "kernel_reader")
    out = []
    for index in range(count.value):
        info = _lib.sized(_lib.PluginInfo)
        check(lib.egk_plugin_get_info(index, byref(info)), "egk_plugin_get_info")
        out.append({
            "kind": _enum_name(kinds, info.kind),
            "name": info.name.decode(),
            "extensions": [e for e in (info.extensions or b"").decode().split(";") if e],
            "description": (info.description or b"").decode(),
            "path": (info.path or b"").decode(),
        })
    return out


def merge(inputs, path, format=None, vdb_threshold=None, threads=None):
    """Combines files of one exporter (e.g. one vdb per MPI rank) into path (egk_merge_files)."""
    options = _lib.defaults(_lib.ExportOptions)
    opt.set_export(options, "format", format)
    if vdb_threshold is not None:
        opt.set_export(options, "vdb_threshold", vdb_threshold)
    if threads is not None:
        opt.set_export(options, "threads", threads)
    names = [os.fsencode(p) for p in inputs]
    array = (ctypes.c_char_p * len(names))(*names)
    check(lib.egk_merge_files(array, len(names), os.fsencode(path), byref(options)), "egk_merge_files")


KERNEL_FLAGS = dict(_FLAG_NAMES)
