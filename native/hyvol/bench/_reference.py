"""The benchmarks' view of the float64 oracle (hyvol.reference): the reference image and the
oracle's sample count, and the error measures against them. An image computed on a lattice of
pixels (every ``stride``-th pixel centre) is compared on those pixels only."""
from __future__ import annotations

import numpy as np

from ..reference import march


def reference(vol, tf, cam, step: float = 0.125, stride: int = 1, chunk: int = 16384) -> np.ndarray:
    """Premultiplied RGBA float64 ``(ceil(H/stride), ceil(W/stride), 4)``, every lattice sample."""
    return march(vol, tf, cam, step, 1.0, stride, chunk)[0]


def oracle(vol, tf, cam, step: float = 1.0, ert: float = 0.99, stride: int = 1, chunk: int = 16384) -> np.ndarray:
    """int64 per pixel: the lattice samples with classified alpha > 0 that a ray takes before
    early termination (DESIGN.md §7's least number of samples any exact method can take)."""
    return march(vol, tf, cam, step, ert, stride, chunk)[2]


# ----- error measures ------------------------------------------------------------------------
def on_lattice(img: np.ndarray, stride: int) -> np.ndarray:
    return np.asarray(img, dtype=np.float64)[::stride, ::stride]


def psnr(img, ref) -> float:
    """PSNR in dB over all four premultiplied channels (peak 1)."""
    mse = float(np.mean((np.asarray(img, np.float64) - ref) ** 2))
    return float("inf") if mse == 0 else 10.0 * np.log10(1.0 / mse)


def max_abs(img, ref) -> float:
    return float(np.max(np.abs(np.asarray(img, np.float64) - ref)))


def ssim(img, ref) -> float:
    """Mean SSIM of the tone-mapped images' luminance, 7x7 box windows (Wang et al. constants)."""
    from ._plots import tone
    a = _luma(tone(np.asarray(img, np.float64)))
    b = _luma(tone(np.asarray(ref, np.float64)))
    k = 7
    if min(a.shape) < k:
        return float("nan")
    c1, c2 = 0.01 ** 2, 0.03 ** 2

    def box(x):
        s = np.cumsum(np.cumsum(np.pad(x, ((1, 0), (1, 0))), 0), 1)
        return (s[k:, k:] - s[:-k, k:] - s[k:, :-k] + s[:-k, :-k]) / (k * k)
    ma, mb = box(a), box(b)
    va, vb, cov = box(a * a) - ma ** 2, box(b * b) - mb ** 2, box(a * b) - ma * mb
    s = ((2 * ma * mb + c1) * (2 * cov + c2)) / ((ma ** 2 + mb ** 2 + c1) * (va + vb + c2))
    return float(s.mean())


def _luma(rgb):
    return rgb @ np.array([0.2126, 0.7152, 0.0722])
