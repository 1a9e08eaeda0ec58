"""The spatial index: ``hyvol.build(volume, tf, method) -> Index`` (DESIGN.md §6, docs/INDEX.md).

The fields are the renderers' contract (docs/ARCHITECTURE.md, "Index contract"). Each method
builds only what it renders with:

=============  ==========================================================
``naive``      nothing
``grid``       ``cell_minmax`` + ``range_tree``
``kd-shallow`` k-d tree (leaves >= 10 % of the root's volume)
``kd-deep``    k-d tree (leaves >= 8^3 voxel cells)
``hybrid-mm``  shallow tree + ``cell_minmax`` + ``range_tree``
``hybrid-pc``  shallow tree + ``cell_submask`` (from the partial SVTs: per 16³ cell a bit per
               4³ sub-cell that holds a non-empty voxel cell), ``cell_box`` (per cell the
               tight box of its non-empty voxel cells, from the same SVTs), ``cell_occupied``,
               ``cell_blockmask`` (per block of 4³ cells a bit per occupied cell) and
               ``cell_skip`` (per cell how many cells around it are empty)
=============  ==========================================================

Fields a method does not build are ``None`` (the grids) or empty arrays (``leaves``,
``nodes``). The native core (``hyvol._core``) does the work; this module orchestrates it and
keeps no copy of the volume.
"""
from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass

import numpy as np

from . import METHODS as _PUBLIC, contract, progress
from ._native import lazy_core as _core
from .errors import MethodError, TransferFunctionError, VolumeError
from .tf import TransferFunction
from .volume import Volume

METHODS = tuple(m for m in _PUBLIC if m != "auto")
SHALLOW_FRACTION = 0.10     # shallow leaves hold >= 10 % of the root's volume
DEEP_MIN_VOLUME = 8 ** 3    # deep leaves hold >= 8^3 voxel cells
SHALLOW_RULES = ("children", "paper")
FLOAT_BINS = 1 << 16        # value bins of the float classification (conservative)

_TREE = {"kd-shallow": "shallow", "kd-deep": "deep", "hybrid-mm": "shallow", "hybrid-pc": "shallow"}
_MINMAX = ("grid", "hybrid-mm")


def cell_block_masks(occupied: np.ndarray) -> np.ndarray:
    """uint64 ``(bz, by, bx)`` from the cells' occupancy ``(gz, gy, gx)``: per block of 4³ cells
    (``contract.CELL_BLOCK``), bit ``cz * 16 + cy * 4 + cx`` set where that cell is occupied;
    cells past the grid's end count as empty."""
    n = contract.CELL_BLOCK
    occ = np.pad(np.asarray(occupied) != 0, [(0, (-k) % n) for k in np.shape(occupied)])
    bz, by, bx = (k // n for k in occ.shape)
    bits = occ.reshape(bz, n, by, n, bx, n).transpose(0, 2, 4, 1, 3, 5).reshape(bz, by, bx, n ** 3)
    weights = np.left_shift(np.uint64(1), np.arange(n ** 3, dtype=np.uint64))
    return np.ascontiguousarray(np.where(bits, weights, np.uint64(0)).sum(axis=-1, dtype=np.uint64))


def leaf_cell_mask(leaves: np.ndarray, grid_shape) -> np.ndarray:
    """bool ``grid_shape`` (gz, gy, gx): the 16³ cells a leaf box (voxel-cell indices) overlaps."""
    c = contract.CELL
    mask = np.zeros(grid_shape, dtype=bool)
    for x0, y0, z0, x1, y1, z1 in np.asarray(leaves, dtype=np.int64):
        mask[z0 // c:-(-z1 // c), y0 // c:-(-y1 // c), x0 // c:-(-x1 // c)] = True
    return mask


def cell_box_volumes(boxes: np.ndarray) -> np.ndarray:
    """int64 voxel cells inside each cell's box of ``Index.cell_box`` (0 where the cell is empty)."""
    b = np.asarray(boxes, dtype=np.uint32)
    bits = contract.CELL_BOX_BITS
    m = np.uint32((1 << bits) - 1)
    out = np.ones(b.shape, dtype=np.int64)
    for a in range(3):
        lo = (b >> np.uint32(bits * a)) & m
        hi = (b >> np.uint32(bits * (a + 3))) & m
        out *= hi.astype(np.int64) - lo.astype(np.int64)
    return out


@dataclass(frozen=True)
class KdOptions:
    """How the plane sweep looks for splits (docs/INDEX.md has the measurements behind the defaults)."""
    raster: int = 4         # candidate planes at multiples of this many voxels
    max_bins: int = 64      # top levels: coarser raster so no axis has more slabs than this (0: off)
    all_axes: bool = True   # sweep x, y and z (else the node's longest axis only)
    max_height: int = 0     # tree levels at most (0: the kernels' stack, contract.STACK; never more)
    # The shallow tree's halting rule. "children": a plane must leave both children >= 10 % of the
    # root (hyvol's); "paper": a node is split while it is >= 10 % of the root, on its longest axis,
    # at every 4th voxel, however small the children (the authors' code, PAPER-NOTES.md).
    shallow: str = "children"

    def __post_init__(self):
        if self.shallow not in SHALLOW_RULES:
            raise MethodError(f"unknown shallow-tree rule {self.shallow!r} (choose from {', '.join(SHALLOW_RULES)})")


def check_method(method: str) -> str:
    if method == "auto":
        # hyvol.build resolves 'auto' to one of METHODS (hyvol/auto.py); an Index is always concrete.
        raise MethodError("method 'auto' names no index of its own: build it with hyvol.build")
    if method not in METHODS:
        raise MethodError(f"unknown method {method!r} (choose from {', '.join(METHODS)})")
    return method


def _as_volume(volume) -> Volume:
    if isinstance(volume, Volume):
        return volume
    if isinstance(volume, np.ndarray):
        return Volume(volume)
    raise VolumeError(f"expected a hyvol Volume or a numpy array, not {type(volume).__name__}")


def _as_tf(tf) -> TransferFunction:
    if not isinstance(tf, TransferFunction):
        raise TransferFunctionError(f"expected a hyvol TransferFunction, not {type(tf).__name__}")
    return tf


def classifier(volume, tf) -> "_core.Classifier":
    """The native O(1) value-range test for this volume's voxel type under ``tf``."""
    volume, tf = _as_volume(volume), _as_tf(tf)
    lo, hi = volume.value_range if np.dtype(volume.dtype).kind == "f" else (0.0, 0.0)
    return _core.Classifier(np.ascontiguousarray(tf.alpha, dtype=np.float32), tf.range[0], tf.range[1],
                            volume.dtype, lo, hi, FLOAT_BINS)


def voxel_cell_mask(volume, tf) -> np.ndarray:
    """bool ``(nz, ny, nx)``: the voxel cells the index calls non-empty (exact for 8/16-bit types).

    Meant for small volumes (tests, the renderers' oracle): it allocates a full mask.
    """
    volume = _as_volume(volume)
    return _core.voxel_cell_mask(volume.voxels, classifier(volume, tf)).view(bool)


def cell_occupancy(volume, tf, edges=None) -> tuple[int, dict[int, np.ndarray]]:
    """How many voxel cells of ``volume`` are non-empty under ``tf``, and per cell edge in
    ``edges`` (default: the index's, 16) the uint8 ``(gz, gy, gx)`` grid of cells that hold one
    (``hybrid-pc``'s grid at the index's edge). One classification serves every edge."""
    volume, tf = _as_volume(volume), _as_tf(tf)
    edges = (contract.CELL,) if edges is None else edges
    bricks = _core.BrickSet(volume.voxels, classifier(volume, tf), None)
    return int(bricks.total), {int(e): _core.cell_occupied(bricks, int(e)) for e in edges}


def native_threads() -> int:
    """The threads the native core builds indexes on (OpenMP's; all cores unless set)."""
    return int(_core.omp_max_threads())


def set_native_threads(n: int) -> None:
    """Build indexes on ``n`` threads (at least 1) from now on."""
    _core.set_num_threads(max(1, int(n)))


# ----- range tree (docs/ARCHITECTURE.md) ------------------------------------------------------
def range_tree(alpha) -> np.ndarray:
    """Wald's iterative range tree over TF alphas: float32 ``(2P - 1)``."""
    return _core.range_tree(np.ascontiguousarray(alpha, dtype=np.float32))


def range_tree_max(tree: np.ndarray, i0, i1) -> np.ndarray:
    """Max over entries ``[i0, i1]`` (inclusive, arrays allowed): O(log N) walk up the levels."""
    tree = np.asarray(tree)
    lo = np.array(i0, dtype=np.int64, ndmin=1, copy=True)
    hi = np.array(i1, dtype=np.int64, ndmin=1, copy=True)
    lo, hi = np.broadcast_arrays(lo, hi)
    lo, hi = lo.copy(), hi.copy()
    out = np.zeros(lo.shape, dtype=np.float32)
    live = lo <= hi                                # a finished query must not wake up when halved
    off, width = 0, (tree.size + 1) // 2
    while width >= 1 and np.any(live):
        take = live & (lo % 2 == 1)                # a right child: its parent reaches too far left
        out[take] = np.maximum(out[take], tree[off + lo[take]])
        lo[take] += 1
        take = live & (lo <= hi) & (hi % 2 == 0)   # a left child: its parent reaches too far right
        out[take] = np.maximum(out[take], tree[off + hi[take]])
        hi[take] -= 1
        live &= lo <= hi
        off, width = off + width, width // 2
        lo, hi = lo // 2, hi // 2
    return out.reshape(np.shape(np.broadcast_arrays(np.asarray(i0), np.asarray(i1))[0]))


def grid_cells_empty(cell_minmax: np.ndarray, tree: np.ndarray, tf: TransferFunction) -> np.ndarray:
    """bool ``(gz, gy, gx)``: cells whose value range has zero alpha by the range-tree rule."""
    n = tf.n
    i0 = np.clip(np.floor(tf.entry_coord(cell_minmax[..., 0])), 0, n - 1).astype(np.int64)
    i1 = np.clip(np.ceil(tf.entry_coord(cell_minmax[..., 1])), 0, n - 1).astype(np.int64)
    return range_tree_max(tree, i0.ravel(), i1.ravel()).reshape(i0.shape) == 0


# ----- the index ------------------------------------------------------------------------------
def _ms(t0: float) -> float:
    return (time.perf_counter() - t0) * 1e3


#: Host bytes per 16³ cell and per 32³ SVT brick that an index holds whatever the volume's
#: storage (min-max and occupancy cells; a brick's counts and keys), for the budget check.
CELL_BYTES, BRICK_BYTES = 10, 64
_POPCOUNT8 = np.array([bin(i).count("1") for i in range(256)], np.uint8)
#: The methods that keep arrays over every 16³ cell of the box.
CELL_METHODS = ("grid", "hybrid-mm", "hybrid-pc")


def _cells(volume) -> list[int]:
    return [-(-n // contract.CELL) for n in volume.dims]


def cells_fit(volume) -> bool:
    """Whether the per-cell arrays of ``volume``'s box fit the host budget. A sparse volume's
    box may be far larger than its voxels: two voxels 10^5 apart span 6251³ cells, which only
    the k-d methods index (they keep no cells, and from a pool no bricks far from its voxels)."""
    from .limits import box_fits
    return box_fits(_cells(_as_volume(volume)), CELL_BYTES)


def _check_index_budget(volume, method) -> None:
    """Refuse, in one line, a cell method whose arrays over the box would not fit."""
    if method not in CELL_METHODS:
        return
    from .limits import check_box
    check_box(f"the {method} index of {volume.name or 'the volume'}", _cells(volume), CELL_BYTES,
              unit="cells of 16^3 voxels", hint="kd-deep indexes it without cells, and method auto picks it")


def _check_brick_budget(volume, cls) -> None:
    """The SVT bricks are kept for the whole box unless the volume is a pool whose background is
    empty under the TF (then only those near its stored bricks are, native/src/svt.h)."""
    pool = volume.pool
    if pool is not None and not cls.range_nonempty(np.array([float(pool.background)]),
                                                   np.array([float(pool.background)]))[0]:
        return
    from .limits import check_box
    check_box(f"the index of {volume.name or 'the volume'}", [-(-n // 32) for n in volume.dims], BRICK_BYTES,
              unit="bricks of 32^3 voxels",
              hint="the TF makes the background visible: give it zero opacity there" if pool is not None else "")


class Index:
    """A built spatial index; see the module docstring and docs/ARCHITECTURE.md for the fields."""

    def __init__(self, volume, tf, method: str, kd: KdOptions | None = None):
        t0 = time.perf_counter()
        self.lock = threading.RLock()   # update_tf vs. renderers reading the structures
        self.method = check_method(method)
        self.volume = _as_volume(volume)
        self.kd = kd or KdOptions()
        self.tf = _as_tf(tf)
        _check_index_budget(self.volume, self.method)
        self.leaves = np.zeros((0, 6), dtype=np.int32)
        self.nodes = np.zeros((0, 8), dtype=np.int32)
        self.cell_minmax = None
        self.range_tree = None
        self.cell_occupied = None
        self.cell_submask = None
        self.cell_box = None
        self.cell_blockmask = None
        self.cell_skip = None
        self._classifier = None
        self._row_to_leaf = np.zeros(0, dtype=np.int32)
        self._times = dict.fromkeys(("classify_ms", "svt_ms", "sweep_ms", "grid_ms", "range_tree_ms"), 0.0)
        self._occupancy = None
        self._height = 0
        self._svt = {}
        self._key_ranges = None
        task = progress.current()
        if self.method in _MINMAX:
            t = time.perf_counter()
            with task.span(0.0, 0.3 if self.method in _TREE else 1.0, "building the value grid"):
                self.cell_minmax = task.native(_core.cell_minmax, self.volume.voxels, contract.CELL)
            self._times["grid_ms"] = _ms(t)
        with task.span(0.3 if self.method in _MINMAX else 0.0, 1.0):
            self._apply_tf(self.tf, force=True)
        self._finish_stats()
        self.stats["build_ms"] = _ms(t0)

    # ----- TF-dependent parts -------------------------------------------------------------
    def _apply_tf(self, tf: TransferFunction, force: bool) -> None:
        times = self._times
        if self.method in _MINMAX:
            t = time.perf_counter()
            self.range_tree = range_tree(tf.alpha)
            times["range_tree_ms"] = _ms(t)
        if self.method not in _TREE:
            return
        t = time.perf_counter()
        cls = classifier(self.volume, tf)
        # A TF edit that turns no value range from empty to non-empty or back (a colour or
        # opacity-scale edit) leaves the occupancy, and so the tree and bits, as they are.
        if not force and self._classifier is not None and cls.same_occupancy(self._classifier):
            for k in ("classify_ms", "svt_ms", "sweep_ms"):
                times[k] = 0.0
            times["classify_ms"] = _ms(t)
            if self.method == "hybrid-pc":
                times["grid_ms"] = 0.0
            return
        # The bricks' key ranges depend on the volume and the value-to-key map only: kept from
        # the last pass, they let a TF change skip every brick it leaves empty without reading
        # its voxels. A float TF whose range moved maps values to other keys: read them again.
        key_ranges = self._key_ranges if self._classifier is not None and cls.same_keys(self._classifier) else None
        _check_brick_budget(self.volume, cls)
        self._classifier = cls
        task = progress.current()
        with task.span(0.0, 0.9, "classifying bricks"):
            bricks = task.native(_core.BrickSet, self.volume.voxels, cls, key_ranges)
        self._key_ranges = bricks.key_ranges()
        times["classify_ms"], times["svt_ms"] = bricks.classify_ms, bricks.svt_ms
        self._occupancy = bricks.total / math.prod(self.volume.dims)
        self._svt = {"svt_bytes": int(bricks.table_bytes), "bricks": int(bricks.bricks),
                     "mixed_bricks": int(bricks.mixed_bricks), "full_bricks": int(bricks.full_bricks)}
        kd = self.kd
        raster, bins, axes, split = kd.raster, kd.max_bins, kd.all_axes, 0.0
        if _TREE[self.method] == "deep":
            fraction, min_volume = 0.0, DEEP_MIN_VOLUME
        elif kd.shallow == "paper":
            fraction, min_volume, split, raster, bins, axes = 0.0, 1, SHALLOW_FRACTION, 4, 0, False
        else:
            fraction, min_volume = SHALLOW_FRACTION, 1
        task.check()
        nodes, height, sweep_ms = _core.build_kdtree(bricks, fraction, min_volume, raster, bins, axes,
                                                     kd.max_height or contract.STACK, split)
        times["sweep_ms"] = sweep_ms
        self.nodes, self._height = nodes, height
        rows = _core.leaf_rows(nodes)
        self.leaves = np.ascontiguousarray(nodes[rows, :6]) if rows.size else np.zeros((0, 6), dtype=np.int32)
        self._row_to_leaf = np.full(len(nodes), -1, dtype=np.int32)
        self._row_to_leaf[rows] = np.arange(rows.size, dtype=np.int32)
        if self.method == "hybrid-pc":
            t = time.perf_counter()
            self.cell_submask = _core.cell_submask(bricks)
            self.cell_box = _core.cell_box(bricks)
            self.cell_occupied = (self.cell_submask != 0).astype(np.uint8)
            self.cell_blockmask = cell_block_masks(self.cell_occupied)
            self.cell_skip = _core.cell_skip(self.cell_occupied)
            times["grid_ms"] = _ms(t)

    def update_tf(self, tf: TransferFunction, force: bool = False) -> "Index":
        """Re-derive what depends on the TF, nothing else; the result equals a fresh build.

        ``force``: re-derive the occupancy even where the edit leaves it as it is (which times
        what an edit that moves it costs, as ``auto`` does on its probe). Runs under ``lock``,
        which renderers hold while they read the index."""
        with self.lock:
            return self._update_tf(tf, force)

    def _update_tf(self, tf, force):
        # A cancelled or failed update leaves the index as it was: every part is replaced, not
        # edited in place, so the old parts are the state to go back to.
        kept = {**self.__dict__, "_times": dict(self._times)}
        try:
            return self._update_tf_now(tf, force)
        except BaseException:
            self.__dict__.update(kept)
            raise

    def _update_tf_now(self, tf, force):
        t0 = time.perf_counter()
        self.tf = _as_tf(tf)
        if self.method in _MINMAX:
            self._times["grid_ms"] = 0.0       # the min-max grid depends on the volume only
        build_ms = self.stats["build_ms"]
        self._apply_tf(self.tf, force=force)
        self._finish_stats()
        self.stats["build_ms"] = build_ms
        self.stats["update_ms"] = _ms(t0)
        return self

    # ----- queries ------------------------------------------------------------------------
    def sorted_leaf_order(self, eye) -> np.ndarray:
        """Indices into ``leaves``, front to back for ``eye`` (volume space)."""
        if len(self.nodes) == 0:
            return np.zeros(0, dtype=np.int32)
        e = np.asarray(eye, dtype=np.float64).reshape(3) / np.asarray(self.volume.spacing)
        return self._row_to_leaf[_core.sorted_leaf_rows(self.nodes, tuple(float(x) for x in e))]

    def sorted_leaves(self, eye) -> np.ndarray:
        """``leaves`` front to back for ``eye`` (volume space): int32 ``(L, 6)``."""
        return np.ascontiguousarray(self.leaves[self.sorted_leaf_order(eye)])

    def cells_empty(self) -> np.ndarray | None:
        """bool ``(gz, gy, gx)``: the grid cells the renderers skip under the current TF."""
        if self.cell_occupied is not None:
            return self.cell_occupied == 0
        if self.cell_minmax is not None:
            return _core.grid_cells_empty(self.cell_minmax, self.range_tree, self.tf.range[0], self.tf.range[1],
                                          self.tf.n).view(bool)
        return None

    @property
    def index_bytes(self) -> int:
        parts = (self.leaves, self.nodes, self.cell_minmax, self.range_tree, self.cell_occupied, self.cell_submask,
                 self.cell_box, self.cell_blockmask, self.cell_skip)
        return int(sum(p.nbytes for p in parts if p is not None and p.size))

    def _finish_stats(self) -> None:
        n_cells = math.prod(self.volume.dims)
        leaf_cells = int(np.prod((self.leaves[:, 3:] - self.leaves[:, :3]).astype(np.int64), axis=1).sum())
        empty = self.cells_empty()
        self.stats = {
            "method": self.method,
            "build_ms": 0.0,           # set by the caller, stats included
            "leaves": int(len(self.leaves)),
            "nodes": int(len(self.nodes)),
            "height_tree": int(self._height),
            "index_bytes": self.index_bytes,
            **{k: float(v) for k, v in self._times.items()},
            "leaf_fraction": leaf_cells / n_cells if self.method in _TREE else None,
            "empty_cell_fraction": float(empty.mean()) if empty is not None else None,
            # hybrid-pc: the share of the 4³-cell blocks without an occupied cell
            "empty_block_fraction": (float((self.cell_blockmask == 0).mean())
                                     if self.cell_blockmask is not None and self.cell_blockmask.size else None),
            # hybrid-pc: the share of the box's 4³ sub-cells it marches
            "sub_cell_fraction": (float(_POPCOUNT8[self.cell_submask.view(np.uint8)].sum(dtype=np.int64))
                                  / (64 * self.cell_submask.size)
                                  if self.cell_submask is not None and self.cell_submask.size else None),
            # hybrid-pc: the share of the cells the leaves overlap that are occupied
            "leaf_cell_occupancy": (float(self.cell_occupied[leaf_cell_mask(self.leaves, self.cell_occupied.shape)].mean())
                                    if self.cell_occupied is not None and len(self.leaves) else None),
            # hybrid-pc: the share of the box's voxel cells inside the cells' boxes (cell_box)
            "cell_box_fraction": (float(cell_box_volumes(self.cell_box).sum()) / (contract.CELL ** 3 * self.cell_box.size)
                                  if self.cell_box is not None and self.cell_box.size else None),
            "occupancy": self._occupancy,
            "volume_bytes": int(self.volume.nbytes),
            "threads": int(_core.omp_max_threads()),
            **self._svt,
        }

    def __repr__(self):
        return (f"Index({self.method}, {self.volume!r}, leaves={len(self.leaves)}, nodes={len(self.nodes)}, "
                f"{self.index_bytes} bytes)")


def build(volume, tf, method: str, kd: KdOptions | None = None) -> Index:
    """Build the spatial index ``method`` needs for ``volume`` under ``tf``; for ``auto``, the
    one hyvol/auto.py's cost model picks (static TF, CUDA if it works, else CPU)."""
    if method == "auto":
        from .auto import build_auto
        return build_auto(volume, tf, kd=kd)
    check_method(method)
    return Index(volume, tf, method, kd=kd)


def default_eye(volume) -> tuple[float, float, float]:
    """The eye `hyvol build --leaves` sorts for: in front of the volume as Blender's front view
    sees it (looking along +y), two box diagonals away from the centre."""
    ext = np.asarray(_as_volume(volume).extent, dtype=np.float64)
    eye = ext / 2
    eye[1] -= 2.0 * float(np.linalg.norm(ext))
    return tuple(float(x) for x in eye)
