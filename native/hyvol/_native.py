"""The native core, imported in this one place: a core that cannot load (a wheel built for
another Python or platform, a damaged install) is one line naming the cause, raised where
it is first needed, never a traceback from deep inside an import."""
from __future__ import annotations

from .errors import NativeError

_core = None


def core():
    """The ``hyvol._core`` module, or a NativeError that says why it cannot load."""
    global _core
    if _core is None:
        try:
            from . import _core as module
        except ImportError as e:
            why = (str(e).strip().splitlines() or [type(e).__name__])[0]
            raise NativeError(f"hyvol's native core (hyvol._core) cannot be loaded: {why}; reinstall hyvol "
                              "for this Python") from None
        _core = module
    return _core


class _OnFirstUse:
    """``core()``'s attributes, looked up when used: a module may name the core at import time
    and still fail, if it must, at the call that needs it."""

    def __getattr__(self, name):
        return getattr(core(), name)


lazy_core = _OnFirstUse()
