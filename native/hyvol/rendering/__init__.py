"""Rendering: ``hyvol.render`` for one frame, ``hyvol.Renderer`` for many (DESIGN.md §5–§7).

A Renderer keeps the backend's state between frames: the volume is uploaded once, a TF
change uploads only the TF and the index structures that changed, a camera change
uploads only the camera and the leaf order. Backends: ``cuda`` (native/cuda, module
hyvol._cuda) and ``cpu`` (Warp); ``auto`` takes CUDA when a device works, else the CPU
with a one-line warning.
"""
from __future__ import annotations

import dataclasses
import functools
import sys
import threading
import time

import numpy as np

from ..errors import BudgetError, CameraError, DeviceError, MethodError
from .frame import (FILTERS, METHOD_IDS, NEEDS, check_options, frame_params, skips_empty_cubes, sorted_leaf_boxes,
                    walks_cell_blocks, walks_sub_cells)

BACKENDS = ("auto", "cuda", "cpu")
STATS_KEYS = ("method", "backend", "filter", "step", "ert", "width", "height", "build_ms", "render_ms",
              "samples", "steps", "leaves", "nodes", "height_tree", "index_bytes")


def _warn(msg):
    print(f"hyvol: warning: {msg}", file=sys.stderr)


def cuda_status() -> tuple[bool, str]:
    """Whether the CUDA engine can render here, and if not, why (one line)."""
    try:
        from .. import _cuda
    except ImportError as e:
        return False, f"the CUDA engine is not built into this package ({e})"
    ok, why = _cuda.device_status()
    return bool(ok), str(why)


def _make_backend(backend: str, filter: str, threads=None):
    if backend not in BACKENDS:
        raise MethodError(f"unknown backend {backend!r} (choose auto, cuda or cpu)")
    if backend in ("auto", "cuda"):
        ok, why = cuda_status()
        if ok:
            from .cuda_backend import CudaBackend
            return CudaBackend()
        if backend == "cuda":
            raise DeviceError(f"CUDA backend unavailable: {why}")
        _warn(f"no usable CUDA device ({why}); rendering on the CPU")
    from .warp_backend import WarpBackend
    return WarpBackend(threads)


def _locked(method):
    @functools.wraps(method)
    def call(self, *args, **kwargs):
        with self.lock:
            return method(self, *args, **kwargs)
    return call


def _is_index(obj) -> bool:
    return hasattr(obj, "sorted_leaves") and hasattr(obj, "volume")


class Renderer:
    """Renders one volume with one method, frame after frame.

    ``source`` is a Volume or an Index (``hyvol.build``). With a Volume and a method that
    skips, the index is built here (its time is ``build_ms`` in the stats). ``threads`` sizes
    the CPU backend's pool (default: every core).

    A Renderer may be shared between threads: each call runs alone, under ``lock``, so no
    frame ever sees half of a TF or method change. Hold ``lock`` (a reentrant lock) to keep
    several calls together, e.g. a TF change and the bands of one frame.
    """

    def __init__(self, source, tf, method: str = "hybrid-pc", backend: str = "auto", filter: str = "sw",
                 threads: int | None = None):
        from ..tf import TransferFunction
        if not isinstance(tf, TransferFunction):
            raise MethodError("tf must be a hyvol.TransferFunction")
        if method != "auto" and method not in METHOD_IDS:
            raise MethodError(f"unknown method {method!r} (choose from {', '.join(METHOD_IDS)}, auto)")
        if filter not in FILTERS:
            raise MethodError(f"unknown filter {filter!r} (choose hw or sw)")
        self.index = source if _is_index(source) else None
        self.volume = self.index.volume if self.index is not None else source
        from ..volume import Volume
        if not isinstance(self.volume, Volume):
            raise MethodError("render needs a hyvol.Volume or an Index from hyvol.build")
        self.lock = threading.RLock()
        self.tf = tf
        self.filter = filter
        #: hybrid-pc walks the 4³ sub-cells of each occupied 16³ cell (the index's
        #: ``cell_submask``) and marches only the occupied ones (True), or marches whole cells
        #: (False), each clipped to its box (``cell_box``, the tight box of its non-empty voxel
        #: cells). None: where it is measured
        #: to pay (``frame.walks_sub_cells``): on the CPU, not on CUDA. Same image either way.
        self.sub_cells = None
        #: hybrid-pc first walks blocks of 4³ cells (the index's ``cell_blockmask``) and walks
        #: the cells of the occupied ones only (True), or walks every cell (False). None: where
        #: it is measured to pay (``frame.walks_cell_blocks``). Same image either way.
        self.cell_blocks = None
        #: hybrid-pc's cell walk leaves the cube of empty cells around an empty cell (the
        #: index's ``cell_skip``) in one step (True) or crosses its cells one by one (False).
        #: None: where it is measured to pay (``frame.skips_empty_cubes``). Same image either way.
        self.cell_skip = None
        self.build_ms = 0.0
        self._threads = threads
        self._asked = backend
        self.backend = _make_backend(backend, filter, threads)
        if filter not in self.backend.filters:
            # Warp has only the software filter: say so instead of silently changing it.
            raise MethodError(f"the {self.backend.name} backend has no {filter!r} filter (use sw)")
        self._upload_volume(backend)
        self.method = None
        self.set_method(method)

    def _upload_volume(self, asked):
        try:
            self.backend.set_volume(self.volume, (self.filter,))
        except (DeviceError, BudgetError) as e:
            # Only `auto` may move the work, and only where the CPU has the filter asked for.
            if asked != "auto" or self.backend.name != "cuda" or self.filter != "sw":
                raise
            _warn(f"{e}; rendering on the CPU")
            from .warp_backend import WarpBackend
            self.backend = WarpBackend(self._threads)
            self.backend.set_volume(self.volume)
        self.backend.set_tf(self.tf)

    # ----- state changes -------------------------------------------------------------
    @_locked
    def set_source(self, source, method: str | None = None):
        """Another volume or index for this renderer, e.g. the next frame of a sequence: the
        backend (and on CUDA its buffers, where the sizes allow) carries over. ``method``
        defaults to an index's own, else the renderer's."""
        index = source if _is_index(source) else None
        volume = index.volume if index is not None else source
        from ..volume import Volume
        if not isinstance(volume, Volume):
            raise MethodError("render needs a hyvol.Volume or an Index from hyvol.build")
        self.index, self.volume = index, volume
        self._upload_volume(self._asked)
        self.set_method(method or (index.method if index is not None else self.method))

    @_locked
    def set_method(self, method: str):
        if method != "auto" and method not in METHOD_IDS:
            raise MethodError(f"unknown method {method!r} (choose from {', '.join(METHOD_IDS)}, auto)")
        need_index = method == "auto" or NEEDS[method]
        if need_index and (self.index is None or self.index.method != method):
            from ..index import build
            t0 = time.perf_counter()
            self.index = build(self.volume, self.tf, method)
            self.build_ms = (time.perf_counter() - t0) * 1e3
        self.method = self.index.method if method == "auto" else method
        if NEEDS[self.method]:
            with self.index.lock:
                self._tf_index()
                self.backend.set_index(self.index, self.method)

    def _tf_index(self) -> bool:
        # An index built for another TF is brought up to date before its structures are read
        # (another renderer sharing the index may have moved it to its own TF).
        if self.index.tf is self.tf or self.index.tf.fingerprint() == self.tf.fingerprint():
            return False
        t0 = time.perf_counter()
        self.index.update_tf(self.tf)
        self.build_ms = (time.perf_counter() - t0) * 1e3
        return True

    @_locked
    def set_spacing(self, spacing):
        """A new voxel size for the same voxels and index (the Blender add-on folds an object's
        scale into the spacing this way). The CPU backend uploads nothing; the CUDA engine
        takes the spacing with the voxels, so there they go up once more."""
        vol = dataclasses.replace(self.volume, spacing=tuple(spacing))
        if vol.spacing != self.volume.spacing:
            self.volume = vol
            self.backend.set_spacing(vol.spacing)

    @_locked
    def set_tf(self, tf):
        """A new TF: uploads the TF table and only the index structures that changed."""
        if tf is self.tf or tf.fingerprint() == self.tf.fingerprint():
            self.tf = tf
            return
        self.tf = tf
        self.backend.set_tf(tf)
        if NEEDS[self.method]:
            with self.index.lock:
                self._tf_index()
                self.backend.set_index(self.index, self.method)

    # ----- frames --------------------------------------------------------------------
    def _sub_cells(self) -> bool:
        if self.sub_cells is not None:
            return bool(self.sub_cells)
        return walks_sub_cells(self.backend.name)

    def _leaf_cell_occupancy(self) -> float:
        occupied = self.index.stats.get("leaf_cell_occupancy") if self.index is not None else None
        return occupied if occupied is not None else 1.0

    def _cell_blocks(self) -> bool:
        if self.cell_blocks is not None:
            return bool(self.cell_blocks)
        empty = self.index.stats.get("empty_block_fraction") if self.index is not None else None
        return empty is not None and walks_cell_blocks(self.backend.name, 1.0 - empty)

    @_locked
    def render(self, camera, step: float = 1.0, ert: float = 0.99, counters: bool = False):
        from ..camera import Camera
        if not isinstance(camera, Camera):
            raise CameraError("camera must be a hyvol.Camera (Camera.load or Camera.from_json)")
        step, ert = check_options(self.method, self.filter, step, ert)
        t0 = time.perf_counter()
        fp = frame_params(camera, self.volume, step, ert)
        fp.sub_cells = self._sub_cells()
        fp.cell_blocks = self._cell_blocks()
        fp.cell_skip = (bool(self.cell_skip) if self.cell_skip is not None
                        else skips_empty_cubes(self.backend.name, fp.sub_cells, self._leaf_cell_occupancy()))
        from ..limits import check_frame
        check_frame(fp, counters)
        if NEEDS[self.method]:
            with self.index.lock:     # an index shared with other renderers holds still meanwhile
                if self._tf_index():
                    self.backend.set_index(self.index, self.method)
                if "leaves" in NEEDS[self.method]:
                    self.backend.set_leaves(sorted_leaf_boxes(self.index, camera, self.volume))
                rgba, counts, ms = self.backend.render(fp, self.method, self.volume, counters, self.filter)
        else:
            rgba, counts, ms = self.backend.render(fp, self.method, self.volume, counters, self.filter)
        frame_ms = (time.perf_counter() - t0) * 1e3
        return rgba, self._stats(fp, ms, counts, frame_ms), counts

    def _stats(self, fp, ms, counts, frame_ms):
        ist = dict(getattr(self.index, "stats", {}) or {}) if NEEDS[self.method] else {}
        h, w = fp.shape
        return {
            "method": self.method, "backend": self.backend.name, "filter": self.filter,
            "step": fp.step, "ert": fp.ert if fp.ert <= 1 else 1.0, "width": w, "height": h,
            "build_ms": float(self.build_ms), "render_ms": float(ms),
            # beyond DESIGN.md §7: the whole call on the host clock (leaf order, upload, march,
            # and on CUDA the image's copy to the host, which render_ms leaves out)
            "frame_ms": float(frame_ms),
            "samples": int(counts["samples"].sum(dtype=np.int64)) if counts else None,
            "steps": int(counts["steps"].sum(dtype=np.int64)) if counts else None,
            # beyond DESIGN.md §7: samples with alpha > 0, the oracle an exact method meets
            "oracle": int(counts["nonempty"].sum(dtype=np.int64)) if counts else None,
            "leaves": int(ist.get("leaves", 0)), "nodes": int(ist.get("nodes", 0)),
            "height_tree": int(ist.get("height_tree", 0)), "index_bytes": int(ist.get("index_bytes", 0)),
            # beyond DESIGN.md §7: how the voxels are held and the bytes the backend holds of
            # them (the CPU reads the host's in place; the card holds its own copies)
            "storage": self.volume.storage,
            "resident_bytes": int(getattr(self.backend, "resident_bytes", self.volume.nbytes)),
            # a pool's form where it is read: the card's atlas, or the compact payload (the CPU's)
            "pool_layout": (getattr(self.backend, "pool_layout", None) or "compact")
            if self.volume.storage == "sparse" else None,
            # beyond DESIGN.md §7: the voxels' type where they are read (the card holds a float
            # volume of halves as float16)
            "voxel_dtype": getattr(self.backend, "voxel_dtype", None) or str(self.volume.dtype),
        }


def render(source, tf, camera, method: str = "hybrid-pc", backend: str = "auto", filter: str = "sw",
           step: float = 1.0, ert: float = 0.99, counters: bool = False):
    """Render one frame: ``(rgba (H, W, 4) float32 premultiplied, stats dict, counts or None)``.

    ``counts`` is ``{"samples", "steps", "nonempty"}``, each ``(H, W) int32``, when ``counters``:
    volume reconstructions, cells / nodes / leaves visited, and the samples whose alpha was > 0
    (the oracle's count, which every exact method equals). In ``stats``, ``render_ms`` is the
    march alone (on CUDA the kernel, by CUDA events) and ``frame_ms`` the whole call on the
    host clock, the image's copy back included.
    """
    check_options("naive", filter, step, ert)
    return Renderer(source, tf, method, backend, filter).render(camera, step, ert, counters)
