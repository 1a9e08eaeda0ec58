"""hyvol: fast, exact direct volume rendering of sparse volumes.

The public surface, plain on purpose::

    vol = hyvol.load("bonsai_256x256x256_uint8.raw")
    tf = hyvol.tf.default_for(vol)
    index = hyvol.build(vol, tf, "hybrid-pc")
    rgba, stats, counts = hyvol.render(index, tf, camera)
"""
from typing import TYPE_CHECKING

from . import errors, progress, tf
from .errors import HyvolError
from .tf import TransferFunction
from .volume import Volume

if TYPE_CHECKING:  # the names __getattr__ loads on first use, as type checkers should see them
    from . import camera, generate, io, rendering
    from .camera import Camera
    from .index import Index, build
    from .io import load
    from .rendering import Renderer, render
    from .rendering.warp_backend import threads_at_most as cpu_threads

__version__ = "0.1.0"

METHODS = ("naive", "grid", "kd-shallow", "kd-deep", "hybrid-mm", "hybrid-pc", "auto")


def __getattr__(name):
    # Heavier parts load on first use, so `import hyvol` stays cheap (the add-on's
    # register() imports it) and a missing optional piece fails where it is needed.
    import importlib
    lazy = {
        "load": ("io", "load"), "io": ("io", None), "generate": ("generate", None),
        "build": ("index", "build"), "Index": ("index", "Index"),
        "render": ("rendering", "render"), "Renderer": ("rendering", "Renderer"), "rendering": ("rendering", None),
        "Camera": ("camera", "Camera"), "camera": ("camera", None), "index": ("index", None),
        "cpu_threads": ("rendering.warp_backend", "threads_at_most"),
    }
    if name not in lazy:
        raise AttributeError(f"module 'hyvol' has no attribute {name!r}")
    mod_name, attr = lazy[name]
    mod = importlib.import_module(f".{mod_name}", __name__)
    return mod if attr is None else getattr(mod, attr)
