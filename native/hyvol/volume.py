"""The one volume type every part of hyvol passes around (DESIGN.md §2)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import VolumeError

#: Voxels along one axis, at most (exclusive).
MAX_AXIS = 2**31
F32_MAX = float(np.finfo(np.float32).max)
#: Spacing and box sides the float32 renderers can place (1 / spacing stays a normal float).
MIN_SPACING, MAX_EXTENT = 1e-30, 1e30

#: Voxel types a volume may hold, by the names used in raw file names and the CLI.
DTYPES = {
    "uint8": np.uint8,
    "uint16": np.uint16,
    "int16": np.int16,
    "float32": np.float32,
    "float64": np.float64,
}


@dataclass(eq=False)
class Volume:
    """A scalar volume in volume space.

    ``data`` has shape ``(nz, ny, nx)``, C order, x fastest. Voxel ``(i, j, k)`` covers
    ``[i, i+1] x [j, j+1] x [k, k+1]`` times ``spacing``; its value sits at the centre.
    ``origin`` is where volume space's corner sits in the source's world (for a VDB, the
    world point of index ``bbox_min - 0.5``: OpenVDB's values sit at index points); the add-on places the object there, turned
    by ``rotation``.
    """

    data: np.ndarray
    spacing: tuple[float, float, float] = (1.0, 1.0, 1.0)
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    source: str = ""
    name: str = ""
    #: What the values mean, where the source says: ``"fog"`` (a density), ``"level set"``
    #: (read as a density in [0, 1] that is 0.5 on the surface), or ``""`` (not known).
    grid_class: str = ""
    #: The rotation (3x3, rows) of volume space in the source's world: a VDB's transform may
    #: turn its grid; None for none. The world point of volume point p is origin + rotation @ p.
    rotation: tuple | None = None
    #: The voxels as their non-background 8³ bricks (a ``hyvol._core.BrickPool``) instead of
    #: ``data``, which is then None: ``storage`` is "sparse".
    pool: object = field(default=None, repr=False)
    _range: tuple[float, float] | None = field(default=None, repr=False)

    def __post_init__(self):
        if self.pool is not None:
            self._check_pool()
        else:
            self._check_data()
        dims = self.dims
        try:
            sp = tuple(float(s) for s in self.spacing)
        except (TypeError, ValueError, OverflowError):
            raise VolumeError(f"spacing must be three positive numbers, got {self.spacing}") from None
        if len(sp) != 3 or not all(np.isfinite(s) and s > 0 for s in sp):
            raise VolumeError(f"spacing must be three positive numbers, got {self.spacing}")
        if not all(MIN_SPACING <= s and s * n <= MAX_EXTENT for s, n in zip(sp, dims)):
            raise VolumeError(f"spacing {sp} with dims {dims_str(dims)}: the renderers work in float32, "
                              f"so each spacing must be at least {MIN_SPACING:g} and each side of the box at most "
                              f"{MAX_EXTENT:g}")
        self.spacing = sp
        self.origin = tuple(float(o) for o in self.origin)
        if self.rotation is not None:
            r = np.asarray(self.rotation, dtype=np.float64)
            if r.shape != (3, 3) or not np.allclose(r @ r.T, np.eye(3), atol=1e-6):
                raise VolumeError(f"rotation must be an orthonormal 3x3 matrix, got {self.rotation}")
            self.rotation = None if np.allclose(r, np.eye(3), atol=1e-12) else tuple(map(tuple, r.tolist()))
        if self._range is None and np.dtype(self.dtype).kind == "f":
            self._check_finite()

    def _check_pool(self):
        if self.data is not None:
            raise VolumeError("a volume holds its voxels either as data or as a brick pool, not both")
        if not all(hasattr(self.pool, a) for a in ("dims", "dtype", "payload", "background", "resident_bytes")):
            raise VolumeError(f"volume pool must be a hyvol._core.BrickPool, not {type(self.pool).__name__}")
        if self.pool.dtype not in DTYPES:
            raise VolumeError(f"unsupported voxel type {self.pool.dtype} (use one of {', '.join(DTYPES)})")
        if max(self.dims) >= MAX_AXIS:
            raise VolumeError(f"volume dims {dims_str(self.dims)}: an axis of {MAX_AXIS} voxels or more "
                              "(the native core indexes each axis in 32 bits)")

    def _check_data(self):
        data = self.data
        if not isinstance(data, np.ndarray):
            raise VolumeError(f"volume data must be a numpy array, not {type(data).__name__}")
        if data.ndim != 3:
            raise VolumeError(f"volume data must be 3-D (nz, ny, nx), got shape {data.shape}")
        if min(data.shape) <= 0:
            raise VolumeError(f"volume dims must be positive, got {dims_str(data.shape[::-1])}")
        if data.dtype.name not in DTYPES:
            raise VolumeError(
                f"unsupported voxel type {data.dtype.name} (use one of {', '.join(DTYPES)})")
        if max(data.shape) >= MAX_AXIS:
            raise VolumeError(f"volume dims {dims_str(data.shape[::-1])}: an axis of {MAX_AXIS} voxels or more "
                              "(the native core indexes each axis in 32 bits)")
        if not data.dtype.isnative:
            # Another byte order (a big-endian .npy): one conversion here, native everywhere after.
            data = self.data = data.astype(data.dtype.newbyteorder("="))
        if not data.flags.c_contiguous:
            # The native core and the renderers read x-fastest memory; one copy here
            # keeps every later stage copy-free.
            self.data = np.ascontiguousarray(data)

    def _check_finite(self):
        # Policy: NaN and inf are rejected on load (one clear error) rather than being
        # classified somehow; a TF cannot give them a meaning that interpolation keeps.
        bad = _count_nonfinite(self.data if self.pool is None else self.pool.payload)
        if bad:
            raise VolumeError(f"volume holds {bad} NaN or infinite values (hyvol accepts finite data only)")
        if self.dtype == "float64":
            # The renderers march float32: a larger value would turn into inf there.
            lo, hi = self.value_range
            big = max(abs(lo), abs(hi))
            if big > F32_MAX:
                raise VolumeError(f"volume holds values up to {big:.4g} in magnitude, beyond float32's {F32_MAX:.4g} "
                                  "(the renderers march float32): rescale the data")

    @property
    def dims(self) -> tuple[int, int, int]:
        """``(nx, ny, nz)``."""
        if self.pool is not None:
            return tuple(int(n) for n in self.pool.dims)
        nz, ny, nx = self.data.shape
        return (nx, ny, nz)

    @property
    def dtype(self) -> str:
        return str(self.pool.dtype) if self.pool is not None else self.data.dtype.name

    @property
    def storage(self) -> str:
        """``"dense"`` (``data``) or ``"sparse"`` (``pool``)."""
        return "dense" if self.pool is None else "sparse"

    @property
    def nbytes(self) -> int:
        """The voxel bytes held: the array, or the pool's bricks and tables."""
        return int(self.data.nbytes) if self.pool is None else int(self.pool.resident_bytes)

    @property
    def voxels(self):
        """What the native index builders read: the array or the pool."""
        return self.data if self.pool is None else self.pool

    def sample(self, voxels: int = 1 << 20) -> np.ndarray:
        """Values on a strided lattice of at most about ``voxels`` points (statistics)."""
        nx, ny, nz = self.dims
        k = max(1, int(np.ceil((nx * ny * nz / voxels) ** (1.0 / 3.0))))
        if self.pool is None:
            return np.asarray(self.data[::k, ::k, ::k])
        z, y, x = np.meshgrid(np.arange(0, nz, k), np.arange(0, ny, k), np.arange(0, nx, k), indexing="ij")
        return np.asarray(self.pool.values_at(z, y, x))

    def dense(self) -> "Volume":
        """This volume with its voxels as one array (itself where they are one already)."""
        if self.pool is None:
            return self
        import dataclasses
        return dataclasses.replace(self, data=self.pool.to_dense(), pool=None)

    @property
    def extent(self) -> tuple[float, float, float]:
        """Size of the volume box in volume space."""
        return tuple(n * s for n, s in zip(self.dims, self.spacing))

    @property
    def value_range(self) -> tuple[float, float]:
        """``(min, max)`` of the voxel values, computed once."""
        if self._range is None:
            lo, hi = _minmax(self.data) if self.pool is None else self.pool.value_range()
            self._range = (float(lo), float(hi))
        return self._range

    def __repr__(self):
        return (f"Volume({self.name or 'unnamed'}, dims={dims_str(self.dims)}, {self.dtype}, "
                f"spacing={self.spacing}{', sparse' if self.pool is not None else ''})")


def dims_str(dims) -> str:
    return "x".join(str(int(d)) for d in dims)


def _slabs(data: np.ndarray, voxels: int = 1 << 24):
    """Views of consecutive z-slabs, so reductions over huge volumes stay in cache-sized pieces."""
    per = max(1, voxels // max(1, data.shape[1] * data.shape[2]))
    for z in range(0, data.shape[0], per):
        yield data[z:z + per]


def _minmax(data: np.ndarray):
    lo, hi = None, None
    for s in _slabs(data):
        a, b = s.min(), s.max()
        lo = a if lo is None else min(lo, a)
        hi = b if hi is None else max(hi, b)
    return lo, hi


def _count_nonfinite(data: np.ndarray) -> int:
    return int(sum(int(np.count_nonzero(~np.isfinite(s))) for s in _slabs(data)))
