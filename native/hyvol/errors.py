"""Exception types of the engine's API.

Every problem with the user's input raises a subclass of :class:`HyvolError` whose
message is one line naming the problem; the CLI prints it and exits non-zero, the
add-on reports it and cancels the operator.
"""


class HyvolError(Exception):
    """Base class of every error hyvol raises about its input or its devices."""


class VolumeError(HyvolError):
    """A volume file or array that cannot be used (size, type, values, grids)."""


class TransferFunctionError(HyvolError):
    """A transfer function that is malformed or out of range."""


class CameraError(HyvolError):
    """A camera that is degenerate or malformed."""


class MethodError(HyvolError):
    """An unknown method, backend or filter name."""


class DeviceError(HyvolError):
    """A device that is missing or cannot hold the work (no CUDA, out of memory)."""


class OutputError(HyvolError):
    """An output path hyvol cannot or must not write (it names an input, or another output)."""


class BudgetError(HyvolError):
    """Work or memory beyond the stated budget (hyvol.limits), checked before it starts."""


class Cancelled(HyvolError):
    """Work stopped because its caller asked (Esc, Ctrl-C, a newer viewport frame); nothing
    half made is kept (hyvol.progress)."""


class NativeError(HyvolError):
    """hyvol's native core cannot be loaded in this Python (hyvol._native)."""
