"""A structural check of an OpenVDB file, before OpenVDB's reader sees it.

OpenVDB trusts the length fields of a file: a truncated or damaged file can make it ask
for gigabytes (a string length read from garbage) or read on past the end. This reads the
file's frame as the format lays it out (Archive::readHeader, MetaMap::readMeta,
GridDescriptor::read in OpenVDB's io/) and checks every length and offset against the
file before anything is allocated:

- the header (magic, format version, library version, grid-offset flag, UUID);
- the file's metadata and, per grid, its descriptor (name, type, instance parent and the
  grid, block and end positions, which must lie in order inside the file);
- each grid's own metadata, inside its grid block.

It returns what it read (``GridInfo`` per grid, with the grid's ``file_*`` statistics), so
the caller can check the grid's size against the memory budget and, after OpenVDB has
read it, its voxel count against the count the file promised.
"""
from __future__ import annotations

import os
import struct
from dataclasses import dataclass, field

from .errors import VolumeError

MAGIC = 0x56444220
OLDEST, NEWEST = 213, 300          # OpenVDB reads formats from 213 on; 224 is current
GRID_INSTANCING, BOOST_UUID, SELECTIVE_COMPRESSION, NODE_MASK_COMPRESSION = 216, 218, 220, 222
MAX_NAME = 1 << 16                 # a name or type string, at most
MAX_VALUE = 1 << 26                # one metadata value, at most
MAX_ENTRIES = 1 << 16              # metadata entries or grids, at most
#: Bytes of each fixed-size metadata type OpenVDB registers. OpenVDB reads such a value by
#: its type, not by the size the file gives, so a size that disagrees puts the reader off
#: its frame (a damaged type name once made it read 57 s of garbage as a string length).
FIXED_SIZE = {"bool": 1, "int32": 4, "int64": 8, "float": 4, "double": 8,
              "vec2i": 8, "vec2s": 8, "vec2d": 16, "vec3i": 12, "vec3s": 12, "vec3d": 24,
              "vec4i": 16, "vec4s": 16, "vec4d": 32, "mat4s": 64, "mat4d": 128}


@dataclass
class GridInfo:
    name: str
    type: str
    grid_pos: int
    block_pos: int
    end_pos: int
    meta: dict = field(default_factory=dict)    # the grid's metadata values that hyvol reads


class _Damaged(Exception):
    pass


class _NotVdb(Exception):
    pass


class _Reader:
    def __init__(self, f, size: int):
        self.f, self.size = f, size

    @property
    def pos(self) -> int:
        return self.f.tell()

    def take(self, n: int, end: int | None = None) -> bytes:
        end = self.size if end is None else end
        if n < 0 or self.pos + n > end:
            raise _Damaged(f"a field of {n} bytes at byte {self.pos} runs past byte {end}")
        return self.f.read(n)

    def unpack(self, fmt: str, end=None):
        return struct.unpack("<" + fmt, self.take(struct.calcsize("<" + fmt), end))[0]

    def string(self, end=None, limit=MAX_NAME) -> bytes:
        n = self.unpack("I", end)
        if n > limit:
            raise _Damaged(f"a string of {n} bytes at byte {self.pos - 4}")
        return self.take(n, end)

    def metamap(self, end=None, keep=()) -> dict:
        """A MetaMap: the values of the names in ``keep`` (raw bytes, with their type names)."""
        count = self.unpack("I", end)
        if count > MAX_ENTRIES:
            raise _Damaged(f"{count} metadata entries at byte {self.pos - 4}")
        out = {}
        for _ in range(count):
            name = self.string(end).decode("utf-8", "replace")
            kind = self.string(end).decode("utf-8", "replace")
            at = self.pos
            value = self.string(end, MAX_VALUE)
            if kind in FIXED_SIZE and len(value) != FIXED_SIZE[kind]:
                raise _Damaged(f"metadata {name!r} of type {kind} holds {len(value)} bytes at byte {at}, "
                               f"not {FIXED_SIZE[kind]}")
            if name in keep:
                out[name] = (kind, value)
        return out


#: The per-grid statistics OpenVDB writes, which the checks below read.
STATS = ("file_bbox_min", "file_bbox_max", "file_voxel_count", "file_mem_bytes", "class")


def check(path) -> list[GridInfo]:
    """The grids of the VDB file ``path``, or a VolumeError naming how the file is damaged."""
    try:
        size = os.path.getsize(path)
    except FileNotFoundError:
        raise VolumeError(f"volume file not found: {path}") from None
    except OSError as e:
        raise VolumeError(f"cannot read VDB file {path}: {e.strerror or e}") from None
    try:
        with open(path, "rb") as f:
            return _grids(_Reader(f, size), size)
    except _NotVdb:
        raise VolumeError(f"cannot read VDB file {path}: it is not an OpenVDB file (no VDB magic number)") from None
    except _Damaged as e:
        raise VolumeError(f"VDB file {path} is damaged or truncated: {e} (the file has {size} bytes)") from None
    except UnicodeDecodeError:
        raise VolumeError(f"VDB file {path} is damaged: a grid name or type is not text") from None


def _grids(r: _Reader, size: int) -> list[GridInfo]:
    if size < 8 or r.unpack("q") != MAGIC:
        raise _NotVdb()
    version = r.unpack("I")
    if not OLDEST <= version <= NEWEST:
        raise _Damaged(f"format version {version} (hyvol reads {OLDEST} to {NEWEST})")
    r.take(8)                                   # library major and minor version
    has_offsets = r.unpack("B") != 0
    if SELECTIVE_COMPRESSION <= version < NODE_MASK_COMPRESSION:
        r.take(1)                               # a file-wide compression flag
    uuid = r.take(36 if version >= BOOST_UUID else 16)
    if version >= BOOST_UUID and not all(c in b"0123456789abcdefABCDEF-" for c in uuid):
        raise _Damaged("its UUID is not text")
    r.metamap()
    if not has_offsets:
        return []                               # a streamed file: nothing more to check ahead
    count = r.unpack("i")
    if not 0 <= count <= MAX_ENTRIES:
        raise _Damaged(f"a grid count of {count}")
    grids = []
    for _ in range(count):
        name = r.string().decode("utf-8")
        kind = r.string().decode("utf-8")
        if version >= GRID_INSTANCING:
            r.string()                          # the instance parent's name
        grid_pos, block_pos, end_pos = r.unpack("q"), r.unpack("q"), r.unpack("q")
        if not r.pos <= grid_pos <= block_pos <= end_pos <= size:
            raise _Damaged(f"grid {name!r} claims bytes {grid_pos} to {end_pos}"
                           + (", past the end of the file" if end_pos > size else ", out of order"))
        r.f.seek(grid_pos)
        if version >= NODE_MASK_COMPRESSION:
            r.take(4, block_pos)                # the grid's compression flags
        meta = r.metamap(block_pos, keep=STATS)
        grids.append(GridInfo(name, kind, grid_pos, block_pos, end_pos, meta))
        r.f.seek(end_pos)
    return grids


def stat(info: GridInfo, name: str):
    """A grid statistic as numbers: a tuple for the bounding box, an int for the counts, or None."""
    if name not in info.meta:
        return None
    kind, raw = info.meta[name]
    try:
        if kind == "vec3i" and len(raw) == 12:
            return struct.unpack("<3i", raw)
        if kind == "int64" and len(raw) == 8:
            return struct.unpack("<q", raw)[0]
        if kind == "string":
            return raw.decode("utf-8")
    except (struct.error, UnicodeDecodeError):
        return None
    return None
