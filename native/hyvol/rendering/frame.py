"""What every backend needs per frame: the camera's image plane, the lattice step, the
termination threshold and the robustness epsilon, computed once in one place."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import MethodError

from ..contract import METHOD_IDS, NEEDS  # noqa: F401  (re-exported: the backends' one table)
FILTERS = ("sw", "hw")
# Interval widening of the robustness rule, in units of the smallest spacing. Non-empty
# samples sit at least half a voxel inside every leaf and occupied cell (the exact
# classification's apron), so this only has to cover float rounding at shared faces.
EPS_VOXELS = 1e-3
# ... and that rounding grows with t: float32 face crossings far from the eye (a 2048^3
# volume seen from afar, t ~ 1e4) are off by a few ulp(t), about 1e-3 there. 2^-18 of the
# farthest t is 32 ulps, still far below half a voxel.
EPS_OF_T = 2.0 ** -18


@dataclass
class FrameParams:
    eye: np.ndarray
    u: np.ndarray
    v: np.ndarray
    w: np.ndarray
    plane: dict
    ortho: bool
    window: tuple          # x0, y0, x1, y1
    extent: np.ndarray
    inv_spacing: np.ndarray
    dims: tuple            # nx, ny, nz
    dt: float
    step: float
    ert: float             # > 1 disables termination
    eps: float
    t_far: float           # farthest box corner from the eye
    sub_cells: bool = True  # hybrid-pc walks the 4³ sub-cells of an occupied cell
    cell_blocks: bool = False  # hybrid-pc walks blocks of 4³ cells first, entering occupied ones
    cell_skip: bool = True  # hybrid-pc leaves the cube of empty cells around an empty cell in one step

    @property
    def shape(self):
        x0, y0, x1, y1 = self.window
        return (y1 - y0, x1 - x0)


#: Whether hybrid-pc walks the 4³ sub-cells of an occupied cell by default, per backend; where
#: it does not, it marches the cell whole, clipped to the tight box of its non-empty voxel
#: cells (Index.cell_box; the same image either way). On one H100 at 2160² whole cells clipped
#: to the box of their occupied sub-cells already beat the sub-cell walk (its faster instance,
#: jumping or not) on all five scenes: by 1.04x (smoke) to 1.43x (nbody) with `hw`, 1.18x to
#: 1.50x with `sw` (bench/results/h100-16c/cell_box_h100-16c.csv, rows ``box``), and the tight
#: boxes took 4-15 % more off (bench/results/h200-16c/cell_tight_h200-16c.csv). On the 2-core
#: CPU at 512² the sub-cell walk paid against the sub-cell box (bench/results/cpu-2c/
#: sub_cells_cpu-2c.csv); against the tight box it is 4-20 % slower on bonsai, aneurism, smoke
#: and nbody 512³ in two runs (bench/results/cpu-2c/sub_cells_tight_cpu-2c.csv).
SUB_CELLS = {"cpu": False, "cuda": False}


def walks_sub_cells(backend: str) -> bool:
    """Whether hybrid-pc walks sub-cells by default on ``backend`` (``cpu`` or ``cuda``)."""
    return SUB_CELLS.get(backend, False)


#: The walk over blocks of 4³ cells (``Index.cell_blockmask``) pays where fewer than this share
#: of the blocks hold an occupied cell (None: at any share). On the 2-core CPU at 512², walking
#: whole cells clipped to their tight boxes, it was the fastest hybrid-pc walk on bonsai,
#: aneurism, smoke and nbody 512³ (75-89 % of the blocks occupied on the first three) in two
#: runs: 0-15 % under the cell walk (bench/results/cpu-2c/sub_cells_tight_cpu-2c.csv, rows
#: ``hybrid-pc-cells-blocks``). With the sub-cell walk (bench/results/cpu-2c/sub_cells_cpu-2c.csv)
#: it had lengthened nbody 512³'s frame by 7 %. On one H200 at 2160²
#: (bench/results/h200-16c/sub_cells_h200-16c.csv) it lengthened every scene's frame, with sub-
#: cells or without, by 4-48 %, nbody 1024³ and 2048³ (8 % and 3 % of blocks occupied, 40-60 %
#: fewer steps) included: on the card it stays off.
CELL_BLOCKS_BELOW = {"cpu": None, "cuda": 0.0}


def walks_cell_blocks(backend: str, block_fraction: float) -> bool:
    """Whether hybrid-pc walks blocks of cells by default on ``backend`` for an index with
    ``block_fraction`` of its blocks occupied."""
    below = CELL_BLOCKS_BELOW.get(backend, 0.0)
    return below is None or block_fraction < below


#: Whether hybrid-pc's cell walk leaves the cube of empty cells around an empty cell in one
#: step by default (the same image either way): always on the CPU; on CUDA where it walks whole
#: cells and fewer than this share of the cells its leaves overlap is occupied (the rays walk
#: those cells only, Index.stats["leaf_cell_occupancy"]). On one H100 at 2160²
#: (bench/results/h100-16c/cell_box_h100-16c.csv) the jump cut nbody 2048³'s `hw` frame by 16 %
#: and 1024³'s by 4 %, and lengthened aneurism's, smoke's and bonsai's by 4-9 %, whose grids of
#: 16³ cells leave it little to jump. On one H200 (bench/results/h200-16c/cell_skip_rule_h200-16c.csv)
#: it paid on nbody and the Fig. 5 sweeps at 1.4-7 % of the leaves' cells occupied and lost up
#: to 11 % at 16 % (clusters-grow 0.1) and 88 % (one cluster, whose leaves hug it). None: at
#: any occupancy.
SKIP_BELOW = {"cpu": None, "cuda": 0.10}


def skips_empty_cubes(backend: str, sub_cells: bool, cell_fraction: float) -> bool:
    """Whether hybrid-pc's cell walk jumps empty cubes by default on ``backend`` for an index
    whose leaves overlap cells of which ``cell_fraction`` are occupied."""
    if backend == "cuda" and sub_cells:
        return False   # the jumping instances' sub-cell walk is no faster (RESULTS, "Empty cubes")
    below = SKIP_BELOW.get(backend, 0.0)
    return below is None or cell_fraction < below


def check_options(method, filter, step, ert):
    if method not in METHOD_IDS:
        raise MethodError(f"unknown method {method!r} (choose from {', '.join(METHOD_IDS)}, auto)")
    if filter not in FILTERS:
        raise MethodError(f"unknown filter {filter!r} (choose hw or sw)")
    try:
        step = float(step)
        ert = float(ert)
    except (TypeError, ValueError):
        raise MethodError("step and ert must be numbers") from None
    if not np.isfinite(step) or not step > 0:
        raise MethodError(f"step must be a positive number of voxels, got {step}")
    if not np.isfinite(ert) or not 0 < ert <= 1:
        raise MethodError(f"ert must be in (0, 1] (1 turns early ray termination off), got {ert}")
    return step, ert


def box_corners(hi, lo=(0.0, 0.0, 0.0)) -> np.ndarray:
    """The 8 corners of the box [lo, hi] (the volume box [0, extent] by default), (8, 3) float64."""
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    return np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)]) * (hi - lo) + lo


def frame_params(camera, volume, step: float, ert: float) -> FrameParams:
    spacing = np.asarray(volume.spacing, dtype=np.float64)
    u, v, w = camera.frame
    h = float(min(spacing))
    eye = np.asarray(camera.eye, dtype=np.float64)
    t_far = float(np.linalg.norm(box_corners(volume.extent) - eye, axis=1).max())
    return FrameParams(
        eye=eye, u=u, v=v, w=w, plane=camera.plane(),
        ortho=camera.projection == "orthographic", window=camera.window,
        extent=np.asarray(volume.extent, dtype=np.float64), inv_spacing=1.0 / spacing,
        dims=volume.dims, dt=step * h, step=step, ert=ert if ert < 1.0 else 2.0,
        eps=max(EPS_VOXELS * h, EPS_OF_T * t_far), t_far=t_far)


#: Pixels kept around the box's projection: the kernels' float32 rays land within a small
#: fraction of a pixel of the float64 projection, so one pixel each side holds every ray that
#: meets the box, and the second is margin.
BOUNDS_MARGIN = 2


def pixel_bounds(fp: FrameParams, box=None):
    """The window-relative pixel rectangle ``(x0, y0, x1, y1)`` outside which no ray meets the
    volume box (or ``box``, a (lo, hi) pair inside it), or None where none does: a ray that
    misses the box composites nothing, so a backend may leave those pixels (and their counters)
    zero without marching them.

    The box projects to the convex hull of its corners' projections. Where a perspective eye's
    plane touches or cuts the box, that projection is unbounded and the whole window is
    returned."""
    wx0, wy0, wx1, wy1 = fp.window
    full = (0, 0, wx1 - wx0, wy1 - wy0)
    lo, hi = box if box is not None else ((0.0, 0.0, 0.0), fp.extent)
    d = box_corners(hi, lo) - fp.eye
    du, dv, dw = d @ fp.u, d @ fp.v, d @ fp.w
    if fp.ortho:
        a, b = du, dv
    else:
        if np.all(dw < 0.0):
            return None     # behind the eye: a ray's direction has a positive w part
        if not np.all(dw > 1e-9 * max(1.0, fp.t_far)):
            return full
        a, b = du / dw, dv / dw
    pl = fp.plane
    px = (np.array([a.min(), a.max()]) - pl["ox"]) / pl["sx"] - 0.5
    py = (np.array([b.min(), b.max()]) - pl["oy"]) / pl["sy"] - 0.5
    if not (np.all(np.isfinite(px)) and np.all(np.isfinite(py))):
        return full
    m = BOUNDS_MARGIN
    x0 = max(0, int(np.floor(px.min())) - m - wx0)
    x1 = min(wx1 - wx0, int(np.ceil(px.max())) + m + 1 - wx0)
    y0 = max(0, int(np.floor(py.min())) - m - wy0)
    y1 = min(wy1 - wy0, int(np.ceil(py.max())) + m + 1 - wy0)
    if x0 >= x1 or y0 >= y1:
        return None
    return x0, y0, x1, y1


#: The methods that march a frame's sorted leaves: a ray that misses every leaf composites
#: nothing, so their frames need only the pixels of the leaves' common box.
LEAF_METHODS = ("kd-shallow", "hybrid-mm", "hybrid-pc")


def leaf_box(boxes):
    """The common box ``(lo, hi)`` of leaf boxes (L, 6), or None where there are none."""
    boxes = np.asarray(boxes)
    return (boxes[:, :3].min(axis=0), boxes[:, 3:].max(axis=0)) if len(boxes) else None


def lit_pixels(fp: FrameParams, method: str, leaves_box):
    """The window-relative pixels ``(x0, y0, x1, y1)`` a backend marches for ``method``: those
    whose rays can meet the leaves' common box ``leaves_box`` for the leaf methods, the volume
    box's otherwise; (0, 0, 0, 0) where no ray can composite anything."""
    if method in LEAF_METHODS:
        b = pixel_bounds(fp, leaves_box) if leaves_box is not None else None
    else:
        b = pixel_bounds(fp)
    return b or (0, 0, 0, 0)


def sorted_leaf_boxes(index, camera, volume) -> np.ndarray:
    """The index's leaves front to back for this camera, as float32 volume-space boxes (L, 6).

    ``volume`` may have another spacing than the one the index was built on (set_spacing):
    the sort point goes to voxel units with the volume's spacing, back with the index's."""
    sp = np.asarray(volume.spacing, dtype=np.float64)
    eye = camera.sort_point(volume.extent)
    if volume.spacing != index.volume.spacing:
        eye = eye / sp * np.asarray(index.volume.spacing, dtype=np.float64)
    leaves = np.asarray(index.sorted_leaves(eye), dtype=np.float64)
    return np.ascontiguousarray((leaves.reshape(-1, 6) * np.concatenate([sp, sp])).astype(np.float32))
