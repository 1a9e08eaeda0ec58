"""NanoVDB grids (``.nvdb``) as volumes, read through Warp's NanoVDB support.

A .nvdb file is one or more segments: a 16-byte header (magic ``NanoVDB0``, or ``NanoVDB2``
since NanoVDB 32.6; version; grid count; codec), one metadata record per grid (176 bytes,
then the grid's name) and the grids, each a self-contained NanoVDB buffer, stored as it is
or as one zip chunk. NanoVDB 32.6 and later also write a bare grid buffer as a file (magic
``NanoVDB1``, no segment header). The layouts are those of NanoVDB.h (FileHeader,
FileMetaData, GridData, TreeData) and of PNanoVDB.h's table of node layouts per value type,
both shipped inside Warp (``warp/native/nanovdb``).

Warp reads a grid as it finds it: a length or child offset that a damaged file gets wrong
sends its lookups outside the buffer. So before Warp sees a grid, everything it will follow
is checked here: the segment frame against the file's size, the grid's header against its
metadata, every node region and child offset of the tree against the grid's buffer, and
the active voxels the tree's masks hold against the count the grid lists. The dense box is
checked against the memory budget (``hyvol.limits``) before it is allocated, then filled on
the CPU by a Warp kernel that looks up every voxel of the grid's index bounding box.

Placement is ``hyvol.vdb``'s: voxel ``i``'s value sits at index point ``i``, the centre of
the cell ``[i - 0.5, i + 0.5]``, so the box's corner (the ``origin``) is the world point of
the bounding box's first index minus a half; the grid's map gives the spacing and a
rotation. Level sets become a density as ``hyvol.vdb`` makes them.
"""
from __future__ import annotations

import os
import struct
import threading
import zlib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from .errors import VolumeError
from .volume import Volume

SEGMENT_MAGIC = (b"NanoVDB0", b"NanoVDB2")
GRID_MAGIC = (b"NanoVDB0", b"NanoVDB1")
MAJOR = 32                      # the major version is NanoVDB's ABI, hence its file layout
CODECS = ("none", "zip", "blosc")
#: GridType names as NanoVDB prints them, by number.
TYPES = ("?", "float", "double", "int16", "int32", "int64", "Vec3f", "Vec3d", "Mask", "Half", "uint32", "bool",
         "RGBA8", "Float4", "Float8", "Float16", "FloatN", "Vec4f", "Vec4d", "Index", "OnIndex", "IndexMask",
         "OnIndexMask", "PointIndex", "Vec3u8", "Vec3u16", "uint8")
FLOAT, DOUBLE = 1, 2
CLASSES = {1: "level set", 2: "fog"}
MAX_NAME = 1 << 16
MAX_LISTED = 20                 # grids named in an error, at most

HEADER = struct.Struct("<8sIHH")
META = struct.Struct("<4Q2I6d6i3dI4I3IHHI")                 # FileMetaData, 176 bytes
GRID = struct.Struct("<8sQ4IQ256s264s6d3d2I")               # GridData up to its type
GRID_SIZE, TREE_SIZE = 672, 64
TREE = struct.Struct("<4Q3I3IQ")
MAP = struct.Struct("<9f9f3ff9d9d3dd")
#: Per value type: numpy type, root size, the root's background offset and a leaf's size
#: (the rest of the layout is the same for both).
VALUES = {FLOAT: (np.dtype("<f4"), 64, 28, 2144), DOUBLE: (np.dtype("<f8"), 96, 32, 4224)}
ROOT_TILE = 32                  # key u64, child offset i64, state u32, value
#: Internal nodes: size, value mask, child mask and table offsets, table entries (8 bytes
#: each, a tile value or a child's offset from the node), voxels of one tile.
UPPER = (270400, 32, 4128, 8256, 32768, 128**3)
LOWER = (33856, 32, 544, 1088, 4096, 8**3)
LEAF_MASK = 16
POPCOUNT = np.array([bin(i).count("1") for i in range(256)], dtype=np.int64)
CHUNK = 256                     # nodes checked at a time, so the unpacked masks stay small
PARALLEL_VOXELS = 1 << 20


@dataclass
class GridInfo:
    name: str
    type: int
    grid_class: int
    size: int                   # bytes of the grid in memory
    codec: int
    at: int                     # where its stored bytes start in the file
    meta: tuple | None = None   # its FileMetaData, None for a bare grid buffer

    @property
    def type_name(self) -> str:
        return TYPES[self.type] if self.type < len(TYPES) else f"type {self.type}"


class _Damaged(Exception):
    pass


def _read(f, at, n, size, what) -> bytes:
    if n < 0 or at + n > size:
        raise _Damaged(f"{what} at byte {at} runs past the end")
    f.seek(at)
    data = f.read(n)
    if len(data) != n:
        raise _Damaged(f"{what} at byte {at} is cut short (the file changed while it was read)")
    return data


def _version(v) -> str:
    return f"{v >> 21}.{(v >> 10) & 0x7FF}.{v & 0x3FF}"


def _check_version(v, what):
    if v >> 21 != MAJOR:
        raise VolumeError(f"is damaged or of another NanoVDB: {what} says version {_version(v)} "
                          f"(hyvol reads version {MAJOR}.x)")


def _frame(f, size) -> list[GridInfo]:
    out, at = [], 0
    while at < size:
        magic = _read(f, at, 8, size, "a segment header")
        if magic == b"NanoVDB1":        # a bare grid buffer: its own header says its size
            head = GRID.unpack(_read(f, at, GRID.size, size, "a grid header"))
            _check_version(head[2], "a grid header")
            name = head[7].split(b"\0", 1)[0].decode("utf-8")
            if head[6] < GRID_SIZE + TREE_SIZE or at + head[6] > size:
                raise _Damaged(f"grid {name!r} claims bytes {at} to {at + head[6]}")
            out.append(GridInfo(name, head[-1], head[-2], head[6], 0, at))
            at += head[6]
            continue
        if magic not in SEGMENT_MAGIC:
            raise _Damaged("it does not start with NanoVDB's magic number" if at == 0 else
                           f"byte {at}, past the last segment, starts no segment")
        _, version, count, codec = HEADER.unpack(_read(f, at, HEADER.size, size, "a segment header"))
        _check_version(version, "its header")
        if codec >= len(CODECS):
            raise _Damaged(f"an unknown codec {codec}")
        if codec == 2:
            raise VolumeError("is compressed with Blosc, which hyvol does not read: save it uncompressed or with zip")
        if not 1 <= count <= (size - at - HEADER.size) // META.size:
            raise _Damaged(f"a grid count of {count} at byte {at + 12}")
        at += HEADER.size
        metas = []
        for _ in range(count):
            m = META.unpack(_read(f, at, META.size, size, "grid metadata"))
            name_size = m[21]
            if not 1 <= name_size <= MAX_NAME:
                raise _Damaged(f"a grid name of {name_size} bytes at byte {at + 136}")
            raw = _read(f, at + META.size, name_size, size, "a grid name")
            _check_version(m[31], "its grid metadata")
            if raw[-1] != 0 or m[29] != codec:
                raise _Damaged(f"the metadata of grid {raw[:-1][:40]!r} at byte {at} is garbled")
            metas.append((raw[:-1].decode("utf-8"), m))
            at += META.size + name_size
        for name, m in metas:
            grid_size, file_size = m[0], m[1]
            stored = grid_size
            if codec == 1:              # one chunk: its length, then zlib's stream
                stored = 8 + struct.unpack("<Q", _read(f, at, 8, size, f"grid {name!r}"))[0]
            if grid_size < GRID_SIZE + TREE_SIZE or file_size not in (stored, stored - 8 * codec):
                raise _Damaged(f"grid {name!r} lists {grid_size} bytes, {file_size} of them stored")
            if at + stored > size:
                raise _Damaged(f"grid {name!r} claims bytes {at} to {at + stored}, past the end")
            out.append(GridInfo(name, m[4], m[5], grid_size, codec, at, m))
            at += stored
    return out


def _open(path, step, *args):
    """``step(f, size, *args)`` on the open file, its damage a one-line VolumeError."""
    try:
        size = os.path.getsize(path)
        with open(path, "rb") as f:
            return step(f, size, *args)
    except _Damaged as e:
        raise VolumeError(f"NanoVDB file {path} is damaged or truncated: {e} (the file has {size} bytes)") from None
    except UnicodeDecodeError:
        raise VolumeError(f"NanoVDB file {path} is damaged or truncated: a grid name is not text") from None
    except VolumeError as e:
        raise VolumeError(f"NanoVDB file {path} {e}") from None
    except OSError as e:
        raise VolumeError(f"cannot read NanoVDB file {path}: {e.strerror or e}") from None


def grids(path) -> list[tuple[str, str]]:
    """``[(name, value type), ...]`` of every grid in a NanoVDB file, in file order."""
    return [(g.name, g.type_name) for g in _open(path, _frame)]


def _pick(path, infos, grid) -> GridInfo:
    held = ", ".join(f"{g.name or '(unnamed)'} ({g.type_name})" for g in infos[:MAX_LISTED])
    held += f" and {len(infos) - MAX_LISTED} more" if len(infos) > MAX_LISTED else ""
    if grid is None:
        found = next((g for g in infos if g.type in VALUES), None)
        if found is None:
            raise VolumeError(f"NanoVDB file {path} has no grid hyvol can render (it holds {held}; hyvol reads "
                              "float and double grids)")
        return found
    found = next((g for g in infos if g.name == grid), None)
    if found is None:
        raise VolumeError(f"NanoVDB grid {grid!r} does not exist in {path} (it holds {held})")
    if found.type not in VALUES:
        raise VolumeError(f"NanoVDB grid {grid!r} of {path} holds {found.type_name} values, which hyvol cannot "
                          "render (it reads float and double grids)")
    return found


def _grid_bytes(f, size, g: GridInfo) -> np.ndarray:
    if g.codec == 0:
        return np.frombuffer(_read(f, g.at, g.size, size, f"grid {g.name!r}"), dtype=np.uint8)
    n = struct.unpack("<Q", _read(f, g.at, 8, size, f"grid {g.name!r}"))[0]
    packed = _read(f, g.at + 8, n, size, f"grid {g.name!r}")
    if g.size > 1100 * n:       # beyond deflate's largest ratio: the size is garbage
        raise _Damaged(f"grid {g.name!r} lists {g.size} bytes, more than {n} zipped bytes can hold")
    unzip = zlib.decompressobj()
    try:
        data = unzip.decompress(packed, g.size)
    except zlib.error as e:
        raise _Damaged(f"the zipped bytes of grid {g.name!r} do not unzip ({e})") from None
    if len(data) != g.size or unzip.unconsumed_tail:
        raise _Damaged(f"grid {g.name!r} unzips to other than the {g.size} bytes it lists")
    return np.frombuffer(data, dtype=np.uint8)


@dataclass
class _Tree:
    matrix: np.ndarray          # index to world: world = matrix @ ijk + translation
    translation: np.ndarray
    lo: tuple
    hi: tuple
    background: float
    voxels: int


def _region(start, count, node_size, g, what):
    if count and not (GRID_SIZE + TREE_SIZE <= start and start + count * node_size <= g):
        raise _Damaged(f"its {count} {what} at byte {start} lie outside its {g} bytes")


def _landed(targets, start, count, node_size, what) -> np.ndarray:
    """The node numbers that child offsets point at, each of which must start a node of the level below."""
    rel = np.asarray(targets, dtype=np.int64) - start
    if not np.all((rel >= 0) & (rel % node_size == 0) & (rel < count * node_size)):
        raise _Damaged(f"a child offset of its {what} points outside the nodes below")
    return rel // node_size


def _one_parent_each(hit, count, what):
    # Lookups reach a node only through its parent: one that no parent (or two) points at
    # would go unread, or be read twice, while the voxel count still adds it up once.
    hits = np.bincount(np.concatenate(hit), minlength=count) if hit else np.zeros(count, dtype=np.int64)
    if len(hits) != count or not np.all(hits == 1):
        raise _Damaged(f"the child offsets of its {what} do not make a tree")


def _children(buf, start, count, spec, child_start, child_count, child_size, what) -> int:
    """Check every child offset of ``count`` internal nodes; return the voxels of their active tiles."""
    size, vmask_at, cmask_at, table_at, entries, tile_voxels = spec
    active, hit = 0, []
    for first in range(0, count, CHUNK):
        m = min(CHUNK, count - first)
        at = start + first * size
        cmask = np.ndarray((m, entries // 8), np.uint8, buf, at + cmask_at, (size, 1))
        vmask = np.ndarray((m, entries // 8), np.uint8, buf, at + vmask_at, (size, 1))
        active += int(POPCOUNT[vmask & ~cmask].sum()) * tile_voxels
        node, slot = np.nonzero(np.unpackbits(cmask, axis=1, bitorder="little"))
        table = np.ndarray((m, entries), np.dtype("<i8"), buf, at + table_at, (size, 8))
        hit.append(_landed(at + node.astype(np.int64) * size + table[node, slot], child_start, child_count,
                           child_size, what))
    _one_parent_each(hit, child_count, what)
    return active


def _check_grid(buf: np.ndarray, g: GridInfo) -> _Tree:
    """What the grid's header and tree say, once every part Warp will follow lies inside ``buf``."""
    n = len(buf)
    head = GRID.unpack_from(buf, 0)
    magic, version, flags, grid_size, raw_name, raw_map = head[0], head[2], head[3], head[6], head[7], head[8]
    if magic not in GRID_MAGIC:
        raise _Damaged(f"grid {g.name!r} does not start with NanoVDB's grid magic number")
    _check_version(version, f"grid {g.name!r}")
    name = raw_name.split(b"\0", 1)[0].decode("utf-8", "replace")
    if grid_size != n or (head[-1], head[-2]) != (g.type, g.grid_class) or (
            not flags & 1 and name != g.name):
        raise _Damaged(f"the header of grid {g.name!r} disagrees with its metadata")
    m = np.array(MAP.unpack(raw_map), dtype=np.float64)
    mf, vf, md, imd, vd = m[0:9].reshape(3, 3), m[18:21], m[22:31].reshape(3, 3), m[31:40].reshape(3, 3), m[40:43]
    scale = float(np.abs(md).max()) if np.all(np.isfinite(md)) else 0.0
    if not (scale > 0 and np.all(np.isfinite(imd)) and np.all(np.isfinite(vd))
            and np.allclose(mf, md, rtol=0, atol=1e-6 * scale)
            and np.allclose(vf, vd, rtol=1e-6, atol=1e-6 * scale)
            and np.allclose(imd @ md, np.eye(3), rtol=0, atol=1e-6)):
        raise _Damaged(f"the index-to-world map of grid {g.name!r} is garbled")
    off_leaf, off_lower, off_upper, off_root, n_leaf, n_lower, n_upper, _, _, _, listed = \
        TREE.unpack_from(buf, GRID_SIZE)
    dtype, root_size, background_at, leaf_size = VALUES[g.type]
    root = GRID_SIZE + off_root
    _region(root, 1, root_size, n, "root")
    lo, hi = struct.unpack_from("<3i", buf, root), struct.unpack_from("<3i", buf, root + 12)
    tiles = struct.unpack_from("<I", buf, root + 24)[0]
    _region(root + root_size, tiles, ROOT_TILE, n, "root tiles")
    uppers, lowers, leaves = GRID_SIZE + off_upper, GRID_SIZE + off_lower, GRID_SIZE + off_leaf
    _region(uppers, n_upper, UPPER[0], n, "upper nodes")
    _region(lowers, n_lower, LOWER[0], n, "lower nodes")
    _region(leaves, n_leaf, leaf_size, n, "leaves")
    tile = np.ndarray((tiles, 3), np.dtype("<i8"), buf, root + root_size, (ROOT_TILE, 8))
    child, state = tile[:, 1], tile[:, 2] & 0xFFFFFFFF
    _one_parent_each([_landed(root + child[child != 0], uppers, n_upper, UPPER[0], "root")], n_upper, "root")
    voxels = int(np.count_nonzero((child == 0) & (state != 0))) * 4096**3
    voxels += _children(buf, uppers, n_upper, UPPER, lowers, n_lower, LOWER[0], "upper nodes")
    voxels += _children(buf, lowers, n_lower, LOWER, leaves, n_leaf, leaf_size, "lower nodes")
    for first in range(0, n_leaf, 1 << 16):
        m = min(1 << 16, n_leaf - first)
        masks = np.ndarray((m, 64), np.uint8, buf, leaves + first * leaf_size + LEAF_MASK, (leaf_size, 1))
        voxels += int(POPCOUNT[masks].sum())
    if voxels != listed:
        raise _Damaged(f"grid {g.name!r} holds {voxels} active voxels, its tree lists {listed}")
    if g.meta is not None:
        meta_count, meta_box = g.meta[3], g.meta[12:18]
        if (meta_count and meta_count != listed) or (any(meta_box) and tuple(meta_box) != lo + hi):
            raise _Damaged(f"the metadata of grid {g.name!r} disagrees with its tree")
    if listed and not all(a <= b for a, b in zip(lo, hi)):
        raise _Damaged(f"grid {g.name!r} has an empty bounding box around its {listed} active voxels")
    bg = float(np.frombuffer(buf, dtype, 1, root + background_at)[0])
    return _Tree(md, vd, lo, hi, bg, listed)


def _read_grid(f, size, g: GridInfo):
    buf = _grid_bytes(f, size, g)
    return buf, _check_grid(buf, g)


def _check_budget(path, name, dims, itemsize):
    from .limits import check_box
    check_box(f"NanoVDB grid {name!r} of {path}", dims, itemsize)


_kernels = None
_kernels_lock = threading.Lock()


def _fill_kernels(wp):
    # Defined on first use: warp is optional, and hyvol.nvdb must import without it.
    global _kernels
    with _kernels_lock:
        if _kernels is None:
            @wp.kernel
            def fill_float(grid: wp.uint64, x0: int, y0: int, z: int, out: wp.array2d(dtype=wp.float32)):
                j, i = wp.tid()
                out[j, i] = wp.volume_lookup_f(grid, x0 + i, y0 + j, z)

            @wp.kernel
            def fill_double(grid: wp.uint64, x0: int, y0: int, z: int, out: wp.array2d(dtype=wp.float64)):
                j, i = wp.tid()
                out[j, i] = wp.volume_lookup(grid, x0 + i, y0 + j, z, dtype=wp.float64)

            _kernels = {FLOAT: fill_float, DOUBLE: fill_double}
    return _kernels


def _fill(buf, kind, lo, dims) -> np.ndarray:
    """The grid's values over the box ``dims`` from index ``lo``, as ``(nz, ny, nx)``."""
    from .rendering.warp_backend import MAX_SLICE_BYTES, warp
    wp = warp()
    if wp is None:
        raise VolumeError("reading .nvdb files needs Warp (pip install warp-lang)")
    dtype = VALUES[kind][0].newbyteorder("=")
    nx, ny, nz = dims
    if nx * ny * dtype.itemsize > MAX_SLICE_BYTES:
        raise VolumeError(f"a {nx}x{ny} slice of this grid is more than Warp's arrays can index")
    kernel = _fill_kernels(wp)[kind]
    grid = wp.Volume(wp.array(buf, dtype=wp.uint8, device="cpu"))
    out = np.empty((nz, ny, nx), dtype=dtype)

    def fill(k):
        wp.launch(kernel, dim=(ny, nx), inputs=[grid.id, lo[0], lo[1], lo[2] + k,
                                                wp.array(out[k], device="cpu", copy=False)], device="cpu")

    # One slice per launch, as Warp indexes an array's strides in 32 bits; the first one alone,
    # as it may compile the kernels; the rest of a large box on every core, as a launch runs on
    # one thread (for a small one, starting threads takes longer than the lookups).
    fill(0)
    if nx * ny * nz < PARALLEL_VOXELS:
        for k in range(1, nz):
            fill(k)
    else:
        with ThreadPoolExecutor(max_workers=min(32, os.cpu_count() or 1)) as pool:
            list(pool.map(fill, range(1, nz)))
    return out


def load(path, grid: str | None = None, spacing=None) -> Volume:
    """Grid ``grid`` of a NanoVDB file as a Volume (default: the first float or double grid).

    Fog volumes keep their values, level sets become a density (``hyvol.vdb.level_set_density``);
    the grid's map gives the spacing, the origin and a rotation.
    """
    from .vdb import level_set_density, placement
    path = os.fspath(path)
    g = _pick(path, _open(path, _frame), grid)
    itemsize = VALUES[g.type][0].itemsize
    if g.meta is not None and any(g.meta[12:18]):   # the file's own box: the memory is known before reading
        _check_budget(path, g.name, tuple(b - a + 1 for a, b in zip(g.meta[12:15], g.meta[15:18])), itemsize)
    buf, tree = _open(path, _read_grid, g)
    if tree.voxels == 0:
        raise VolumeError(f"NanoVDB grid {g.name!r} in {path} has no active voxels")
    dims = tuple(b - a + 1 for a, b in zip(tree.lo, tree.hi))
    _check_budget(path, g.name, dims, itemsize)
    voxel, origin, rotation = placement(lambda p: tree.matrix @ np.asarray(p, dtype=np.float64) + tree.translation,
                                        tree.lo, path, g.name)
    arr = _fill(buf, g.type, tree.lo, dims)
    grid_class = CLASSES.get(g.grid_class, "")
    if grid_class == "level set":
        arr = level_set_density(arr, tree.background)
    stem = os.path.splitext(os.path.basename(path))[0]
    return Volume(arr, spacing=spacing or voxel, origin=origin, source=path, name=f"{stem}:{g.name}",
                  grid_class=grid_class, rotation=rotation)
