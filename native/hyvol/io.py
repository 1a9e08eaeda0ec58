"""Loading volumes: raw files, .npy arrays, OpenVDB grids and generated volumes.

``load(path)`` picks the reader by suffix (``.raw``, ``.npy``, ``.vdb``, ``.nvdb``) or by the
``gen:KIND[:N[:SEED]]`` form (see ``hyvol.generate``). Raw and .npy files are read into
memory once, not memory-mapped: a mapped file that another program truncates kills the
reading process (SIGBUS), while a read notices the missing bytes and says so. No input file
is ever written.
"""
from __future__ import annotations

import dataclasses
import os
import re

import numpy as np

from . import progress
from .errors import VolumeError
from .volume import DTYPES, Volume, dims_str

#: ``NAME_XxYxZ_TYPE.raw``, e.g. ``bonsai_256x256x256_uint8.raw``.
RAW_NAME = re.compile(r"^(?P<name>.*?)_(?P<dims>\d+x\d+x\d+)_(?P<type>[a-z0-9]+)\.raw$", re.IGNORECASE)
SUFFIXES = (".raw", ".npy", ".vdb", ".nvdb")


STORAGE = ("auto", "dense", "sparse")


def load(path, dims=None, dtype=None, spacing=None, grid=None, storage: str = "auto") -> Volume:
    """A Volume from a file or a generated-volume name.

    ``dims`` ``(nx, ny, nz)`` and ``dtype`` apply to raw files (they override the name),
    ``grid`` to VDB files; ``spacing`` ``(sx, sy, sz)`` overrides any file's spacing.
    ``storage`` ``"sparse"`` holds the voxels as their non-background 8³ bricks
    (``Volume.pool``; a VDB is read brick by brick, never as its dense box), ``"dense"`` as
    one array; ``"auto"`` is dense unless a VDB's dense box is past the memory budget.
    """
    if storage not in STORAGE:
        raise VolumeError(f"unknown storage {storage!r} (choose from {', '.join(STORAGE)})")
    text = os.fspath(path)
    if isinstance(text, bytes):
        text = os.fsdecode(text)
    if os.path.splitext(text)[1].lower() == ".vdb" and storage != "dense":
        from . import vdb
        _check_readable(text)
        _only(text, "VDB files", dims=dims, dtype=dtype)
        if storage == "sparse" or not vdb.box_fits(text, grid):
            return _vdb_bricks(text, grid, spacing)
    vol = _load(text, dims, dtype, spacing, grid)
    return sparse(vol) if storage == "sparse" else vol


def sparse(vol, background=None) -> Volume:
    """``vol`` with its voxels as a brick pool (the same volume where it is one already).

    ``background`` defaults to the most common value of the volume's corners and faces'
    sample, the value empty space holds in scans and simulations alike."""
    from ._native import core
    _core = core()
    if vol.pool is not None:
        return vol
    if background is None:
        background = _background(vol.data)
    pool = _core.BrickPool.from_dense(vol.data, background)
    return dataclasses.replace(vol, data=None, pool=pool)


def _background(data) -> float:
    edge = np.concatenate([data[0].ravel(), data[-1].ravel(), data[:, 0].ravel(), data[:, -1].ravel(),
                           data[:, :, 0].ravel(), data[:, :, -1].ravel()])
    values, counts = np.unique(edge, return_counts=True)
    return values[int(np.argmax(counts))].item()


def _vdb_bricks(path, grid, spacing) -> Volume:
    """A VDB grid straight from its bricks into a sparse Volume."""
    from . import vdb_bricks
    from ._native import core
    _core = core()
    b = vdb_bricks.read(path, grid)
    try:
        pool = _core.BrickPool.from_bricks(b.dims, b.coords, b.values, b.background)
    except ValueError as e:           # a box the pool's tables cannot address
        raise VolumeError(f"VDB grid of {path} cannot be held as bricks: {str(e).splitlines()[0]}") from None
    return Volume(None, pool=pool, spacing=spacing or b.spacing, origin=b.origin, source=b.source, name=b.name,
                  grid_class=b.grid_class, rotation=b.rotation)


def _load(path, dims, dtype, spacing, grid) -> Volume:
    text = os.fspath(path)
    if isinstance(text, bytes):
        text = os.fsdecode(text)
    if text.startswith("gen:"):
        _only(text, "generated volumes", dims=dims, dtype=dtype, grid=grid)
        return _generated(text, spacing)
    _check_readable(text)
    suffix = os.path.splitext(text)[1].lower()
    if suffix not in SUFFIXES:
        raise VolumeError(f"unknown volume file type {suffix or '(no suffix)'!r} of {text} "
                          f"(use .raw, .npy, .vdb, .nvdb or gen:KIND[:N])")
    if suffix == ".raw":
        _only(text, "raw files", grid=grid)
        return load_raw(text, dims=dims, dtype=dtype, spacing=spacing)
    if suffix == ".npy":
        _only(text, ".npy files", dims=dims, dtype=dtype, grid=grid)
        return load_npy(text, spacing=spacing)
    if suffix == ".nvdb":
        _only(text, "NanoVDB files", dims=dims, dtype=dtype)
        from . import nvdb
        return nvdb.load(text, grid=grid, spacing=spacing)
    _only(text, "VDB files", dims=dims, dtype=dtype)
    from . import vdb
    return vdb.load(text, grid=grid, spacing=spacing)


def _only(text, what, **given):
    extra = [k for k, v in given.items() if v is not None]
    if extra:
        raise VolumeError(f"{', '.join('--' + k for k in extra)} do not apply to {what} ({text})")


def _check_readable(path):
    if not os.path.exists(path):
        raise VolumeError(f"volume file not found: {path}")
    if os.path.isdir(path):
        raise VolumeError(f"{path} is a directory, not a volume file")
    if not os.path.isfile(path):
        raise VolumeError(f"{path} is not a regular file")
    try:
        with open(path, "rb"):
            pass
    except OSError as e:
        raise VolumeError(f"cannot read {path}: {e.strerror or e}") from None


def _check_dims(dims, path) -> tuple[int, int, int]:
    try:
        d = tuple(int(x) for x in dims)
    except (TypeError, ValueError):
        raise VolumeError(f"dims of {path} must be three integers nx, ny, nz, got {dims!r}") from None
    if len(d) != 3:
        raise VolumeError(f"dims of {path} must be three integers nx, ny, nz, got {dims!r}")
    if min(d) <= 0:
        raise VolumeError(f"dims of {path} must be positive, got {dims_str(d)}")
    return d


def _check_dtype(name, path) -> np.dtype:
    key = str(name).lower()
    if key not in DTYPES:
        raise VolumeError(f"unknown voxel type {name!r} for {path} (use one of {', '.join(DTYPES)})")
    return np.dtype(DTYPES[key]).newbyteorder("<")


def parse_raw_name(path):
    """``(name, (nx, ny, nz), type name)`` from ``NAME_XxYxZ_TYPE.raw``, or None."""
    m = RAW_NAME.match(os.path.basename(path))
    if not m:
        return None
    return m["name"], tuple(int(x) for x in m["dims"].lower().split("x")), m["type"].lower()


#: Bytes read per call from a raw file (about a tenth of a second from a disk).
READ_CHUNK = 64 << 20


def load_raw(path, dims=None, dtype=None, spacing=None) -> Volume:
    """A raw little-endian file; explicit dims/dtype beat the name."""
    parsed = parse_raw_name(path)
    name = parsed[0] if parsed else os.path.splitext(os.path.basename(path))[0]
    if dims is None or dtype is None:
        if parsed is None:
            missing = " and ".join(w for w, v in (("dims", dims), ("type", dtype)) if v is None)
            raise VolumeError(f"cannot tell the {missing} of {path}: name it NAME_XxYxZ_TYPE.raw "
                              f"or pass --dims nx,ny,nz --dtype TYPE")
        dims = parsed[1] if dims is None else dims
        dtype = parsed[2] if dtype is None else dtype
    d = _check_dims(dims, path)
    dt = _check_dtype(dtype, path)
    need = d[0] * d[1] * d[2] * dt.itemsize
    have = os.path.getsize(path)
    if have != need:
        raise VolumeError(f"raw file {path} has {have} bytes but {dims_str(d)} {dt.name} needs {need} bytes")
    data = np.empty((d[2], d[1], d[0]), dtype=dt)
    task = progress.current()
    try:
        with open(path, "rb") as f:
            # In pieces, so a watcher sees the read advance and Esc stops it between pieces.
            buf, got = memoryview(data).cast("B"), 0
            while got < need:
                task.check()
                n = f.readinto(buf[got:got + READ_CHUNK])
                if not n:
                    break
                got += n
                task.report(got / need)
    except OSError as e:
        raise VolumeError(f"cannot read {path}: {e.strerror or e}") from None
    if got != need:
        raise VolumeError(f"raw file {path} changed while it was read: {got} of {need} bytes")
    data.flags.writeable = False     # the volume is an input: nothing in hyvol writes to it
    return Volume(data, spacing=spacing or (1.0, 1.0, 1.0), source=str(path), name=name)


def _npy_header(path):
    """``(shape, dtype)`` from a .npy header, checked against the file's size before anything
    is allocated (a damaged header could otherwise ask for any amount of memory)."""
    fmt = np.lib.format
    with open(path, "rb") as f:
        major, _ = fmt.read_magic(f)
        read = fmt.read_array_header_1_0 if major == 1 else fmt.read_array_header_2_0
        shape, _, dtype = read(f)
        start = f.tell()
    if dtype.hasobject:
        raise ValueError("it holds Python objects")
    need = int(np.prod(shape, dtype=object)) * dtype.itemsize
    have = os.path.getsize(path) - start
    if need != have:
        raise ValueError(f"its header promises {need} bytes of data, the file holds {have}")
    return shape, dtype


def load_npy(path, spacing=None) -> Volume:
    """A 3-D ``(nz, ny, nx)`` .npy array (any byte order: stored in the machine's own)."""
    try:
        _npy_header(path)
        data = np.load(path, allow_pickle=False)
    except MemoryError:
        raise VolumeError(f"{path} is too large to read into memory") from None
    except Exception as e:   # numpy's header parser raises many kinds (SyntaxError, TokenError, ...)
        raise VolumeError(f"{path} is not a readable .npy array: {str(e).splitlines()[0] if str(e) else e}") from None
    if not isinstance(data, np.ndarray) or data.ndim != 3:
        shape = getattr(data, "shape", None)
        raise VolumeError(f"{path} must hold a 3-D array (nz, ny, nx), got shape {shape}")
    if data.dtype.name not in DTYPES:
        raise VolumeError(f"{path} holds {data.dtype.name} voxels (use one of {', '.join(DTYPES)})")
    name = os.path.splitext(os.path.basename(path))[0]
    vol = Volume(data, spacing=spacing or (1.0, 1.0, 1.0), source=str(path), name=name)
    vol.data.flags.writeable = False     # the volume is an input: nothing in hyvol writes to it
    return vol


def parse_gen(text):
    """``(kind, n, seed)`` of ``gen:KIND[:N[:SEED]]`` (N default 256, SEED default 0)."""
    parts = text.split(":")[1:]
    if not 1 <= len(parts) <= 3 or not parts[0]:
        raise VolumeError(f"generated volume names look like gen:KIND[:N[:SEED]], got {text!r}")
    try:
        n = int(parts[1]) if len(parts) > 1 else 256
        seed = int(parts[2]) if len(parts) > 2 else 0
    except ValueError:
        raise VolumeError(f"size and seed of {text!r} must be integers") from None
    if n <= 0:
        raise VolumeError(f"size of {text!r} must be positive, got {n}")
    if seed < 0:
        raise VolumeError(f"seed of {text!r} must be 0 or more, got {seed}")
    return parts[0], n, seed


def _generated(text, spacing) -> Volume:
    from . import generate
    kind, n, seed = parse_gen(text)
    vol = generate.by_name(kind, n, seed)
    if spacing is not None:
        vol = dataclasses.replace(vol, spacing=spacing)
    return vol
