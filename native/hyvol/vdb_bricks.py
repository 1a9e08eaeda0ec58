"""A VDB grid as its 8³ bricks, read without ever building the dense box.

The bricks are aligned to the grid's active bounding box (brick ``b`` covers voxels
``lo + 8b`` to ``lo + 8b + 7``), as ``hyvol``'s brick pool lays them out. A brick is kept
where any voxel of it differs from the background after conversion — active voxels, and
inactive values that are not the background (a level set's inside). Assembled, the bricks
give exactly the array ``hyvol.vdb.load`` reads, background around them; the high edge's
partial bricks repeat the box's last voxel past it, as the renderers clamp there.

Its cost is in the grid's values, not its box: two voxels 10^5 apart are two bricks.
"""
from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from . import progress, vdb
from .errors import BudgetError, VolumeError

BRICK = 8


@dataclass(eq=False)
class GridBricks:
    """What ``read`` gives: the box, the bricks and how the volume is placed."""
    dims: tuple            # (nx, ny, nz) of the active bounding box
    coords: np.ndarray     # int32 (k, 3): (bx, by, bz) of each brick
    values: np.ndarray     # (k, 8, 8, 8) indexed [z][y][x], the renderable type
    background: float      # what every voxel outside the bricks holds
    spacing: tuple
    origin: tuple
    rotation: tuple | None
    grid_class: str
    name: str
    source: str

    @property
    def nbytes(self) -> int:
        return int(self.values.nbytes + self.coords.nbytes)

    def dense(self) -> np.ndarray:
        """The assembled ``(nz, ny, nx)`` array (for checks: it is the box this avoids)."""
        nx, ny, nz = self.dims
        out = np.full((nz, ny, nx), self.background, dtype=self.values.dtype)
        for (bx, by, bz), v in zip(self.coords, self.values):
            z, y, x = BRICK * bz, BRICK * by, BRICK * bx
            cut = out[z:z + BRICK, y:y + BRICK, x:x + BRICK]
            cut[...] = v[:cut.shape[0], :cut.shape[1], :cut.shape[2]]
        return out


def _candidates(g, lo, background):
    """Brick coordinates that may hold a value other than the background."""
    seen = set()
    lo = np.asarray(lo, dtype=np.int64)
    for items, active in ((g.iterOnValues(), True), (g.iterOffValues(), False)):
        for item in items:
            if not active and item.value == background:
                continue
            a = (np.asarray(item.min, dtype=np.int64) - lo) // BRICK
            b = (np.asarray(item.max, dtype=np.int64) - lo) // BRICK
            if item.count == 1:
                seen.add((int(a[0]), int(a[1]), int(a[2])))
                continue
            for bz in range(int(a[2]), int(b[2]) + 1):
                for by in range(int(a[1]), int(b[1]) + 1):
                    for bx in range(int(a[0]), int(b[0]) + 1):
                        seen.add((bx, by, bz))
    return seen


#: A dense box up to this share of the memory budget is read whole and cut into bricks
#: (fast); a larger one brick by brick from the grid's topology (its cost in the values).
DENSE_SHARE = 1 / 8


def read(path, grid: str | None = None, via: str = "auto") -> GridBricks:
    """The bricks of grid ``grid`` (default as ``hyvol.vdb.load``) of a VDB file.

    ``via`` ``"topology"`` finds them from the grid's values and tiles (memory in what the
    grid holds), ``"box"`` reads the dense box and cuts it (fast where the box is small),
    ``"auto"`` takes the box up to ``DENSE_SHARE`` of the memory budget. Both give the same.
    """
    from .limits import budget
    o = vdb.open_grid(path, grid, dense=False)
    g, name, kind, lo, dims = o.grid, o.name, o.kind, o.lo, o.dims
    from .volume import MAX_AXIS, dims_str
    if max(dims) >= MAX_AXIS:
        raise VolumeError(f"VDB grid {name!r} of {path} spans {dims_str(dims)} voxels: an axis of {MAX_AXIS} voxels "
                          "or more (the native core indexes each axis in 32 bits)")
    spacing, origin, rotation, grid_class = o.spacing, o.origin, o.rotation, o.grid_class
    bg_raw = g.background
    background = _converted_background(bg_raw, kind, grid_class)
    box_bytes = int(np.prod(dims, dtype=object)) * vdb._bytes_per_voxel(kind)
    if via == "box" or (via == "auto" and box_bytes <= DENSE_SHARE * budget.host_bytes()):
        vdb._check_budget(path, name, dims, vdb._bytes_per_voxel(kind))
        arr = vdb.dense_values(o)
        o.grid = g = None
        coords_a, values = cut(np.ascontiguousarray(arr.transpose(2, 1, 0)), background)
        return _result(path, name, dims, coords_a, values, background, spacing, origin, rotation, grid_class)
    coords = sorted(_candidates(g, lo, bg_raw), key=lambda c: (c[2], c[1], c[0]))
    per_brick = BRICK ** 3 * vdb._bytes_per_voxel(kind)
    need = len(coords) * per_brick
    if need > budget.host_bytes():
        raise BudgetError(f"VDB grid {name!r} of {path} has {len(coords)} bricks of 8^3 voxels: they need "
                          f"{need / 2**30:.3g} GiB, more than the budget of {budget.host_bytes() / 2**30:.3g} GiB "
                          "(raise it with --max-memory or hyvol.limits.budget.max_host_bytes)")
    keep, out = [], []
    task = progress.current()
    for k, c in enumerate(coords):
        if k % 4096 == 0:          # a watcher sees the bricks come and may stop the read
            task.report(k / len(coords))
            task.check()
        ijk = tuple(int(lo[i]) + BRICK * c[i] for i in range(3))
        v = vdb._dense(g, kind, (BRICK, BRICK, BRICK), ijk)        # [i][j][k]
        if grid_class == "level set":
            v = vdb.level_set_density(v, float(bg_raw))
        keep.append(c)
        out.append(v.transpose(2, 1, 0))
    values = np.stack(out) if out else np.zeros((0, BRICK, BRICK, BRICK), np.float32)
    coords_a = np.asarray(keep, dtype=np.int32).reshape(-1, 3)
    mask = _differs_inside(values, coords_a, dims, background)
    _clamp_high_edges(values, coords_a, dims)
    values, coords_a = values[mask], coords_a[mask]
    o.grid = g = None
    return _result(path, name, dims, coords_a, values, background, spacing, origin, rotation, grid_class)


def _result(path, name, dims, coords, values, background, spacing, origin, rotation, grid_class):
    stem = os.path.splitext(os.path.basename(str(path)))[0]
    return GridBricks(dims, coords, np.ascontiguousarray(values), float(background), spacing, origin, rotation,
                      grid_class, f"{stem}:{name}", str(path))


def cut(data: np.ndarray, background: float):
    """``(coords, values)`` of the 8³ bricks of a dense ``(nz, ny, nx)`` array that hold a value
    other than ``background``; past the high faces each brick repeats the box's last voxel."""
    nz, ny, nx = data.shape
    pad = [(0, -n % BRICK) for n in (nz, ny, nx)]
    full = np.pad(data, pad, mode="edge") if any(p[1] for p in pad) else data
    bz, by, bx = (n // BRICK for n in full.shape)
    blocks = full.reshape(bz, BRICK, by, BRICK, bx, BRICK).transpose(0, 2, 4, 1, 3, 5)
    # the bricks' own voxels decide, not the repeated ones past the box
    inside = np.zeros(full.shape, bool)
    inside[:nz, :ny, :nx] = True
    differs = (full != np.asarray(background, dtype=data.dtype)) & inside
    keep = differs.reshape(bz, BRICK, by, BRICK, bx, BRICK).any(axis=(1, 3, 5))
    z, y, x = np.nonzero(keep)
    coords = np.stack([x, y, z], axis=1).astype(np.int32)
    return coords, np.ascontiguousarray(blocks[z, y, x])


def _converted_background(bg, kind, grid_class) -> float:
    """The background as ``vdb.load`` converts the grid's values."""
    if grid_class == "level set":
        return float(vdb.level_set_density(np.asarray([bg], np.float32), float(bg))[0])
    if kind.startswith("vec3"):
        return float(np.linalg.norm(np.asarray(bg, dtype=np.float32)).astype(np.float32))
    dtype = vdb.FLOAT_TYPES.get(kind, np.float32)
    return float(np.asarray(bg).astype(dtype))


def _differs_inside(values, coords, dims, background) -> np.ndarray:
    """Which bricks hold, inside the box, a value other than the background."""
    keep = np.zeros(len(values), bool)
    bg = np.asarray(background, dtype=values.dtype)
    for k, (c, v) in enumerate(zip(coords, values)):
        m = [min(BRICK, n - BRICK * int(b)) for n, b in zip(dims, c)]
        keep[k] = bool(np.any(v[:m[2], :m[1], :m[0]] != bg))
    return keep


def _clamp_high_edges(values, coords, dims):
    """Past the box's high faces, repeat its last voxel (the renderers clamp there)."""
    for axis, n in enumerate(dims):           # axis 0 = x, the last array index
        inside = n - BRICK * coords[:, axis]  # voxels of each brick inside the box
        for k in np.nonzero(inside < BRICK)[0]:
            m = int(inside[k])
            idx = [slice(None)] * 3
            src = [slice(None)] * 3
            idx[2 - axis], src[2 - axis] = slice(m, None), slice(m - 1, m)
            values[k][tuple(idx)] = values[k][tuple(src)]
