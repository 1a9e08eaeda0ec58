"""Transfer functions: the JSON format, lookup, classification and presets (DESIGN.md §3).

A TF is ``N`` RGBA entries over a value range ``[vmin, vmax]``. Entry ``i`` sits at
``u = (i + 0.5) / N`` with ``u = (v - vmin) / (vmax - vmin)``; between entry centres the
lookup is linear, beyond the first and last centre it is clamped. Alpha is opacity per
step of one voxel. A sample is empty exactly when its classified alpha is 0.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import dataclass

import numpy as np

from .errors import TransferFunctionError

MAX_ENTRIES = 8192


@dataclass(eq=False)
class TransferFunction:
    rgba: np.ndarray                 # (N, 4) float32, linear RGB + alpha per voxel step
    range: tuple[float, float]       # (vmin, vmax)
    name: str = ""

    def __post_init__(self):
        try:
            rgba = np.asarray(self.rgba, dtype=np.float64)
        except (TypeError, ValueError, OverflowError):
            raise TransferFunctionError("TF rgba must hold numbers only") from None
        if rgba.ndim != 2 or rgba.shape[1] != 4:
            raise TransferFunctionError(f"TF rgba must be a list of [r, g, b, a] entries, got shape {rgba.shape}")
        n = rgba.shape[0]
        if n < 2 or n > MAX_ENTRIES:
            raise TransferFunctionError(f"TF needs 2 to {MAX_ENTRIES} entries, got {n}")
        if not np.all(np.isfinite(rgba)) or rgba.min() < 0.0 or rgba.max() > 1.0:
            raise TransferFunctionError("TF colors and alphas must be finite numbers in [0, 1]")
        try:
            vmin, vmax = (float(x) for x in self.range)
        except (TypeError, ValueError, OverflowError):
            raise TransferFunctionError(f"TF range must be two numbers [vmin, vmax], got {self.range!r}") from None
        if not (math.isfinite(vmin) and math.isfinite(vmax)):
            raise TransferFunctionError(f"TF range must be finite, got [{vmin}, {vmax}]")
        if not vmin < vmax:
            raise TransferFunctionError(f"TF range needs vmin < vmax, got [{vmin}, {vmax}]")
        # The renderers look entries up in float32, by (v - vmin) * n / (vmax - vmin).
        f32max = float(np.finfo(np.float32).max)   # a Python float: numpy 2 would cast vmin to float32
        if max(abs(vmin), abs(vmax)) > f32max:
            raise TransferFunctionError(f"TF range [{vmin:g}, {vmax:g}] lies beyond float32's range, which the "
                                        "renderers work in")
        if not (np.float32(vmin) < np.float32(vmax) and n / (vmax - vmin) <= f32max):
            raise TransferFunctionError(f"TF range [{vmin:g}, {vmax:g}] is too narrow for float32, which the "
                                        "renderers work in: widen it")
        self.rgba = np.ascontiguousarray(rgba, dtype=np.float32)
        self.range = (vmin, vmax)

    # ----- format -----------------------------------------------------------------
    @property
    def n(self) -> int:
        return int(self.rgba.shape[0])

    @property
    def alpha(self) -> np.ndarray:
        return self.rgba[:, 3]

    def to_dict(self) -> dict:
        return {"range": [self.range[0], self.range[1]],
                "rgba": [[float(c) for c in e] for e in self.rgba]}

    def to_json(self) -> str:
        return json.dumps(self.to_dict())

    def save(self, path: str | os.PathLike) -> None:
        from .files import write_json
        write_json(path, self.to_dict())

    @classmethod
    def from_dict(cls, obj, name: str = "") -> "TransferFunction":
        if not isinstance(obj, dict):
            raise TransferFunctionError("TF JSON must be an object with 'range' and 'rgba'")
        missing = [k for k in ("range", "rgba") if k not in obj]
        if missing:
            raise TransferFunctionError(f"TF JSON lacks {' and '.join(repr(k) for k in missing)}")
        rng, rgba = obj["range"], obj["rgba"]
        if not isinstance(rng, (list, tuple)) or len(rng) != 2:
            raise TransferFunctionError(f"TF range must be [vmin, vmax], got {rng!r}")
        if not isinstance(rgba, (list, tuple)) or not all(
                isinstance(e, (list, tuple)) and len(e) == 4 for e in rgba):
            raise TransferFunctionError("TF rgba must be a list of [r, g, b, a] entries")
        try:
            arr = np.array(rgba, dtype=np.float64).reshape(-1, 4)
            rng = [float(rng[0]), float(rng[1])]
        except (TypeError, ValueError, OverflowError):
            raise TransferFunctionError("TF rgba and range must hold numbers only") from None
        return cls(arr, tuple(rng), name=name)

    @classmethod
    def from_json(cls, text: str, name: str = "") -> "TransferFunction":
        from .files import parse_json
        return cls.from_dict(parse_json(text, "TF", TransferFunctionError), name=name)

    @classmethod
    def load(cls, path: str | os.PathLike) -> "TransferFunction":
        from .files import read_text
        text = read_text(path, "TF", TransferFunctionError)
        return cls.from_json(text, name=os.path.splitext(os.path.basename(str(path)))[0])

    def fingerprint(self) -> str:
        """A stable hash of the TF's contents, for caches that must notice a change."""
        h = hashlib.blake2b(self.rgba.tobytes(), digest_size=12)
        h.update(np.asarray(self.range, dtype=np.float64).tobytes())
        return h.hexdigest()

    # ----- lookup -----------------------------------------------------------------
    def entry_coord(self, v) -> np.ndarray:
        """Continuous entry index ``x = u * N - 0.5`` of values ``v`` (unclamped)."""
        vmin, vmax = self.range
        return (np.asarray(v, dtype=np.float64) - vmin) * (self.n / (vmax - vmin)) - 0.5

    def lookup(self, v) -> np.ndarray:
        """Classified RGBA of values ``v`` (any shape) as float64 ``(..., 4)``."""
        x = np.clip(self.entry_coord(v), 0.0, self.n - 1)
        i0 = np.minimum(np.floor(x).astype(np.int64), self.n - 2)
        w = (x - i0)[..., None]
        t = self.rgba.astype(np.float64)
        return t[i0] * (1.0 - w) + t[i0 + 1] * w

    def alpha_at(self, v) -> np.ndarray:
        # np.interp is the same clamped linear lookup, on the alpha channel alone.
        x = self.entry_coord(v)
        return np.interp(x, np.arange(self.n, dtype=np.float64), self.alpha.astype(np.float64))

    def max_alpha(self, lo, hi) -> np.ndarray:
        """Exact maximum of the classified alpha over the value intervals ``[lo, hi]``.

        Alpha is piecewise linear in the value with knots at the entry centres, so its
        maximum over an interval is at an end or at a centre inside it.
        """
        lo, hi = np.broadcast_arrays(np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64))
        shape = lo.shape
        lo, hi = lo.ravel(), hi.ravel()
        ends = np.maximum(self.alpha_at(lo), self.alpha_at(hi))
        a = self.alpha.astype(np.float64)
        # Sparse table of maxima over entry ranges: O(N log N) once, O(1) per query.
        table = [a]
        while (1 << len(table)) <= self.n:
            p, s = table[-1], 1 << (len(table) - 1)
            table.append(np.maximum(p[:-s], p[s:]))
        i0 = np.clip(np.ceil(self.entry_coord(lo)), 0, self.n - 1).astype(np.int64)
        i1 = np.clip(np.floor(self.entry_coord(hi)), 0, self.n - 1).astype(np.int64)
        inner = i1 >= i0
        length = np.where(inner, i1 - i0 + 1, 1)
        level = np.floor(np.log2(length)).astype(np.int64)
        out = ends.copy()
        for lv in np.unique(level[inner]) if np.any(inner) else []:
            sel = inner & (level == lv)
            t = table[lv]
            m = np.maximum(t[i0[sel]], t[i1[sel] - (1 << lv) + 1])
            out[sel] = np.maximum(out[sel], m)
        return out.reshape(shape)

    # ----- classification -----------------------------------------------------------
    def nonempty(self, data: np.ndarray) -> np.ndarray:
        """Which voxel values classify to alpha > 0 (boolean array shaped like ``data``).

        This is the per-voxel rule of ``hyvol info``. The spatial index is stricter: it
        also counts a voxel cell non-empty when a trilinear sample between voxel centres
        can reach alpha > 0 (see ``hyvol.index``).
        """
        data = np.asarray(data)
        if data.dtype in (np.uint8, np.int8):
            lut = self.alpha_at(np.arange(256) + (0 if data.dtype == np.uint8 else -128)) > 0
            idx = data if data.dtype == np.uint8 else (data.astype(np.int16) + 128)
            return lut[idx]
        if data.dtype in (np.uint16, np.int16):
            base = 0 if data.dtype == np.uint16 else -32768
            lut = self.alpha_at(np.arange(65536) + base) > 0
            return lut[data.astype(np.int64) - base] if base else lut[data]
        return self.alpha_at(data) > 0

    def nonempty_fraction(self, data: np.ndarray, voxels: int = 1 << 24) -> float:
        """Fraction of voxels with alpha > 0, in slabs so huge volumes need no full mask."""
        per = max(1, voxels // max(1, data.shape[1] * data.shape[2]))
        count = 0
        for z in range(0, data.shape[0], per):
            count += int(np.count_nonzero(self.nonempty(data[z:z + per])))
        return count / data.size


# ----- construction helpers and presets -------------------------------------------------
def from_points(points, value_range, n: int = 256, name: str = "") -> TransferFunction:
    """A TF of ``n`` entries interpolated from control points ``(u, r, g, b, a)``, u in [0, 1]."""
    pts = np.asarray(sorted(points, key=lambda p: p[0]), dtype=np.float64)
    u = (np.arange(n) + 0.5) / n
    rgba = np.stack([np.interp(u, pts[:, 0], pts[:, c]) for c in range(1, 5)], axis=1)
    return TransferFunction(rgba, value_range, name=name)


# Control points over the normalised value range. Low values get zero alpha in every
# preset, which removes the faint noise real scans and compressed data carry; "diverging"
# gives zero alpha to the middle instead, where it puts the background.
PRESETS = {
    "ct-bone": [(0.0, 0, 0, 0, 0), (0.36, 0.9, 0.85, 0.75, 0), (0.45, 0.95, 0.9, 0.8, 0.15),
                (1.0, 1.0, 1.0, 0.95, 0.6)],
    "ct-soft-tissue": [(0.0, 0, 0, 0, 0), (0.12, 0.75, 0.35, 0.25, 0), (0.2, 0.85, 0.5, 0.35, 0.04),
                       (0.4, 0.55, 0.85, 0.35, 0.12), (0.7, 0.95, 0.9, 0.8, 0.4), (1.0, 1, 1, 1, 0.6)],
    "angiography": [(0.0, 0, 0, 0, 0), (0.25, 0.8, 0.1, 0.05, 0), (0.35, 0.95, 0.3, 0.15, 0.3),
                    (1.0, 1.0, 0.95, 0.85, 0.9)],
    "sparse-simulation": [(0.0, 0, 0, 0, 0), (0.1, 0.1, 0.2, 0.8, 0), (0.2, 0.2, 0.5, 1.0, 0.05),
                          (0.5, 1.0, 0.6, 0.2, 0.3), (1.0, 1.0, 1.0, 0.9, 0.9)],
    "smoke": [(0.0, 0.8, 0.8, 0.8, 0), (0.05, 0.8, 0.8, 0.8, 0), (0.3, 0.9, 0.9, 0.9, 0.08),
              (1.0, 1.0, 1.0, 1.0, 0.4)],
    # A level set read as a density (0.5 on the surface): opaque from just inside the
    # surface; the darker rim, where grazing rays stop on the band's outer part, outlines it.
    "surface": [(0.0, 0.45, 0.3, 0.2, 0), (0.44, 0.45, 0.3, 0.2, 0), (0.5, 0.8, 0.7, 0.55, 0.5),
                (0.56, 0.95, 0.92, 0.85, 0.95), (1.0, 0.95, 0.92, 0.85, 0.95)],
    # Signed data around its background at u = 0.5: blue below, orange above, opacity
    # growing with the distance as in "sparse-simulation".
    "diverging": [(0.0, 0.15, 0.35, 1.0, 0.9), (0.25, 0.3, 0.55, 1.0, 0.3), (0.4, 0.6, 0.75, 1.0, 0.05),
                  (0.45, 0.8, 0.85, 1.0, 0), (0.55, 1.0, 0.85, 0.7, 0), (0.6, 1.0, 0.7, 0.4, 0.05),
                  (0.75, 1.0, 0.5, 0.15, 0.3), (1.0, 1.0, 0.3, 0.05, 0.9)],
}

#: Voxels the default's statistics look at, at most (a strided subsample of bigger volumes).
SAMPLE_VOXELS = 1 << 20
#: The percentile of the distances from the background that a default range reaches: values
#: beyond it (outliers) look like the end entries, as the lookup clamps.
TOP_PERCENTILE = 99.5
#: uint8 data reaching this far above its background keeps the type's scale [background, 255]:
#: the scale 8-bit data is quantised to and the presets' thresholds (``generate.EDGE``) are
#: tuned on. Below it (labels, masks) the data's own range applies.
UINT8_FULL_SCALE_FROM = 32


def preset_names() -> list[str]:
    return list(PRESETS)


def _background(volume, s: np.ndarray) -> float:
    """The value that means "nothing here"."""
    if volume.grid_class == "fog":
        return 0.0
    vals, counts = np.unique(s, return_counts=True)
    i = int(np.argmax(counts))
    if s.size - counts[i] < 1e-3 * s.size:
        # One value fills the box but for a few specks: it is the structure, shown against 0.
        return 0.0
    if counts[i] >= 0.1 * s.size:
        return float(vals[i])
    # No exact background: the histogram's peak (air in a scan, zero in a signed field)
    # where it stands out, else the low end, from which the values rise.
    lo, hi = np.percentile(s, [100.0 - TOP_PERCENTILE, TOP_PERCENTILE])
    hist, edges = np.histogram(s, bins=256, range=(lo, hi) if hi > lo else None)
    j = int(np.argmax(hist))
    if hist[j] >= 4 * s.size / hist.size:
        return float(0.5 * (edges[j] + edges[j + 1]))
    return float(lo)


def _choose(volume) -> tuple[str, tuple[float, float]]:
    """The default preset and value range of ``volume`` (the rule is ``default_for``'s)."""
    if volume.grid_class == "level set":
        return "surface", (0.0, 1.0)
    s = np.asarray(volume.sample(SAMPLE_VOXELS), dtype=np.float64).ravel()
    bg = _background(volume, s)
    far = s[s != bg] - bg
    if far.size == 0:
        # The subsample saw only the background: the exact extremes are all there is to go by.
        far = np.array(volume.value_range, dtype=np.float64) - bg
        far = far[far != 0]
    one_sided = "smoke" if volume.grid_class == "fog" else "sparse-simulation"
    if far.size == 0:
        return one_sided, _widen(bg, bg + 1.0)
    mag = np.abs(far)
    top = float(np.percentile(mag, TOP_PERCENTILE))
    beyond = mag > 0.1 * top
    # Signed: a fair share of what stands out of the background lies below it.
    if volume.grid_class != "fog" and np.count_nonzero(far[beyond] < 0) >= 0.2 * np.count_nonzero(beyond):
        return "diverging", _widen(bg - top, bg + top)
    above = far[far > 0]
    hi = bg + (float(np.percentile(above, TOP_PERCENTILE)) if above.size else top)
    if volume.dtype == "uint8" and hi - bg >= UINT8_FULL_SCALE_FROM:
        hi = 255.0
    return one_sided, _widen(bg, hi)


def _widen(lo: float, hi: float) -> tuple[float, float]:
    # A range the float32 renderers can resolve and hold (TransferFunction refuses others).
    f32 = float(np.finfo(np.float32).max)
    lo, hi = max(lo, -f32), min(hi, f32)
    return (float(lo), float(max(hi, lo + max(abs(lo), abs(hi), 1e-25) * 1e-6)))


def value_range_for(volume) -> tuple[float, float]:
    """The value range ``default_for`` spans (and the one presets get for ``volume``)."""
    return _choose(volume)[1]


def preset(name: str, volume=None, value_range=None, n: int = 256) -> TransferFunction:
    if name not in PRESETS:
        raise TransferFunctionError(f"unknown TF preset {name!r} (choose from {', '.join(PRESETS)})")
    if value_range is None:
        value_range = value_range_for(volume) if volume is not None else (0.0, 1.0)
    return from_points(PRESETS[name], value_range, n=n, name=name)


def preset_for(volume) -> str:
    """The preset ``default_for`` uses for ``volume``."""
    return _choose(volume)[0]


def default_for(volume) -> TransferFunction:
    """The TF hyvol uses when none is given, chosen from the data (never its name).

    - A level set (``grid_class``, read as a density 0.5 on the surface): "surface" over [0, 1].
    - Otherwise the background is 0 for a fog volume; else the most common value when it
      holds at least 10 % of the voxels; else the histogram's peak where it stands out (4x
      the mean of 256 bins); else the 0.5th percentile. A volume of one value
      (but for specks under 0.1 %) is a block, shown against a background of 0.
    - The range reaches the 99.5th percentile of the distances from the background, so
      a few outliers clamp to the top entry instead of squeezing the rest.
    - Signed data (at least a fifth of the voxels that stand out lie below the background):
      "diverging" over [bg - d, bg + d], blue below, orange above, clear around bg.
    - Else "smoke" (fog) or "sparse-simulation" over [bg, bg + d], d the percentile over
      the values above bg; uint8 data with d >= 32 keeps the type's scale, [bg, 255].

    Statistics come from a strided subsample of at most ``SAMPLE_VOXELS`` voxels.
    """
    name, value_range = _choose(volume)
    return preset(name, value_range=value_range)
