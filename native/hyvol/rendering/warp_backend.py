"""The CPU backend: the Warp kernel of warp_kernels.py, launched per band of rows from a
thread pool, because Warp runs one CPU launch on one thread while a launch releases the
GIL (bench/results/cpu-2c/render_cpu-2c.csv, column threads, has the measurements).

The kernel module ships compiled inside the package (``warp_aot/<Warp version>/``, built
by native/warp_aot_build.py), so a fresh process renders its first frame without Warp's
compiler; with another Warp, or a build that had no Warp, it compiles at first use."""
from __future__ import annotations

import atexit
import contextlib
import os
import pathlib
import shutil
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor, wait

import numpy as np

from .. import progress
from .._native import core
from .frame import LEAF_METHODS, METHOD_IDS, NEEDS, leaf_box, lit_pixels

_lock = threading.Lock()
_wp = None
_cache_dir = None
# The kernels compiled when the wheel was built (native/warp_aot_build.py), per Warp version.
SHIPPED = pathlib.Path(__file__).resolve().parent / "warp_aot"
#: Pixels per Warp launch at most (a launch cannot be stopped once it runs). Each launch
#: also costs about 0.4 ms of Python holding the interpreter lock (packing the kernel's
#: arguments), so bands are no thinner than they need to be.
BAND_PIXELS = 16384
#: Samples one band may take at most (rows x width x the most samples a ray can take): a
#: frame of long rays gets thinner bands, so Ctrl-C waits out about a tenth of a second (a
#: sample costs a core some 50 ns), not a band of seconds.
BAND_SAMPLES = 4e6
#: Warp keeps array strides in 32 bits: the bytes of one x-y slice of a dense volume, at most
#: (a brick pool is marched as (bricks * 8, 8, 8) rows of 64 voxels and has no such limit).
MAX_SLICE_BYTES = 2**31 - 1
_share = threading.local()      # this thread's cap on band threads (threads_at_most)


@contextlib.contextmanager
def threads_at_most(n: int):
    """CPU renders started on this thread inside the block march on at most ``n`` threads
    (``hyvol.cpu_threads``).

    The viewport's worker leaves one core to Blender's UI thread: with every core marching,
    the UI thread waits for a core and for the interpreter lock (on 2 cores it woke 10 ms late
    at the median and over 30 ms in one frame of eight; with one core left, under 1 ms,
    ``tools/bench_viewport_worker.py``)."""
    before = getattr(_share, "n", None)
    _share.n = max(1, int(n))
    try:
        yield
    finally:
        _share.n = before


#: Where this process's CPU kernels came from: "shipped", "compiled" (at first launch,
#: cached in Warp's kernel cache) or None before the first CPU render.
kernel_origin = None


def set_kernel_cache_dir(path) -> None:
    """Keep the kernels Warp compiles under ``path`` (a folder; made if missing).

    By default Warp picks its cache ($WARP_CACHE_PATH, else the user's cache folder); where
    that cannot be made (a read-only or missing home on a farm worker) a private temporary
    folder is used instead. Kernels shipped with the package need no cache at all.
    """
    global _cache_dir
    with _lock:
        _cache_dir = os.fspath(path)
        if _wp is not None:
            from warp._src.build import init_kernel_cache
            init_kernel_cache(_cache_dir)


def warp():
    """Warp, initialised once, quietly, with the kernels loaded; None when it is not installed."""
    global _wp
    with _lock:
        if _wp is None:
            _preload_warp_libraries()
            with _loading_beside_the_ui():
                try:
                    import warp as wp
                except ImportError:
                    return None
                wp.config.quiet = True
                if _cache_dir is not None:
                    wp.config.kernel_cache_dir = _cache_dir
                elif "WARP_CACHE_PATH" not in os.environ and not _user_cache_writable():
                    wp.config.kernel_cache_dir = _private_cache()
                with _without_cpu_only_notice():
                    try:
                        wp.init()
                    except OSError:   # a cache folder that could not be made after all
                        wp.config.kernel_cache_dir = _private_cache()
                        wp.init()
                _load_shipped_kernels(wp)
            _wp = wp
    return _wp


@contextlib.contextmanager
def _loading_beside_the_ui():
    """Import and start Warp without starving the other threads of the interpreter lock.

    Warp's import runs a second of pure Python (its builtins, then the codegen of hyvol's
    kernels) and makes some 10^5 objects that live as long as the process. A UI thread that
    wants the lock meanwhile waited 25-55 ms at a time (Python 3.13, 2 cores) with the default
    5 ms switch interval, under 8 ms with 1 ms; and the collector ran a full pass over the
    heap in the middle of it (38 ms, more in Blender's larger heap). So for the block the
    interval is 1 ms and the collector waits; what the block made then joins the permanent
    generation (``gc.freeze``, undone at exit), which later full passes skip instead of walking
    it again."""
    import gc
    was_enabled, interval = gc.isenabled(), sys.getswitchinterval()
    gc.disable()
    sys.setswitchinterval(min(interval, 1e-3))
    try:
        yield
    finally:
        sys.setswitchinterval(interval)
        gc.freeze()
        # Handed back before the interpreter shuts down: a bpy 4.5 process whose heap stays
        # frozen through its final collection hangs at exit.
        atexit.register(gc.unfreeze)
        if was_enabled:
            gc.enable()


def _preload_warp_libraries() -> None:
    """Open Warp's native libraries with the interpreter lock released, before Warp opens them
    itself through ctypes, which holds the lock while the loader reads 320 MB (the viewport's
    worker thread loading Warp froze Blender's UI for 0.1-0.4 s). Where it cannot (no Warp, no
    native core, Windows) Warp loads them as it always does."""
    import importlib.util
    try:
        spec = importlib.util.find_spec("warp")
        from .. import _native
        from ..errors import NativeError
        core = _native.core()
    except (ImportError, ValueError, NativeError):
        return
    if spec is None or not spec.submodule_search_locations or not hasattr(core, "preload_library"):
        return
    for home in spec.submodule_search_locations:
        for name in ("warp.so", "warp-clang.so"):
            lib = os.path.join(home, "bin", name)
            if os.path.isfile(lib):
                core.preload_library(lib)


#: What Warp's native library prints, past `config.quiet`, on every machine without a CUDA
#: driver: hyvol uses Warp for the CPU only and says itself when there is no usable card.
_CPU_ONLY_NOTICE = b"Proceeding in CPU-only mode"


@contextlib.contextmanager
def _without_cpu_only_notice():
    """Run the block with file descriptor 2 caught, and pass on all it wrote but that notice."""
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):
        yield   # no usable descriptor 2 (some embedded interpreters): let it through
        return
    with tempfile.TemporaryFile() as caught:
        os.dup2(caught.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            caught.seek(0)
            kept = [line for line in caught.read().splitlines(keepends=True) if _CPU_ONLY_NOTICE not in line]
            if kept:
                os.write(2, b"".join(kept))


def _private_cache() -> str:
    """A cache folder of this process's own, removed at exit (a shared, fixed name in /tmp
    could be planted by another user)."""
    path = tempfile.mkdtemp(prefix="hyvol-warp-")
    atexit.register(shutil.rmtree, path, ignore_errors=True)
    return path


def _user_cache_writable() -> bool:
    """Whether the user's cache folder, where Warp keeps its cache by default, can be made."""
    root = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    try:
        os.makedirs(root, exist_ok=True)
    except OSError:
        return False
    return os.access(root, os.W_OK)


def _load_shipped_kernels(wp) -> None:
    global kernel_origin
    from . import warp_kernels
    kernel_origin = "compiled"
    if not SHIPPED.is_dir():
        return   # a build without Warp at hand shipped none: they compile at first use
    try:
        wp.load_aot_module(warp_kernels, device="cpu", module_dir=SHIPPED / wp.__version__)
    except Exception as e:   # a Warp other than the one they were built with, a damaged file
        from . import _warn
        why = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        _warn(f"the CPU kernels shipped with hyvol do not load with Warp {wp.__version__} ({why}); "
              f"compiling them once into {wp.config.kernel_cache_dir}")
        return
    kernel_origin = "shipped"


class WarpBackend:
    name = "cpu"
    filters = ("sw",)

    def __init__(self, threads: int | None = None):
        self.wp = warp()
        if self.wp is None:
            from ..errors import DeviceError
            raise DeviceError("the CPU backend needs warp-lang (pip install warp-lang)")
        from . import warp_kernels as K
        self.K = K
        self.threads = max(1, threads or os.cpu_count() or 1)
        self._pool = ThreadPoolExecutor(self.threads, thread_name_prefix="hyvol-band") if self.threads > 1 else None
        self.vol = None
        self._vol_key = None   # (storage, voxel type) of self.vol: which overload of march it launches
        self.table = None
        self._tf = None
        self._arrays = {}
        self._leaf_box = None    # (lo, hi) of this frame's leaves, None where there are none
        self._host = {}
        self._compiled = set()
        self.uploads = []   # names uploaded by the last set_* calls (tests read it)

    # ----- state ---------------------------------------------------------------------
    def _put(self, name, host, dtype, shape_dims=None):
        """Upload host array under name unless an equal one is already there."""
        old = self._host.get(name)
        if old is not None and old.shape == host.shape and old.dtype == host.dtype and np.array_equal(old, host):
            return
        self._host[name] = host.copy() if host.size < (1 << 26) else host
        self._arrays[name] = self.wp.array(host, dtype=dtype, device="cpu")
        self.uploads.append(name)

    def set_volume(self, volume, filters=("sw",)):
        """The voxels the frames march: ``volume.pool`` (a ``_core.BrickPool``) where it is
        set, read in place, else a copy of the dense ``volume.data``."""
        pool = getattr(volume, "pool", None)
        if pool is not None:
            self.vol = self._bricks(pool)
            self._vol_key = ("bricks", self.vol.payload.dtype)
            self.uploads.append("volume")
            return
        data = volume.data
        if data.dtype.name not in self.K.VOXEL_TYPES:
            data = data.astype(np.float32)   # float64 is marched in float32, like CUDA
        slice_bytes = data.shape[1] * data.shape[2] * data.dtype.itemsize
        if slice_bytes > MAX_SLICE_BYTES:
            from ..errors import DeviceError
            raise DeviceError(f"the CPU backend holds x-y slices of at most {MAX_SLICE_BYTES} bytes (Warp's strides "
                              f"are 32-bit); this volume's are {slice_bytes}: render it on CUDA")
        self.vol = self.wp.array(np.ascontiguousarray(data), dtype=self.K.VOXEL_TYPES[data.dtype.name], device="cpu")
        self._vol_key = ("dense", self.vol.dtype)
        self.uploads.append("volume")

    def _bricks(self, pool):
        """The pool's payload and tables as the kernel's ``Bricks*`` struct: Warp arrays over the
        pool's own memory (no copy; they keep the pool alive), except float64 voxels, which are
        marched in float32 like a dense float64 volume and so are converted once."""
        K, wp = self.K, self.wp
        payload, top, sub = pool.payload, pool.top, pool.sub
        if payload.dtype.name not in K.VOXEL_TYPES:
            payload = payload.astype(np.float32)
        # Warp indexes with 32-bit ints: the (k*4, 4, 4) payload and the slot table must fit them
        # (the dense 2 GiB slice limit does not apply: a payload row is 16 voxels).
        for name, n in (("payload rows", payload.shape[0]), ("slot table entries", sub.shape[0])):
            if n > 2**31 - 1:
                from ..errors import DeviceError
                raise DeviceError(f"the CPU backend indexes at most 2^31 - 1 {name}; this pool has {n}: "
                                  "render it on CUDA")
        name = payload.dtype.name
        b = K.BRICK_TYPES[name]()
        b.payload = self._view(payload, K.VOXEL_TYPES[name])
        b.top = self._view(top, wp.int32)
        b.sub = self._view(sub, wp.int32)
        b.mask = self._view(pool.mask, wp.uint8)
        b.base = self._view(pool.base, wp.int32)
        b.shift = int(pool.shift)
        # What the dense kernel's float(voxel) gives for a background voxel (exact: the pool's
        # background is a value of its voxel type; float64 rounds as astype(float32) does).
        b.bg = float(np.float32(pool.background))
        return b

    def _view(self, host, dtype):
        """A Warp array over host's memory (read-only numpy memory too: the kernels only read
        it); Warp keeps host, and through it the pool, alive as long as the array."""
        return self.wp.array(np.ascontiguousarray(host), dtype=dtype, device="cpu", copy=False)

    def set_spacing(self, spacing):
        pass   # every frame reads the spacing from the volume it is given

    def set_tf(self, tf):
        self._put("tf", tf.rgba.astype(np.float32), self.wp.vec4)
        t = self.K.Tf()
        t.n = tf.n
        t.vmin = float(tf.range[0])
        t.scale = float(tf.n / (tf.range[1] - tf.range[0]))
        t.floor = float(core().tf_floor(np.ascontiguousarray(tf.rgba, np.float32), float(tf.range[0]), float(tf.range[1])))
        self._tf = t

    def set_index(self, index, method):
        """Upload the structures the method reads (contract.NEEDS; only those that changed)."""
        wp = self.wp
        upload = {"nodes": (np.int32, wp.int32, (-1, 8)), "cell_submask": (np.uint64, wp.uint64, None),
                  "cell_blockmask": (np.uint64, wp.uint64, None), "cell_skip": (np.uint8, wp.uint8, None),
                  "cell_box": (np.uint32, wp.uint32, None),
                  "cell_minmax": (np.float32, wp.vec2, None), "range_tree": (np.float32, wp.float32, None)}
        for name in NEEDS[method]:
            if name == "leaves":
                continue          # per frame, through set_leaves
            dtype, wtype, shape = upload[name]
            host = np.ascontiguousarray(getattr(index, name), dtype=dtype)
            self._put(name, host if shape is None else host.reshape(shape), wtype)

    def set_leaves(self, boxes):
        self._leaf_box = leaf_box(boxes)
        self._put("leaves", boxes, self.wp.float32)

    def _grid(self, method, volume):
        K, wp = self.K, self.wp
        g = K.Grid()
        nx, ny, nz = volume.dims
        gd = [-(-n // K.CELL) for n in (nx, ny, nz)]
        g.dims = wp.vec3i(*gd)
        g.cell = wp.vec3(*[K.CELL * s for s in volume.spacing])
        g.sub_cell = wp.vec3(*[K.SUB_CELL * s for s in volume.spacing])
        empty3 = self._dummy("d_u64", np.zeros((1, 1, 1), np.uint64), wp.uint64)
        reads = NEEDS[method]
        g.submask = self._arrays.get("cell_submask", empty3) if "cell_submask" in reads else empty3
        g.blockmask = self._arrays.get("cell_blockmask", empty3) if "cell_blockmask" in reads else empty3
        no_box = self._dummy("d_u32", np.zeros((1, 1, 1), np.uint32), wp.uint32)
        g.cellbox = self._arrays.get("cell_box", no_box) if "cell_box" in reads else no_box
        no_skip = self._dummy("d_u8", np.zeros((1, 1, 1), np.uint8), wp.uint8)
        g.skip = self._arrays.get("cell_skip", no_skip) if "cell_skip" in reads else no_skip
        g.bdims = wp.vec3i(*[-(-n // K.CELL_BLOCK) for n in gd])
        g.block = wp.vec3(*[K.CELL_BLOCK * K.CELL * s for s in volume.spacing])
        mm = self._arrays.get("cell_minmax") if "cell_minmax" in reads else None
        g.minmax = mm if mm is not None else self._dummy("d_mm", np.zeros((1, 1, 1, 2), np.float32), wp.vec2)
        tree = self._arrays.get("range_tree") if "range_tree" in reads else None
        g.tree = tree if tree is not None else self._dummy("d_rt", np.zeros(1, np.float32), wp.float32)
        g.tree_p = (int(g.tree.shape[0]) + 1) // 2
        return g

    def _dummy(self, name, host, dtype):
        if name not in self._arrays:
            self._arrays[name] = self.wp.array(host, dtype=dtype, device="cpu")
        return self._arrays[name]

    # ----- frame ---------------------------------------------------------------------
    def _lit(self, fp, method):
        return lit_pixels(fp, method, self._leaf_box)

    def render(self, fp, method, volume, counters: bool, filter: str = "sw"):
        K, wp = self.K, self.wp
        f = K.Frame()
        f.eye, f.u, f.v, f.w = (wp.vec3(*map(float, x)) for x in (fp.eye, fp.u, fp.v, fp.w))
        f.sx, f.sy, f.ox, f.oy = (float(fp.plane[k]) for k in ("sx", "sy", "ox", "oy"))
        f.ortho = int(fp.ortho)
        f.x0, f.y0 = fp.window[0], fp.window[1]
        f.extent = wp.vec3(*map(float, fp.extent))
        f.inv_spacing = wp.vec3(*map(float, fp.inv_spacing))
        f.dims = wp.vec3i(*map(int, fp.dims))
        f.dt, f.step, f.ert, f.eps = float(fp.dt), float(fp.step), float(fp.ert), float(fp.eps)
        f.counters = int(counters)
        f.sub = int(fp.sub_cells)
        f.blocks = int(fp.cell_blocks)
        f.skip = int(fp.cell_skip)
        h, w = fp.shape
        image = wp.zeros((h, w, 4), dtype=wp.float32, device="cpu")
        if counters:
            samples = wp.zeros((h, w), dtype=wp.int32, device="cpu")
            steps = wp.zeros((h, w), dtype=wp.int32, device="cpu")
            nonempty = wp.zeros((h, w), dtype=wp.int32, device="cpu")
        else:
            samples = steps = nonempty = self._dummy("d_cnt", np.zeros((1, 1), np.int32), wp.int32)
        leaves = self._arrays.get("leaves") if method in LEAF_METHODS else None
        if leaves is None:
            leaves = self._dummy("d_leaves", np.zeros((0, 6), np.float32), wp.float32)
        nodes = self._arrays.get("nodes") if method == "kd-deep" else None
        if nodes is None:
            nodes = self._dummy("d_nodes", np.zeros((1, 8), np.int32), wp.int32)
        g = self._grid(method, volume)
        mid = METHOD_IDS[method]

        # Only the pixels whose rays can meet the volume box (the leaves' for the leaf methods)
        # are marched; the rest stay zero.
        bx0, by0, bx1, by1 = self._lit(fp, method)
        bw, bh = bx1 - bx0, by1 - by0

        def band(r0, r1):
            wp.launch(K.march, dim=(r1 - r0, bw), device="cpu",
                      inputs=[f, mid, r0, bx0, self.vol, self._tf, self._arrays["tf"], leaves, nodes, g,
                              image, samples, steps, nonempty])

        t0 = time.perf_counter()
        # Rows cost unevenly (empty sky vs. dense volume): many thin bands balance the pool.
        # Bands of at most BAND_PIXELS pixels and BAND_SAMPLES samples also bound what runs on
        # after Ctrl-C.
        per_ray = float(np.linalg.norm(fp.extent)) / float(fp.dt) + 1.0
        rows = int(max(1, min(BAND_PIXELS // max(bw, 1), BAND_SAMPLES // (max(bw, 1) * per_ray))))
        cap = getattr(_share, "n", None)
        par = self.threads if cap is None else min(cap, self.threads)   # bands at once
        nb = min(bh, max(par * 8 if self._pool and par > 1 else 1, -(-bh // rows)))
        edges = np.linspace(by0, by1, nb + 1).astype(int)   # no rows: no bands
        jobs = [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:]) if b > a]
        key = self._vol_key
        if key not in self._compiled and jobs:
            # The first launch may compile this volume type's overload: never from two threads,
            # and one row only, since the main thread cannot take Ctrl-C while it runs.
            a, b = jobs[0]
            band(a, a + 1)
            jobs = ([(a + 1, b)] if b > a + 1 else []) + jobs[1:]
            self._compiled.add(key)
        task = progress.current()      # a watcher hears of each band and may stop the rest
        if self._pool and 1 < par < self.threads:
            # At most `cap` bands at once: the pool's other threads wait, taking no core.
            gate, march = threading.Semaphore(par), band

            def band(r0, r1):
                with gate:
                    march(r0, r1)
        if self._pool and par > 1:
            futures = [self._pool.submit(band, a, b) for a, b in jobs]
            try:
                for i, fut in enumerate(futures):
                    fut.result()
                    task.report((i + 1) / len(futures))
                    task.check()
            except BaseException:
                # Ctrl-C (or a failed band): bands not yet started never start, and the
                # few running finish before the error goes on.
                for fut in futures:
                    fut.cancel()
                wait(futures)
                raise
        else:
            for i, (a, b) in enumerate(jobs):
                band(a, b)
                task.report((i + 1) / len(jobs))
                task.check()
        ms = (time.perf_counter() - t0) * 1e3
        counts = None
        if counters:
            counts = {"samples": samples.numpy(), "steps": steps.numpy(), "nonempty": nonempty.numpy()}
        return image.numpy(), counts, ms
