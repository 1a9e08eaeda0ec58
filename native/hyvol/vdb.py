"""OpenVDB grids as volumes, through the ``openvdb`` module that Blender bundles.

The module is found at call time, never at import: a standalone ``openvdb`` /
``pyopenvdb``, else the one inside the ``bpy`` wheel (``bpy.utils.expose_bundled_modules()``,
Blender 4.4+; 4.2/4.3 name it ``pyopenvdb``). So ``import hyvol`` never imports bpy.

A grid's active bounding box becomes the volume: ``copyToArray`` fills an array indexed
``[i, j, k]`` (x first), which is transposed to ``(nz, ny, nx)``. The voxel size becomes the
spacing. OpenVDB puts voxel ``(i, j, k)``'s value at the index point ``(i, j, k)`` while
hyvol puts it at the cell centre ``(i + 0.5, ...)``, so the volume's corner sits at the
world point of index ``bbox_min - 0.5``: that is the volume's ``origin``.

Before OpenVDB reads a file, ``vdb_file.check`` verifies its frame (a damaged or truncated
file is refused in one line), the grid's dense box is checked against the memory budget
(``hyvol.limits``), and after the read the active voxels are counted against the count the
file itself lists.
"""
from __future__ import annotations

import importlib
import os

import numpy as np

from .errors import VolumeError
from .volume import Volume

#: Grid value types that hold scalars hyvol renders, and the numpy type each becomes.
FLOAT_TYPES = {"float": np.float32, "double": np.float64}


def openvdb_module():
    """The OpenVDB Python module, or a VolumeError that says how to get one."""
    for name in ("openvdb", "pyopenvdb"):
        try:
            return importlib.import_module(name)
        except ImportError:
            pass
    try:
        bpy = importlib.import_module("bpy")
    except ImportError:
        bpy = None
    if bpy is not None:
        expose = getattr(bpy.utils, "expose_bundled_modules", None)
        if expose is not None:
            expose()
        for name in ("openvdb", "pyopenvdb"):
            try:
                return importlib.import_module(name)
            except ImportError:
                pass
        # Inside Blender: installing bpy is no advice. Blender's release builds carry the
        # module (pyopenvdb up to 4.3), the bpy 4.2/4.3 wheels do not.
        raise VolumeError(f"this Blender ({bpy.app.version_string}) has no OpenVDB Python module "
                          "(openvdb or pyopenvdb), so it cannot read .vdb files: use a Blender release "
                          "build or Blender 4.4 or newer")
    raise VolumeError("reading .vdb files needs OpenVDB's Python module: install the bpy wheel "
                      "(pip install bpy) or run inside Blender")


def _read_metadata(ov, path):
    from . import vdb_file
    vdb_file.check(path)
    try:
        return ov.readAllGridMetadata(str(path))
    except Exception as e:  # OpenVDB raises its own IoError / ValueError kinds
        raise VolumeError(f"cannot read VDB file {path}: {_first_line(e)}") from None


def _first_line(e, limit=200) -> str:
    text = str(e).strip().splitlines()
    line = " ".join(text[0].split()) if text else type(e).__name__
    return line if len(line) <= limit else line[:limit] + "..."


def grids(path) -> list[tuple[str, str]]:
    """``[(name, value type), ...]`` of every grid in a VDB file, in file order."""
    ov = openvdb_module()
    return [(g.name, g.valueTypeName) for g in _read_metadata(ov, path)]


def _pick(path, listing, grid):
    floats = [name for name, kind in listing if kind in FLOAT_TYPES]
    if grid is None:
        if not floats:
            have = ", ".join(f"{n} ({k})" for n, k in listing) or "no grids"
            raise VolumeError(f"VDB file {path} has no float grid to render (it holds {have})")
        return floats[0]
    if grid not in floats:
        there = ", ".join(floats) if floats else "none"
        what = "is not a float grid" if grid in dict(listing) else "does not exist"
        raise VolumeError(f"VDB grid {grid!r} {what} in {path} (float grids: {there})")
    return grid


def _check_budget(path, name, dims, itemsize):
    from .limits import budget
    from .errors import BudgetError
    need = int(np.prod(dims, dtype=object)) * itemsize
    have = budget.host_bytes()
    if need > have:
        raise BudgetError(f"VDB grid {name!r} of {path} spans {'x'.join(map(str, dims))} voxels: as a dense box it "
                          f"needs {need / 2**30:.3g} GiB, more than the budget of {have / 2**30:.3g} GiB "
                          "(raise it with --max-memory or hyvol.limits.budget.max_host_bytes)")


def load(path, grid: str | None = None, spacing=None) -> Volume:
    """The float grid ``grid`` (default: the first float grid) of a VDB file as a Volume."""
    from . import vdb_file
    ov = openvdb_module()
    listing = [(g.name, g.valueTypeName) for g in _read_metadata(ov, path)]
    name = _pick(path, listing, grid)
    info = next((g for g in vdb_file.check(path) if g.name == name), None)
    itemsize = np.dtype(FLOAT_TYPES[dict(listing)[name]]).itemsize
    lo_hi = (vdb_file.stat(info, "file_bbox_min"), vdb_file.stat(info, "file_bbox_max")) if info else (None, None)
    if None not in lo_hi:      # the file's own bounding box: the memory is known before reading
        _check_budget(path, name, tuple(b - a + 1 for a, b in zip(*lo_hi)), itemsize)
    try:
        g = ov.read(str(path), name)
    except MemoryError:
        raise VolumeError(f"VDB grid {name!r} of {path} does not fit in memory (or the file is damaged)") from None
    except Exception as e:
        raise VolumeError(f"cannot read grid {name!r} of {path}: {_first_line(e)}") from None
    listed = vdb_file.stat(info, "file_voxel_count") if info else None
    if listed is not None and g.activeVoxelCount() != listed:
        raise VolumeError(f"VDB file {path} is damaged or truncated: grid {name!r} read {g.activeVoxelCount()} "
                          f"active voxels of the {listed} the file lists")
    if g.activeVoxelCount() == 0:
        raise VolumeError(f"VDB grid {name!r} in {path} has no active voxels")
    lo, hi = g.evalActiveVoxelBoundingBox()
    dims = tuple(int(b) - int(a) + 1 for a, b in zip(lo, hi))
    _check_budget(path, name, dims, itemsize)
    arr = np.full(dims, g.background, dtype=FLOAT_TYPES[g.valueTypeName])
    g.copyToArray(arr, ijk=lo)
    voxel = tuple(float(s) for s in g.transform.voxelSize())
    origin = tuple(float(c) for c in g.transform.indexToWorld(tuple(float(a) - 0.5 for a in lo)))
    del g  # drop OpenVDB objects now: ones left at exit make nanobind print leak warnings
    stem = os.path.splitext(os.path.basename(str(path)))[0]
    return Volume(np.ascontiguousarray(arr.transpose(2, 1, 0)), spacing=spacing or voxel, origin=origin,
                  source=str(path), name=f"{stem}:{name}")
