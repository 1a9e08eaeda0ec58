"""HyVol for Blender: registration only. The parts live in the modules imported below.

Installed as an extension this package is renamed (``bl_ext.<repo>.hyvol``), so every
import inside it is relative.
"""
import atexit

from . import engine, ops, preferences, props, ui, watch

# Properties come first (panels and operators read them); unregister runs in reverse.
_MODULES = (preferences, props, watch, ops, ui, engine)
_registered = False


def register():
    global _registered
    for mod in _MODULES:
        mod.register()
    _registered = True
    # A render engine still registered when a bpy 4.5 process exits makes it hang.
    atexit.register(_unregister_at_exit)


def unregister():
    global _registered
    if not _registered:
        # Already done at exit; Blender's own shutdown then disables the add-on again.
        return
    atexit.unregister(_unregister_at_exit)
    for mod in reversed(_MODULES):
        mod.unregister()
    _registered = False


def _unregister_at_exit():
    if _registered:
        try:
            unregister()
        except Exception:  # the interpreter is going away; nothing left to report to
            pass
