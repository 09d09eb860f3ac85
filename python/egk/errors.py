"""egk.Error and one subclass per egk_status (egk.h's status codes, whose numbers are pinned)."""

import enum

from ._lib import lib


class Status(enum.IntEnum):
    """egk_status: the name without EGK_/EGK_ERROR_, the number as in egk.h."""
    OK = 0
    INVALID_ARGUMENT = 1
    NULL_POINTER = 2
    STRUCT_SIZE = 3
    TOO_FEW_POINTS = 4
    DEGENERATE = 5
    NONFINITE = 6
    CANCELLED = 7
    OUT_OF_MEMORY = 8
    IO = 9
    FORMAT = 10
    PLUGIN = 11
    NOT_FOUND = 12
    OUT_OF_RANGE = 13
    INTERNAL = 14

    def __str__(self):
        return "EGK_%s%s (%d)" % ("" if self is Status.OK else "ERROR_", self.name, self.value)


class Error(Exception):
    """A failing egk call: .status (a Status: name and number), .message (egk_last_error_message of
    the call), .function (the C function that failed)."""

    def __init__(self, status, message, function=""):
        self.status = status
        self.message = message
        self.function = function
        super().__init__("%s: %s [%s]" % (function, message, status) if function else "%s [%s]" %
                         (message, status))


class InvalidArgumentError(Error, ValueError):
    pass


class NullPointerError(Error, ValueError):
    pass


class StructSizeError(Error):
    pass


class TooFewPointsError(Error, ValueError):
    pass


class DegenerateError(Error, ValueError):
    pass


class NonfiniteError(Error, ValueError):
    pass


class CancelledError(Error):
    pass


class OutOfMemoryError(Error, MemoryError):
    pass


class IOError(Error, OSError):  # noqa: A001 (egk.IOError, EGK_ERROR_IO; the builtin stays builtins.IOError)
    pass


class FormatError(Error, ValueError):
    pass


class PluginError(Error):
    pass


class NotFoundError(Error, LookupError):
    pass


class OutOfRangeError(Error, ValueError):
    pass


class InternalError(Error):
    pass


_CLASSES = {
    Status.INVALID_ARGUMENT: InvalidArgumentError,
    Status.NULL_POINTER: NullPointerError,
    Status.STRUCT_SIZE: StructSizeError,
    Status.TOO_FEW_POINTS: TooFewPointsError,
    Status.DEGENERATE: DegenerateError,
    Status.NONFINITE: NonfiniteError,
    Status.CANCELLED: CancelledError,
    Status.OUT_OF_MEMORY: OutOfMemoryError,
    Status.IO: IOError,
    Status.FORMAT: FormatError,
    Status.PLUGIN: PluginError,
    Status.NOT_FOUND: NotFoundError,
    Status.OUT_OF_RANGE: OutOfRangeError,
    Status.INTERNAL: InternalError,
}


def error_for(code, function):
    """The exception of a failed call, with the calling thread's egk_last_error_message (read at once:
    it is valid only until the next egk call on this thread)."""
    message = (lib.egk_last_error_message() or b"").decode("utf-8", "replace")
    try:
        status = Status(code)
    except ValueError:  # a code appended after this package was written
        return Error(code, message or "status %d" % code, function)
    if not message:
        message = lib.egk_status_string(code).decode()
    return _CLASSES.get(status, Error)(status, message, function)


def check(code, function):
    if code != 0:
        raise error_for(code, function)
