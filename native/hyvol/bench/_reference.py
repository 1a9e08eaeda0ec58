"""The float64 reference image of DESIGN.md §5, in numpy, and the error measures against it.

The reference takes every lattice sample (no skipping, no early termination) in float64.
It is slow, so it can be computed on a lattice of pixels (every ``stride``-th pixel centre
of the full image in x and y): each pixel it computes is exact, and an image is compared
on those pixels only.
"""
from __future__ import annotations

import numpy as np


def reference(vol, tf, cam, step: float = 0.125, stride: int = 1, chunk: int = 16384) -> np.ndarray:
    """Premultiplied RGBA float64 ``(ceil(H/stride), ceil(W/stride), 4)``."""
    return _image(vol, tf, cam, step, stride, chunk, 2.0)[0]


def oracle(vol, tf, cam, step: float = 1.0, ert: float = 0.99, stride: int = 1, chunk: int = 16384) -> np.ndarray:
    """int64 per pixel: the lattice samples with classified alpha > 0 that a ray takes before
    early termination (DESIGN.md §7's least number of samples any exact method can take)."""
    return _image(vol, tf, cam, step, stride, chunk, ert if ert < 1.0 else 2.0)[1]


def _image(vol, tf, cam, step, stride, chunk, ert):
    o, d = cam.rays(np.float64)
    o, d = o[::stride, ::stride], d[::stride, ::stride]
    shape = o.shape[:2]
    o, d = o.reshape(-1, 3), d.reshape(-1, 3)
    out = np.zeros((o.shape[0], 4))
    cnt = np.zeros(o.shape[0], dtype=np.int64)
    for a in range(0, o.shape[0], chunk):
        out[a:a + chunk], cnt[a:a + chunk] = _march(vol, tf, o[a:a + chunk], d[a:a + chunk], step, ert)
    return out.reshape(*shape, 4), cnt.reshape(shape)


def _march(vol, tf, o, d, step, ert):
    spacing = np.asarray(vol.spacing, dtype=np.float64)
    ext = np.asarray(vol.extent, dtype=np.float64)
    data = np.asarray(vol.data)
    n = np.array(vol.dims)            # nx, ny, nz
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t0 = (0.0 - o) * inv
        t1 = (ext - o) * inv
    tn = np.nanmax(np.minimum(t0, t1), axis=1)
    tf_ = np.nanmin(np.maximum(t0, t1), axis=1)
    tn = np.maximum(tn, 0.0)
    hit = tf_ > tn
    dt = step * float(spacing.min())
    rgba = np.zeros((o.shape[0], 4))
    count = np.zeros(o.shape[0], dtype=np.int64)
    idx = np.flatnonzero(hit)
    if idx.size == 0:
        return rgba, count
    o, d, tn, tx = o[idx], d[idx], tn[idx], tf_[idx]
    C = np.zeros((idx.size, 3))
    A = np.zeros(idx.size)
    N = np.zeros(idx.size, dtype=np.int64)
    kmax = int(np.ceil(((tx - tn) / dt).max())) + 1
    for k in range(kmax):
        t = tn + (k + 0.5) * dt
        live = np.flatnonzero((t < tx) & (A < ert))
        if live.size == 0:
            break
        p = o[live] + t[live, None] * d[live]
        v = _trilinear(data, p / spacing - 0.5, n)
        c = tf.lookup(v)
        a = 1.0 - np.power(1.0 - c[:, 3], step)
        w = (1.0 - A[live]) * a
        C[live] += w[:, None] * c[:, :3]
        A[live] += w
        N[live] += c[:, 3] > 0
    rgba[idx, :3] = C
    rgba[idx, 3] = A
    count[idx] = N
    return rgba, count


def _trilinear(data, q, n):
    i0 = np.floor(q)
    f = q - i0
    i0 = i0.astype(np.int64)
    lo = np.clip(i0, 0, n - 1)
    hi = np.clip(i0 + 1, 0, n - 1)
    out = 0.0
    for bz in (0, 1):
        z = hi[:, 2] if bz else lo[:, 2]
        wz = f[:, 2] if bz else 1.0 - f[:, 2]
        for by in (0, 1):
            y = hi[:, 1] if by else lo[:, 1]
            wy = f[:, 1] if by else 1.0 - f[:, 1]
            for bx in (0, 1):
                x = hi[:, 0] if bx else lo[:, 0]
                wx = f[:, 0] if bx else 1.0 - f[:, 0]
                out = out + wz * wy * wx * data[z, y, x].astype(np.float64)
    return out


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
