"""Brute-force numpy oracles for the spatial index, and a check of the oracle itself against
trilinear samples (the definition the index must be conservative for)."""
import numpy as np
import pytest

from hyvol.tf import TransferFunction, from_points


def dual_ranges(data):
    """min and max of every dual cell d in [-1, n-1]^3 (clamp-to-edge): arrays (nz+1, ny+1, nx+1)."""
    p = np.pad(data, 1, mode="edge")
    lo, hi = p, p
    for ax in range(3):
        sl0 = [slice(None)] * 3
        sl1 = [slice(None)] * 3
        sl0[ax], sl1[ax] = slice(0, -1), slice(1, None)
        lo = np.minimum(lo[tuple(sl0)], lo[tuple(sl1)])
        hi = np.maximum(hi[tuple(sl0)], hi[tuple(sl1)])
    return lo, hi


def dual_nonempty(data, tf):
    lo, hi = dual_ranges(data)
    if data.dtype == np.uint8:
        # The exact max alpha for every (lo, hi) pair of uint8 values, then a lookup.
        v = np.arange(256, dtype=np.float64)
        table = tf.max_alpha(v[:, None], v[None, :]) > 0
        return table[lo, hi]
    return tf.max_alpha(lo, hi) > 0


def brute_mask(data, tf):
    """Voxel cell (i, j, k) is non-empty iff one of its dual cells {i-1, i} x ... is."""
    d = dual_nonempty(data, tf)
    for ax in range(3):
        sl0 = [slice(None)] * 3
        sl1 = [slice(None)] * 3
        sl0[ax], sl1[ax] = slice(0, -1), slice(1, None)
        d = d[tuple(sl0)] | d[tuple(sl1)]
    return d


def trilinear(data, q):
    """Values at voxel-space points q (k, 3) as x, y, z: clamp-to-edge trilinear (DESIGN.md §2)."""
    n = np.array(data.shape[::-1])
    g = q - 0.5
    i0 = np.floor(g).astype(np.int64)
    w = g - i0
    out = np.zeros(len(q))
    for dz in (0, 1):
        for dy in (0, 1):
            for dx in (0, 1):
                ix = np.clip(i0[:, 0] + dx, 0, n[0] - 1)
                iy = np.clip(i0[:, 1] + dy, 0, n[1] - 1)
                iz = np.clip(i0[:, 2] + dz, 0, n[2] - 1)
                wt = (w[:, 0] if dx else 1 - w[:, 0]) * (w[:, 1] if dy else 1 - w[:, 1]) * \
                     (w[:, 2] if dz else 1 - w[:, 2])
                out += wt * data[iz, iy, ix].astype(np.float64)
    return out


def blobs(shape, dtype=np.uint8, seed=0, count=6, scale=200.0, offset=0.0):
    """A smooth test volume: a few Gaussian blobs (some touching the border) over zero."""
    rng = np.random.default_rng(seed)
    nz, ny, nx = shape
    z, y, x = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    v = np.zeros(shape)
    for _ in range(count):
        c = rng.uniform(0, 1, 3) * np.array(shape[::-1])
        r = rng.uniform(1.5, 0.25 * max(shape))
        v += np.exp(-(((x - c[0]) ** 2 + (y - c[1]) ** 2 + (z - c[2]) ** 2) / (2 * r * r)))
    v = np.clip(v, 0, 1) * scale + offset
    if np.dtype(dtype).kind in "iu":
        v = np.round(v)
    return v.astype(dtype)


def spike_tf(n=1024, value_range=(0.0, 255.0)):
    """Alpha zero except one entry whose centre lies strictly between voxel values 127 and 128."""
    a = np.zeros(n)
    a[n // 2] = 1.0
    return TransferFunction(np.c_[np.ones((n, 3)), a], value_range, name="spike")


def test_mask_holds_every_trilinear_sample_with_alpha():
    data = blobs((19, 23, 17), seed=1)
    tf = from_points([(0, 0, 0, 0, 0), (0.3, 1, 1, 1, 0), (0.31, 1, 1, 1, 0.5), (1, 1, 1, 1, 0.5)], (0, 255))
    mask = brute_mask(data, tf)
    rng = np.random.default_rng(2)
    q = rng.uniform(0, 1, (200000, 3)) * np.array(data.shape[::-1])
    a = tf.alpha_at(trilinear(data, q))
    cells = np.floor(q).astype(np.int64)
    hit = a > 0
    assert hit.any() and (~hit).any()
    assert mask[cells[hit, 2], cells[hit, 1], cells[hit, 0]].all()


def test_spike_between_voxel_values_makes_their_cells_non_empty():
    data = np.full((4, 5, 6), 127, np.uint8)
    data[2, 2, 3] = 128
    mask = brute_mask(data, spike_tf())
    assert not spike_tf().nonempty(data).any()     # no voxel value itself has alpha
    # Dual cells holding voxel (3, 2, 2) cover voxel cells x 2..4, y 1..3, z 1..3.
    want = np.zeros_like(mask)
    want[1:4, 1:4, 2:5] = True
    assert np.array_equal(mask, want)
    # ... and a sample between the two values really has alpha there.
    assert tf_alpha_between(spike_tf(), 127, 128) > 0


def tf_alpha_between(tf, a, b):
    return tf.alpha_at(np.linspace(a, b, 10001)).max()


@pytest.mark.parametrize("ax", [0, 1, 2])
def test_dual_ranges_clamp_at_the_border(ax):
    data = np.zeros((3, 3, 3), np.uint8)
    idx = [1, 1, 1]
    idx[ax] = 0
    data[tuple(idx)] = 9
    lo, hi = dual_ranges(data)
    assert lo.shape == (4, 4, 4) and lo.max() == 0 and hi.max() == 9
    # the dual cell d = -1 on that axis repeats the border voxel
    sl = [slice(None)] * 3
    sl[ax] = 0
    assert hi[tuple(sl)].max() == 9
