"""A float64 ray marcher written straight from DESIGN.md §5, and the CPU backend against it.

``reference`` is also the oracle of the counter tests and of the GPU tests (tests/gpu), which
import it from here.
"""
import numpy as np
import pytest

import hyvol
from hyvol.camera import Camera
from hyvol.volume import Volume


def clip_rays(o, d, extent):
    """t_enter = max(0, box entry), t_exit = box exit, per ray (float64)."""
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
    """Trilinear reconstruction, clamp to edge, float64; p is (..., 3) in volume space."""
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


def reference(volume, tf, camera, step=1.0, ert=0.99):
    """(rgba float64 (h, w, 4), lattice samples (h, w), oracle samples (h, w)).

    Lattice samples: those naive takes (up to termination); oracle: those of them whose
    classified alpha is > 0.
    """
    o, d = camera.rays(np.float64)
    t_enter, t_exit = clip_rays(o, d, volume.extent)
    dt = step * min(volume.spacing)
    h, w = t_enter.shape
    rgb = np.zeros((h, w, 3))
    a = np.zeros((h, w))
    lattice = np.zeros((h, w), np.int64)
    oracle = np.zeros((h, w), np.int64)
    alive = t_enter < t_exit
    k = 0
    while alive.any():
        t = t_enter + (k + 0.5) * dt
        alive &= t < t_exit
        if not alive.any():
            break
        ys, xs = np.nonzero(alive)
        p = o[ys, xs] + d[ys, xs] * t[ys, xs, None]
        c = tf.lookup(trilinear(volume.data, volume.spacing, p))
        lattice[ys, xs] += 1
        nz = c[:, 3] > 0
        oracle[ys, xs] += nz
        alpha = 1.0 - (1.0 - c[:, 3]) ** step
        wgt = (1.0 - a[ys, xs]) * alpha
        rgb[ys, xs] += c[:, :3] * wgt[:, None]
        a[ys, xs] += wgt
        if ert < 1.0:
            done = a[ys, xs] >= ert
            alive[ys[done], xs[done]] = False
        k += 1
    return np.concatenate([rgb, a[..., None]], axis=-1), lattice, oracle


def test_cpu_naive_matches_float64_reference_on_a_real_crop(data_dir):
    vol = hyvol.load(data_dir / "bonsai_256x256x256_uint8.raw")
    tf = hyvol.tf.default_for(vol)
    cam = Camera.orbit(vol, width=256, height=256).to_dict()
    cam["crop"] = [104, 96, 136, 128]   # a 32x32 window through the tree's crown
    cam = Camera.from_dict(cam)
    for ert in (0.99, 1.0):
        ref, lattice, _ = reference(vol, tf, cam, ert=ert)
        img, st, counts = hyvol.render(vol, tf, cam, method="naive", backend="cpu", ert=ert, counters=True)
        assert img.shape == (32, 32, 4) and img.dtype == np.float32
        assert ref[..., 3].max() > 0.5          # the window really holds the volume
        assert np.abs(img - ref).max() <= 1e-4
        if ert == 1.0:
            assert np.array_equal(counts["samples"], lattice)


def test_reference_of_a_constant_volume_is_closed_form():
    # A constant volume with constant alpha: A = 1 - (1 - a)^(n) along a ray of n samples.
    vol = Volume(np.full((8, 8, 8), 10, np.uint8))
    tf = hyvol.TransferFunction(np.tile([[0.5, 0.25, 1.0, 0.1]], (4, 1)), (0.0, 255.0))
    cam = Camera.orthographic((4, 4, -5), (4, 4, 4), (0, 1, 0), 4, 4, ortho_height=4.0)
    ref, lattice, oracle = reference(vol, tf, cam, ert=1.0)
    assert np.all(lattice == 8) and np.all(oracle == 8)
    assert np.allclose(ref[..., 3], 1 - 0.9 ** 8)
    img, _, _ = hyvol.render(vol, tf, cam, method="naive", backend="cpu", ert=1.0)
    assert np.allclose(img, ref, atol=1e-6)
    assert np.allclose(img[..., 0], 0.5 * img[..., 3], atol=1e-6)   # premultiplied


@pytest.mark.parametrize("step", [0.5, 2.0])
def test_opacity_correction_keeps_the_integral(step):
    vol = Volume(np.full((8, 8, 8), 10, np.uint8))
    tf = hyvol.TransferFunction(np.tile([[1.0, 1.0, 1.0, 0.2]], (4, 1)), (0.0, 255.0))
    cam = Camera.orthographic((4, 4, -5), (4, 4, 4), (0, 1, 0), 2, 2, ortho_height=2.0)
    img, _, _ = hyvol.render(vol, tf, cam, method="naive", backend="cpu", ert=1.0, step=step)
    assert np.allclose(img[..., 3], 1 - 0.8 ** 8, atol=1e-5)
