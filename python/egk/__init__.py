"""egk: 3D elliptical Gaussian kernels for irregular volume data, in Python.

A pure-Python package over libegk's C ABI (ctypes), numpy arrays in and out. docs/python.md is its
manual. Three lines that fit the Blunt Fin:

    import egk
    ensemble = egk.fit(egk.read("bluntfinxyz.bin", q="bluntfinq.bin"))
    ensemble.export("bluntfin.vdb")
"""

from ._lib import library_path, lib as _libegk
from .errors import (Error, Status, InvalidArgumentError, NullPointerError, StructSizeError, TooFewPointsError,
                     DegenerateError, NonfiniteError, CancelledError, OutOfMemoryError, IOError, FormatError,
                     PluginError, NotFoundError, OutOfRangeError, InternalError)
from ._core import (Dataset, Ensemble, Volume, read, fit, load_kernels, plugins, merge, KERNEL_FLAGS,
                    KERNEL_DTYPE)

version = _libegk.egk_version_string().decode()  # of the library loaded
version_number = _libegk.egk_version()  # EGK_VERSION_NUMBER: major * 10000 + minor * 100 + patch
__version__ = version

__all__ = ["Dataset", "Ensemble", "Volume", "read", "fit", "load_kernels", "plugins", "merge", "version",
           "version_number", "library_path", "KERNEL_FLAGS", "KERNEL_DTYPE", "Error", "Status",
           "InvalidArgumentError", "NullPointerError", "StructSizeError", "TooFewPointsError", "DegenerateError",
           "NonfiniteError", "CancelledError", "OutOfMemoryError", "IOError", "FormatError", "PluginError",
           "NotFoundError", "OutOfRangeError", "InternalError"]
