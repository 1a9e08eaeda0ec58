"""OpenVDB grids as volumes, through the ``openvdb`` module that Blender bundles.

The module is found at call time, never at import: a standalone ``openvdb`` /
``pyopenvdb``, else the one inside the ``bpy`` wheel (``bpy.utils.expose_bundled_modules()``,
Blender 4.4+; 4.2/4.3 name it ``pyopenvdb``). So ``import hyvol`` never imports bpy.

A grid's active bounding box becomes the volume: ``copyToArray`` fills an array indexed
``[i, j, k]`` (x first), which is transposed to ``(nz, ny, nx)``. The voxel size becomes the
spacing. OpenVDB puts voxel ``(i, j, k)``'s value at the index point ``(i, j, k)``, which
hyvol, putting values at cell centres, reads as the cell from ``(i, j, k) - 0.5`` to
``(i, j, k) + 0.5``: the volume's corner, its ``origin``, is the world point of index
``bbox_min - 0.5``; a rotating transform becomes the volume's ``rotation``. Blender 5 and
Houdini draw VDB voxels so; Blender 4 draws voxel ``i`` as ``[i, i + 1]``, and the add-on
moves its objects by that half voxel there.

Before OpenVDB reads a file, ``vdb_file.check`` verifies its frame (a damaged or truncated
file is refused in one line), the grid's dense box is checked against the memory budget
(``hyvol.limits``), and after the read the active voxels are counted against the count the
file itself lists.
"""
from __future__ import annotations

import importlib
import os
from dataclasses import dataclass

import numpy as np

from .errors import VolumeError
from .volume import Volume

#: Grid value types that hold scalars hyvol renders, and the numpy type each becomes.
FLOAT_TYPES = {"float": np.float32, "double": np.float64}
#: Grid value types read by conversion to float32 (integers as they are, vectors as their
#: length), with the numpy type OpenVDB copies them into.
CONVERTED = {"int32": np.int32, "int64": np.int64, "bool": np.bool_,
             "vec3s": np.float32, "vec3d": np.float64, "vec3i": np.int32}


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


def box_fits(path, grid: str | None = None) -> bool:
    """Whether the grid's dense box, by the bounding box the file lists, is within the memory
    budget (True where the file lists none: the read checks it then)."""
    from . import vdb_file
    from .errors import BudgetError
    ov = openvdb_module()
    listing = [(g.name, g.valueTypeName) for g in _read_metadata(ov, path)]
    name = _pick(path, listing, grid)
    info = next((g for g in vdb_file.check(path) if g.name == name), None)
    lo_hi = (vdb_file.stat(info, "file_bbox_min"), vdb_file.stat(info, "file_bbox_max")) if info else (None, None)
    if None in lo_hi:
        return True
    try:
        _check_budget(path, name, tuple(b - a + 1 for a, b in zip(*lo_hi)), _bytes_per_voxel(dict(listing)[name]))
    except BudgetError:
        return False
    return True


def default_grid(path) -> str:
    """The grid ``load`` reads when none is named, or a VolumeError naming what the file holds."""
    return _pick(path, [(g.name, g.valueTypeName) for g in _read_metadata(openvdb_module(), path)], None)


def _pick(path, listing, grid):
    floats = [name for name, kind in listing if kind in FLOAT_TYPES]
    readable = floats + [name for name, kind in listing if kind in CONVERTED]
    if grid is None:
        if not readable:
            have = ", ".join(f"{n} ({k})" for n, k in listing) or "no grids"
            raise VolumeError(f"VDB file {path} has no grid hyvol can render (it holds {have}; hyvol reads "
                              f"{', '.join([*FLOAT_TYPES, *CONVERTED])} grids)")
        return readable[0]
    if grid not in readable:
        there = ", ".join(f"{n} ({k})" for n, k in listing if n in readable) or "none"
        kinds = dict(listing)
        what = f"holds {kinds[grid]} values, which hyvol cannot render" if grid in kinds else "does not exist"
        raise VolumeError(f"VDB grid {grid!r} {what} in {path} (grids it can: {there})")
    return grid


def _check_budget(path, name, dims, itemsize):
    from .limits import check_box
    check_box(f"VDB grid {name!r} of {path}", dims, itemsize)


@dataclass(eq=False)
class OpenGrid:
    """A grid read and checked: the OpenVDB grid, its box and how it is placed."""
    grid: object
    name: str
    kind: str                 # the value type's name
    lo: tuple                 # the active bounding box's first index
    dims: tuple               # (nx, ny, nz)
    spacing: tuple
    origin: tuple
    rotation: tuple | None
    grid_class: str


def open_grid(path, grid: str | None = None, dense: bool = True) -> OpenGrid:
    """Grid ``grid`` (default: the first float grid, else the first that converts) read and
    checked: the file's frame before OpenVDB reads it, its voxel count against the file's,
    its transform. With ``dense`` the box is checked against the memory budget, from the
    file's own bounding box before the read and from the grid's after it."""
    from . import vdb_file
    ov = openvdb_module()
    listing = [(g.name, g.valueTypeName) for g in _read_metadata(ov, path)]
    name = _pick(path, listing, grid)
    kind = dict(listing)[name]
    info = next((g for g in vdb_file.check(path) if g.name == name), None)
    lo_hi = (vdb_file.stat(info, "file_bbox_min"), vdb_file.stat(info, "file_bbox_max")) if info else (None, None)
    if dense and None not in lo_hi:      # the file's own bounding box: the memory is known before reading
        _check_budget(path, name, tuple(b - a + 1 for a, b in zip(*lo_hi)), _bytes_per_voxel(kind))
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
    if not _attr(g.transform.isLinear):
        raise VolumeError(f"VDB grid {name!r} of {path} has a non-linear (frustum) transform: hyvol places "
                          "volumes by spacing and rotation only; resample the grid to a linear transform")
    lo, hi = g.evalActiveVoxelBoundingBox()
    dims = tuple(int(b) - int(a) + 1 for a, b in zip(lo, hi))
    if dense:
        _check_budget(path, name, dims, _bytes_per_voxel(kind))
    spacing, origin, rotation = placement(g.transform.indexToWorld, lo, path, name)
    grid_class = {"fog volume": "fog", "level set": "level set"}.get(_class_name(g.gridClass), "")
    return OpenGrid(g, name, kind, tuple(int(a) for a in lo), dims, spacing, origin, rotation, grid_class)


def dense_values(o: OpenGrid) -> np.ndarray:
    """The grid's converted values over its box, ``[i, j, k]``."""
    arr = _dense(o.grid, o.kind, o.dims, o.lo)
    if o.grid_class == "level set":
        arr = level_set_density(arr, float(o.grid.background))
    return arr


def level_set_density(phi: np.ndarray, background: float) -> np.ndarray:
    """A level set's signed distances as a density: 1 inside, 0 outside, 0.5 on the surface,
    linear across the narrow band (``background`` is its half-width, in the distances' units)."""
    half = float(background) if background and float(background) > 0 else 1.0
    return np.clip(0.5 - phi.astype(np.float32) / np.float32(2.0 * half), 0.0, 1.0).astype(np.float32)


def placement(index_to_world, lo, path, name):
    """``(spacing, origin, rotation)`` of the dense box whose first voxel is index ``lo``.

    ``index_to_world`` maps an index-space point (a 3-sequence) to world space. Voxel ``i``'s
    value sits at index point ``i``, the centre of its cell ``[i - 0.5, i + 0.5]``, so the
    box's corner is the world point of index ``lo - 0.5``; each axis's length is a spacing,
    their directions the rotation. A transform that shears or is not affine cannot be a
    spacing and a rotation and is refused.
    """
    o = np.asarray(index_to_world((0.0, 0.0, 0.0)), dtype=np.float64)
    cols = np.stack([np.asarray(index_to_world(tuple(float(i == j) for i in range(3))), dtype=np.float64) - o
                     for j in range(3)], axis=1)
    mid = np.asarray(index_to_world((0.5, 0.5, 0.5)), dtype=np.float64)
    if not np.allclose(mid, o + cols @ np.full(3, 0.5), rtol=1e-9, atol=1e-9 * (1 + np.abs(o).max())):
        raise VolumeError(f"VDB grid {name!r} of {path} has a non-linear (frustum) transform: hyvol places "
                          "volumes by spacing and rotation only; resample the grid to a linear transform")
    spacing = np.linalg.norm(cols, axis=0)
    if not np.all(spacing > 0):
        raise VolumeError(f"VDB grid {name!r} of {path} has a transform that flattens an axis")
    rot = cols / spacing
    if not np.allclose(rot.T @ rot, np.eye(3), atol=1e-6):
        raise VolumeError(f"VDB grid {name!r} of {path} has a transform that shears its voxels: hyvol places "
                          "volumes by spacing and rotation only; resample the grid without shear")
    origin = o + cols @ (np.asarray(lo, dtype=np.float64) - 0.5)
    turned = None if np.allclose(rot, np.eye(3), rtol=0, atol=1e-12) else tuple(map(tuple, rot.tolist()))
    return tuple(spacing.tolist()), tuple(origin.tolist()), turned


def load(path, grid: str | None = None, spacing=None) -> Volume:
    """Grid ``grid`` of a VDB file as a Volume (default: the first float grid, else the first
    grid that converts, see ``CONVERTED``).

    Fog volumes keep their values; level sets become a density (``level_set_density``);
    integer grids become float32, vector grids their length. The grid's transform gives the
    spacing, the origin and a rotation.
    """
    o = open_grid(path, grid)
    arr = dense_values(o)
    o.grid = None  # drop OpenVDB objects now: ones left at exit make nanobind print leak warnings
    name = o.name
    stem = os.path.splitext(os.path.basename(str(path)))[0]
    return Volume(np.ascontiguousarray(arr.transpose(2, 1, 0)), spacing=spacing or o.spacing, origin=o.origin,
                  source=str(path), name=f"{stem}:{name}", grid_class=o.grid_class, rotation=o.rotation)


def _bytes_per_voxel(kind: str) -> int:
    """Peak bytes per voxel of the dense box while a grid of ``kind`` is read and converted."""
    if kind in FLOAT_TYPES:
        return np.dtype(FLOAT_TYPES[kind]).itemsize
    src = np.dtype(CONVERTED[kind])
    return src.itemsize * (3 if kind.startswith("vec3") else 1) + 4


def _dense(g, kind: str, dims, lo) -> np.ndarray:
    """The grid's values over the box ``dims`` from ``lo``, ``[i, j, k]``, as a renderable type."""
    if kind in FLOAT_TYPES:
        arr = np.full(dims, g.background, dtype=FLOAT_TYPES[kind])
        g.copyToArray(arr, ijk=lo)
        return arr
    src = np.dtype(CONVERTED[kind])
    if kind.startswith("vec3"):
        arr = np.empty(dims + (3,), dtype=src)
        arr[...] = np.asarray(g.background, dtype=src)
        g.copyToArray(arr, ijk=lo)
        return np.linalg.norm(arr.astype(np.float32, copy=False), axis=-1).astype(np.float32)
    arr = np.full(dims, g.background, dtype=src)
    g.copyToArray(arr, ijk=lo)
    return arr.astype(np.float32)


def _attr(value):
    # OpenVDB's modules differ on which getters are properties and which are methods.
    return value() if callable(value) else value


def _class_name(grid_class) -> str:
    """``"fog volume"``, ``"level set"``, ...: modules give a string or an enum member."""
    return str(getattr(grid_class, "name", grid_class)).lower().replace("_", " ")
