"""The float64 ray marcher written straight from DESIGN.md §5: the oracle every test and
benchmark compares with (the renderers' images, the samples they take).

It takes every lattice sample of a ray (no skipping), reconstructs in float64 and composites
front to back, stopping where early termination would (``ert`` < 1). It is slow, so it works
through the rays in chunks and can take every ``stride``-th pixel centre of the image only;
each pixel it computes is exact.
"""
from __future__ import annotations

import numpy as np


def clip_rays(o, d, extent):
    """``(t_enter, t_exit)`` per ray in float64: ``t_enter = max(0, box entry)``; a ray parallel
    to an axis and outside the box's slab has ``t_exit = -inf``."""
    ext = np.asarray(extent, dtype=np.float64)
    t0 = np.zeros(o.shape[:-1])
    t1 = np.full(o.shape[:-1], np.inf)
    for ax in range(3):
        oa, da = o[..., ax], d[..., ax]
        par = da == 0
        with np.errstate(divide="ignore", invalid="ignore"):
            ta = np.where(par, -np.inf, (0.0 - oa) / da)
            tb = np.where(par, np.inf, (ext[ax] - oa) / da)
        outside = par & ((oa < 0) | (oa > ext[ax]))
        t0 = np.maximum(t0, np.minimum(ta, tb))
        t1 = np.minimum(t1, np.where(outside, -np.inf, np.maximum(ta, tb)))
    return t0, t1


def trilinear(data, spacing, p):
    """Trilinear reconstruction, clamp to edge, float64; ``p`` is ``(..., 3)`` in volume space."""
    nz, ny, nx = data.shape
    q = p / np.asarray(spacing, dtype=np.float64) - 0.5
    i0 = np.floor(q)
    f = q - i0
    i0 = i0.astype(np.int64)
    lim = np.array([nx - 1, ny - 1, nz - 1])
    a = np.clip(i0, 0, lim)
    b = np.clip(i0 + 1, 0, lim)
    out = 0.0
    for cz in (0, 1):
        for cy in (0, 1):
            for cx in (0, 1):
                x = (b if cx else a)[..., 0]
                y = (b if cy else a)[..., 1]
                z = (b if cz else a)[..., 2]
                w = ((f[..., 0] if cx else 1 - f[..., 0]) * (f[..., 1] if cy else 1 - f[..., 1])
                     * (f[..., 2] if cz else 1 - f[..., 2]))
                out = out + w * data[z, y, x].astype(np.float64)
    return out


def march(volume, tf, camera, step: float = 1.0, ert: float = 0.99, stride: int = 1, chunk: int = 16384):
    """``(rgba float64 (h, w, 4), lattice (h, w), oracle (h, w))`` on every ``stride``-th pixel.

    ``lattice``: the samples naive takes (up to termination); ``oracle``: those of them whose
    classified alpha is > 0, the fewest samples any exact method can take (DESIGN.md §7).
    """
    o, d = camera.rays(np.float64)
    o, d = o[::stride, ::stride], d[::stride, ::stride]
    shape = o.shape[:2]
    o, d = o.reshape(-1, 3), d.reshape(-1, 3)
    rgba = np.zeros((o.shape[0], 4))
    lattice = np.zeros(o.shape[0], np.int64)
    oracle = np.zeros(o.shape[0], np.int64)
    for a in range(0, o.shape[0], chunk):
        s = slice(a, a + chunk)
        rgba[s], lattice[s], oracle[s] = _march(volume, tf, o[s], d[s], step, ert)
    return rgba.reshape(*shape, 4), lattice.reshape(shape), oracle.reshape(shape)


def _march(volume, tf, o, d, step, ert):
    t_enter, t_exit = clip_rays(o, d, volume.extent)
    dt = step * min(volume.spacing)
    data = np.asarray(volume.data)
    n = o.shape[0]
    rgb, a = np.zeros((n, 3)), np.zeros(n)
    lattice, oracle = np.zeros(n, np.int64), np.zeros(n, np.int64)
    alive = t_enter < t_exit
    k = 0
    while alive.any():
        t = t_enter + (k + 0.5) * dt
        alive &= t < t_exit
        live = np.flatnonzero(alive)
        if live.size == 0:
            break
        c = tf.lookup(trilinear(data, volume.spacing, o[live] + d[live] * t[live, None]))
        lattice[live] += 1
        oracle[live] += c[:, 3] > 0
        wgt = (1.0 - a[live]) * (1.0 - (1.0 - c[:, 3]) ** step)
        rgb[live] += c[:, :3] * wgt[:, None]
        a[live] += wgt
        if ert < 1.0:
            alive[live[a[live] >= ert]] = False
        k += 1
    return np.concatenate([rgb, a[:, None]], axis=1), lattice, oracle
