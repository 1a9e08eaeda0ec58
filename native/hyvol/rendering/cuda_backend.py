"""The CUDA backend: hyvol._cuda.Engine keeps the volume, TF and index on the card."""
from __future__ import annotations

import dataclasses

import numpy as np

from .. import contract, limits
from ..errors import DeviceError
from .frame import METHOD_IDS, NEEDS, leaf_box, lit_pixels

BUFFER_IDS = contract.BUFFER_IDS
#: How each index structure goes up (the leaves come per frame, through set_leaves).
_UPLOAD = {"nodes": (np.int32, (-1, 8)), "cell_submask": (np.uint64, None), "cell_blockmask": (np.uint64, None),
           "cell_minmax": (np.float32, None), "range_tree": (np.float32, None), "cell_skip": (np.uint8, None),
           "cell_box": (np.uint32, None)}
#: Bricks per edge of an atlas tile (native/src/pool_atlas.h): 1 or 2, or 0 for the smaller atlas.
ATLAS_TILE = 0
#: A pool for the sw filter alone goes up as the atlas where that fits, else compact; "compact"
#: sends it compact whatever fits (read when the pool goes up; the tests and probes set it).
SW_LAYOUT = "auto"


def as_halves(a: np.ndarray):
    """``a`` (float32) as float16 where every value converts exactly, else None.

    Such volumes are common: OpenVDB can write float grids as halves (simulation caches offer
    it to save space), and a file read back holds only half values, as the repository's
    smoke.vdb does. The card then holds them in half the bytes and reads the same floats: the
    ``sw`` images are the float32 copy's bit for bit, and the texture unit, which filters half
    texels in its own fixed-point way, keeps ``hw`` within that filter's tolerance. Checked and
    converted on the bits in one parallel pass (``_core.float_halves``), which stops at the
    first value no half holds."""
    if a.dtype != np.float32:
        return None
    from .._native import core
    src = np.ascontiguousarray(a)
    out = np.empty(src.shape, np.float16)
    return out if core().float_halves(src, out.view(np.uint16)) else None


def on_card(a: np.ndarray, halves: bool):
    """The array as it goes up: float64 as float32 (the card marches float32 either way), and
    where ``halves``, float32 as float16 if that is exact."""
    if a.dtype == np.float64:
        a = a.astype(np.float32)
    if halves:
        h = as_halves(a)
        if h is not None:
            return h
    return np.ascontiguousarray(a)


def halves_for(pool) -> bool:
    """Whether a pool's arrays may go up as halves: where the background is one, each goes as
    float16 if its own values all are (on_card), so the atlas, which holds the payload's values
    and the background, and the payload are checked once each, as they are converted."""
    return HALVES and as_halves(np.float32([pool.background])) is not None


def layout_bytes(pool) -> dict:
    """What the card would hold of ``pool`` in each layout (counted on the host, no card
    needed): ``atlas`` (its texels and table, None where it is too large for one 3-D texture)
    and ``compact`` (the payload and its records, the sw filter's), and ``voxel_dtype``, the
    voxels' type as they go up."""
    from .._native import core
    _core = core()
    rec = _core.pool_records(pool)
    halves = halves_for(pool)
    payload = on_card(np.asarray(pool.payload), halves)
    try:
        atlas = _core.pool_atlas(pool, ATLAS_TILE)
        held = on_card(atlas["voxels"], halves).nbytes + atlas["top"].nbytes + atlas["sub"].nbytes
    except ValueError:
        held = None
    return {"voxel_dtype": str(payload.dtype), "atlas": held,
            "compact": payload.nbytes + sum(rec[k].nbytes for k in ("top", "sub", "mask", "base"))}


#: Float volumes whose values are all halves go up as float16 (as_halves); False keeps float32
#: (read when the volume goes up; the tests and probes set it).
HALVES = True


class CudaBackend:
    name = "cuda"
    filters = ("sw", "hw")

    def __init__(self):
        from .. import _cuda
        self._cuda = _cuda
        self.engine = self._call(_cuda.Engine)
        self._host = {}
        self._volume = None
        self._filters = set()
        self._volume_bytes = 0   # what the volume holds on the card (linear copy + texture)
        self.pool_layout = None  # a pool's form on the card: "atlas" or "compact" (_set_pool)
        self.voxel_dtype = None  # the voxels' type on the card (float16 where as_halves holds)
        self._frame_bytes = 0    # the frame buffer the engine keeps (it only grows)
        self._leaf_box = None    # (lo, hi) of this frame's leaves, None where there are none
        self.uploads = []   # names uploaded by the last set_* calls (tests read it)

    def _call(self, fn, *args):
        try:
            return fn(*args)
        except self._cuda.OutOfDeviceMemory as e:
            raise DeviceError(str(e).splitlines()[0]) from None
        except self._cuda.DeviceFailure as e:
            raise DeviceError(str(e).splitlines()[0]) from None

    def _check_device(self, what, need, replaced):
        limits.check_device(what, need, replaced, self.engine.device_bytes, self._cuda.device_memory())

    def _upload(self, name, host, fn, *args):
        """Run the upload ``fn(*args)`` unless ``host`` is what went up last time under ``name``.
        The copy is kept only once the upload succeeded, so a failed one is retried."""
        old = self._host.get(name)
        if old is not None and old.shape == host.shape and old.dtype == host.dtype and np.array_equal(old, host):
            return
        self._check_device(name.replace("_", " "), host.nbytes, old.nbytes if old is not None else 0)
        self._host.pop(name, None)
        self._call(fn, *args)
        self._host[name] = host.copy()
        self.uploads.append(name)

    def set_volume(self, volume, filters=("sw",)):
        self.pool_layout = None
        if volume.pool is not None:
            self._set_pool(volume, filters)
        else:
            data = on_card(volume.data, HALVES)
            need = data.nbytes * (("hw" in filters) + ("sw" in filters))
            self._check_device("volume", need, self._volume_bytes)
            self._volume_bytes = 0   # the engine frees the old volume first, even if the upload fails
            self._call(self.engine.set_volume, data, tuple(float(s) for s in volume.spacing),
                       "hw" in filters, "sw" in filters)
            self._volume_bytes = need
            self.voxel_dtype = str(data.dtype)
        self._volume = volume
        self._filters = set(filters)
        nx, ny, nz = volume.dims
        self._gdims = tuple(-(-n // contract.CELL) for n in (nx, ny, nz))
        # A second upload (another filter mode) keeps the range tree already on the card.
        self._tree_p = getattr(self, "_tree_p", 1)
        self._call(self.engine.set_grid, *self._gdims, self._tree_p)
        self.uploads.append("volume")

    def _set_pool(self, volume, filters):
        """A brick pool goes up as its texture atlas (native/src/pool_atlas.h), which the ``hw``
        filter filters and the ``sw`` filter reads texel by texel. For ``sw`` alone, where the
        atlas does not fit (one 3-D texture's size, the card or the budget), it goes up compact:
        its payload with one record per brick a sample can start in (native/src/pool_records.h),
        2-3x fewer bytes for about 1.5x the atlas's frame time. Both are built here from the pool,
        for the upload only; ``pool_layout`` says which is up."""
        from .._native import core
        from ..errors import BudgetError
        _core = core()
        pool = volume.pool
        halves = halves_for(pool)
        sw = hw = None
        atlas = None
        if "hw" in filters or SW_LAYOUT != "compact":
            try:
                atlas = _core.pool_atlas(pool, ATLAS_TILE)
            except ValueError as e:   # more bricks than one 3-D texture holds
                if "hw" in filters:
                    raise DeviceError(f"the hw filter cannot hold this pool: {e} (use the sw filter)") from None
        if atlas is not None:
            voxels = on_card(atlas["voxels"], halves)
            hw = (atlas["top"], atlas["sub"], voxels, atlas["tile"])
            need = voxels.nbytes + atlas["top"].nbytes + atlas["sub"].nbytes
            self.atlas_stats = {"tile": atlas["tile"], "slots": atlas["slots"], "stored": atlas["stored"],
                                "halo": atlas["halo"], "bytes": need}
            if "hw" not in filters:
                try:
                    self._check_device("volume", need, self._volume_bytes)
                except (BudgetError, DeviceError):   # the compact layout may still fit
                    hw = None
        if hw is None:
            payload = on_card(np.asarray(pool.payload), halves)
            rec = _core.pool_records(pool)
            sw = (rec["top"], rec["sub"], payload, rec["mask"], rec["base"])
            need = sum(a.nbytes for a in sw)
        self._check_device("volume", need, self._volume_bytes)
        self._volume_bytes = 0
        self.pool_layout = None
        # The background as the dense kernel's float(voxel) reads it (exact: it is a voxel value).
        self._call(self.engine.set_pool, tuple(int(n) for n in pool.dims), tuple(float(s) for s in volume.spacing),
                   float(np.float32(pool.background)), int(pool.shift), tuple(int(r) for r in pool.regions), sw, hw)
        self._volume_bytes = need
        self.pool_layout = "atlas" if hw is not None else "compact"
        self.voxel_dtype = str((hw or sw)[2].dtype)

    @property
    def resident_bytes(self):
        """The voxel bytes on the card: the dense copies, or the pool's atlas or compact payload with their tables."""
        return self._volume_bytes

    def set_spacing(self, spacing):
        # The engine takes the spacing with the voxels: they go up once more.
        self.set_volume(dataclasses.replace(self._volume, spacing=tuple(float(x) for x in spacing)),
                        tuple(self._filters))

    def set_tf(self, tf):
        rgba = np.ascontiguousarray(tf.rgba, dtype=np.float32)
        self._upload("tf", np.concatenate([rgba.ravel(), np.asarray(tf.range, np.float32)]),
                     self.engine.set_tf, rgba, float(tf.range[0]), float(tf.range[1]))

    def _buffer(self, name, which, host):
        host = np.ascontiguousarray(host)
        self._upload(name, host, self.engine.set_buffer, which, host)

    def set_index(self, index, method):
        """Upload the structures the method reads (contract.NEEDS; only those that changed)."""
        for name in NEEDS[method]:
            if name == "leaves":
                continue
            dtype, shape = _UPLOAD[name]
            host = np.asarray(getattr(index, name), dtype=dtype)
            self._buffer(name, BUFFER_IDS[name], host if shape is None else host.reshape(shape))
            if name == "range_tree":
                self._tree_p = (host.size + 1) // 2
                self._call(self.engine.set_grid, *self._gdims, self._tree_p)

    def set_leaves(self, boxes):
        self._leaf_box = leaf_box(boxes)
        self._buffer("leaves", BUFFER_IDS["leaves"], boxes)
        self.engine.set_leaf_count(int(boxes.shape[0]))

    def _lit(self, fp, method):
        return lit_pixels(fp, method, self._leaf_box)

    def render(self, fp, method, volume, counters: bool, filter: str = "sw"):
        if filter not in self._filters:
            if self.pool_layout == "atlas":
                self._filters.add(filter)   # the atlas serves both filters
            else:
                # The renderer's filter changed: the volume goes up once more in the other form.
                self.set_volume(volume, tuple(self._filters | {filter}))
        h, w = fp.shape
        frame = {
            "eye": fp.eye, "u": fp.u, "v": fp.v, "w": fp.w, "sx": fp.plane["sx"], "sy": fp.plane["sy"],
            "ox": fp.plane["ox"], "oy": fp.plane["oy"], "ortho": int(fp.ortho), "x0": fp.window[0],
            "y0": fp.window[1], "width": w, "height": h, "dt": fp.dt, "step": fp.step, "ert": fp.ert,
            "eps": fp.eps, "sub": int(fp.sub_cells), "blocks": int(fp.cell_blocks),
            "skip": int(fp.cell_skip), "lit": self._lit(fp, method),
        }
        need = w * h * (limits.IMAGE_BYTES_PER_PIXEL + (limits.COUNTER_BYTES_PER_PIXEL if counters else 0))
        self._check_device("frame", need, self._frame_bytes)
        self._frame_bytes = max(self._frame_bytes, need)
        samples = np.empty((h, w), np.int32) if counters else None
        steps = np.empty((h, w), np.int32) if counters else None
        nonempty = np.empty((h, w), np.int32) if counters else None
        ms, image = self._call(self.engine.render, frame, METHOD_IDS[method], filter == "hw", samples, steps, nonempty)
        counts = {"samples": samples, "steps": steps, "nonempty": nonempty} if counters else None
        return image, counts, float(ms)
