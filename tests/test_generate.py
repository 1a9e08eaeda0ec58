"""Generated volumes: the native kernel against a numpy oracle, determinism, resolution
independence, occupancy of nbody and of both cluster sweeps, and the analytic shapes."""
import math

import numpy as np
import pytest

from hyvol import generate, tf
from hyvol.errors import VolumeError


def occupancy(vol):
    return tf.default_for(vol).nonempty_fraction(vol.data)


# ----- the kernel -------------------------------------------------------------------------
def oracle(balls, tubes, shape):
    """The profile of generate.render_scene in float64 numpy, every primitive at every voxel."""
    nz, ny, nx = shape
    z, y, x = np.meshgrid(*[(np.arange(k) + 0.5) / k for k in (nz, ny, nx)], indexing="ij")
    q = np.stack([x, y, z], axis=-1).astype(np.float64)
    best = np.zeros(shape)
    edge = float(generate.EDGE)
    rows = [(b[:3], b[:3], *b[3:]) for b in balls] + [(t[:3], t[3:6], *t[6:]) for t in tubes]
    dists = []
    for a, b, r, peak, core, tail in rows:
        a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
        ab = b - a
        t = np.clip(((q - a) @ ab) / max(ab @ ab, 1e-30), 0.0, 1.0) if ab @ ab > 0 else np.zeros(shape)
        d = np.linalg.norm(q - a - t[..., None] * ab, axis=-1)
        s = d / r
        inside = edge + (peak - edge) * (1 - s * s) ** 2 / (1 + s * s / core ** 2)
        tl = np.clip((1 + tail - s) / tail, 0, None) ** 2 * (edge - 1) if tail > 0 else np.zeros(shape)
        best = np.maximum(best, np.where(s < 1, inside, tl))
        dists.append(np.abs(s - 1))
    return np.minimum(np.floor(best), 255).astype(np.uint8), np.min(dists, axis=0)


def test_kernel_matches_numpy_oracle():
    rng = np.random.default_rng(5)
    balls = np.column_stack([rng.uniform(0.1, 0.9, (9, 3)), rng.uniform(0.02, 0.15, 9),
                             rng.uniform(60, 255, 9), rng.uniform(0.1, 1.0, 9), rng.uniform(0, 0.8, 9)])
    balls[0, 6] = 0.0  # one ball without tail
    tubes = np.column_stack([rng.uniform(0, 1, (5, 3)), rng.uniform(0, 1, (5, 3)), rng.uniform(0.01, 0.05, 5),
                             rng.uniform(40, 200, 5), rng.uniform(0.2, 1.0, 5), rng.uniform(0.2, 1.0, 5)])
    n = 72  # bins of 8 voxels: primitives straddle many bins
    got = generate.render_scene(balls, tubes, n)
    want, near_edge = oracle(balls, tubes, (n, n, n))
    assert np.count_nonzero(want >= generate.EDGE) > 1000
    diff = np.abs(got.astype(int) - want.astype(int))
    # float32 vs float64: values may round apart by one; classification only at the very edge.
    assert diff.max() <= 1
    cls_differs = (got >= generate.EDGE) != (want >= generate.EDGE)
    assert not np.any(cls_differs & (near_edge > 1e-4))
    assert np.count_nonzero(diff) < 0.01 * got.size


def test_kernel_fills_slabs_like_the_whole():
    balls, tubes = generate.nbody_scene(3)
    whole = generate.render_scene(balls, tubes, 96)
    from hyvol import _core
    parts = np.empty_like(whole)
    for z0 in (0, 17, 50):
        z1 = {0: 17, 17: 50, 50: 96}[z0]
        slab = np.empty((z1 - z0, 96, 96), np.uint8)
        _core.generate_scene(slab, balls, tubes, z0, 96, float(generate.EDGE))
        parts[z0:z1] = slab
    assert np.array_equal(parts, whole)
    with pytest.raises(ValueError):
        _core.generate_scene(np.empty((10, 96, 96), np.uint8), balls, tubes, 90, 96, 26.0)


# ----- nbody --------------------------------------------------------------------------------
def test_nbody_is_deterministic_by_seed():
    a, b, c = generate.nbody(96, 0), generate.nbody(96, 0), generate.nbody(96, 1)
    assert a.data.tobytes() == b.data.tobytes()
    assert a.data.tobytes() != c.data.tobytes()
    assert a.name == "nbody-96" and c.name == "nbody-96-s1"


@pytest.mark.parametrize("n", [128, 256])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_nbody_occupancy_under_default_tf(n, seed):
    vol = generate.nbody(n, seed)
    t = tf.default_for(vol)
    assert t.name == "sparse-simulation"
    frac = t.nonempty_fraction(vol.data)
    assert 0.001 <= frac <= 0.002
    # The default TF's empty range is exactly the values below EDGE: tails and background.
    assert frac == np.count_nonzero(vol.data >= generate.EDGE) / vol.data.size
    assert np.count_nonzero((vol.data > 0) & (vol.data < generate.EDGE)) > 0  # faint tails exist
    assert vol.data.max() > 150  # dense cores


def test_nbody_occupancy_at_512():
    assert 0.001 <= occupancy(generate.nbody(512)) <= 0.002


def test_nbody_is_clustered_not_noise():
    vol = generate.nbody(256)
    occ = vol.data >= generate.EDGE
    blocks = occ.reshape(32, 8, 32, 8, 32, 8).any(axis=(1, 3, 5))
    # 0.15 % of voxels; uniform noise would touch nearly every 8^3 block, a clustered
    # scene leaves most blocks empty.
    assert blocks.mean() < 0.1
    balls, tubes = generate.nbody_scene(0)
    radii = balls[:, 3]
    assert radii.max() / np.median(radii) > 4  # halos of many sizes
    assert tubes.shape[0] >= 20
    # Filaments join halos: each tube's ends touch a ball or another tube.
    ends = np.concatenate([tubes[:, :3], tubes[:, 3:6]])
    to_ball = np.min(np.linalg.norm(ends[:, None] - balls[None, :, :3], axis=2) - balls[None, :, 3], axis=1)
    to_tube = np.min(np.linalg.norm(ends[:, None] - ends[None], axis=2) + np.eye(len(ends)) * 9, axis=1)
    assert np.all((to_ball <= 0) | (to_tube < 1e-6))


def test_nbody_is_resolution_independent():
    fine = generate.nbody(256).data >= generate.EDGE
    coarse = generate.nbody(128).data >= generate.EDGE
    f = fine.reshape(16, 16, 16, 16, 16, 16).any(axis=(1, 3, 5))
    c = coarse.reshape(16, 8, 16, 8, 16, 8).any(axis=(1, 3, 5))
    iou = np.count_nonzero(f & c) / np.count_nonzero(f | c)
    assert iou > 0.85
    assert abs(fine.mean() / coarse.mean() - 1) < 0.05


# ----- the synthetic sweeps -------------------------------------------------------------------
@pytest.mark.parametrize("size, tol", [(0.054, 0.06), (0.1, 0.03), (0.207, 0.02)])
def test_clusters_grow_occupancy_follows_size(size, tol):
    vol = generate.clusters_grow(256, size)
    assert tf.default_for(vol).name == "sparse-simulation"
    want = 4 * math.pi * size ** 3
    assert occupancy(vol) == pytest.approx(want, rel=tol)


def test_clusters_grow_sweep_ends():
    assert 0.0018 <= occupancy(generate.clusters_grow(128, 0.054)) <= 0.0022
    assert 0.105 <= occupancy(generate.clusters_grow(128, 0.207)) <= 0.117


@pytest.mark.parametrize("count, tol", [(1, 0.08), (32, 0.03), (128, 0.02)])
def test_clusters_many_occupancy_follows_count(count, tol):
    vol = generate.clusters_many(256, count)
    assert tf.default_for(vol).name == "sparse-simulation"
    assert occupancy(vol) == pytest.approx(count * 4 / 3 * math.pi * 0.029 ** 3, rel=tol)


def test_clusters_many_sweep_ends():
    assert 0.00008 <= occupancy(generate.clusters_many(256, 1)) <= 0.00012
    assert 0.0125 <= occupancy(generate.clusters_many(256, 128)) <= 0.0135


def test_clusters_are_deterministic_and_seeded():
    a = generate.clusters_many(64, 10, seed=4).data
    assert np.array_equal(a, generate.clusters_many(64, 10, seed=4).data)
    assert not np.array_equal(a, generate.clusters_many(64, 10, seed=5).data)
    g = generate.clusters_grow(64, 0.1, seed=2).data
    assert np.array_equal(g, generate.clusters_grow(64, 0.1, seed=2).data)
    assert not np.array_equal(g, generate.clusters_grow(64, 0.1, seed=3).data)


def test_cluster_parameters_out_of_range():
    for bad in (0.0, -0.1, 0.3):
        with pytest.raises(VolumeError, match="size"):
            generate.clusters_grow(64, bad)
    for bad in (0, 513, 2.5):
        with pytest.raises(VolumeError, match="count"):
            generate.clusters_many(64, bad)


# ----- shapes and names -------------------------------------------------------------------------
def brute_force_shape(kind, n):
    c = (np.arange(n) + 0.5) / n
    z, y, x = np.meshgrid(c, c, c, indexing="ij")
    if kind == "box":
        return (np.abs(x - 0.5) < 0.25) & (np.abs(y - 0.5) < 0.25) & (np.abs(z - 0.5) < 0.25)
    if kind == "sphere-shell":
        r = np.sqrt((x - 0.5) ** 2 + (y - 0.5) ** 2 + (z - 0.5) ** 2)
        return (r >= 0.3) & (r < 0.4)
    cube = np.all([(u >= 0.125) & (u < 0.875) for u in (x, y, z)], axis=0)
    st = [np.abs(((u - 0.125) * 8) % 1.0 - 0.5) < 0.25 for u in (x, y, z)]
    return cube & ~((st[0] & st[1]) | (st[1] & st[2]) | (st[0] & st[2]))


@pytest.mark.parametrize("kind", ["box", "sphere-shell", "holes"])
def test_shapes_match_brute_force_and_analytic_fraction(kind):
    vol = generate.by_name(kind, 64)
    mask = vol.data >= generate.EDGE
    assert np.array_equal(mask, brute_force_shape(kind, 64))
    assert np.array_equal(mask, vol.data > 0)
    big = generate.by_name(kind, 192)
    tol = 1e-12 if kind != "sphere-shell" else 0.005
    assert occupancy(big) == pytest.approx(generate.shape_fraction(kind), rel=tol, abs=tol)


def test_holes_leave_tunnels_through_the_cube():
    d = generate.holes(64).data
    # A tunnel along z is empty all the way through.
    assert not d[:, 28, 28].any()
    assert d[:, 24, 24][8:56].all()


@pytest.mark.parametrize("kind", generate.KINDS)
def test_by_name_gives_the_named_kind(kind):
    vol = generate.by_name(kind, 64, 1)
    assert vol.dims == (64, 64, 64) and vol.dtype == "uint8"
    assert vol.name.startswith(f"{kind}-64")
    assert tf.preset_for(vol) == "sparse-simulation"


def test_by_name_rejects_unknown_kind_and_size():
    with pytest.raises(VolumeError, match="unknown generated volume 'galaxy'.*nbody"):
        generate.by_name("galaxy", 64)
    for n in (0, -5, 4, 5000):
        with pytest.raises(VolumeError, match="size"):
            generate.by_name("nbody", n)


# ----- brick-wise generation --------------------------------------------------------------
@pytest.mark.parametrize("make", [lambda s: generate.clusters_grow(61, 0.2, storage=s),
                                  lambda s: generate.clusters_many(40, 12, storage=s),
                                  lambda s: generate.nbody(72, storage=s)],
                         ids=["clusters-grow-61", "clusters-many-40", "nbody-72"])
def test_a_scene_made_brick_by_brick_holds_the_dense_scenes_voxels(make):
    dense, sparse = make("dense"), make("sparse")
    assert sparse.storage == "sparse" and sparse.data is None and sparse.name == dense.name
    assert np.array_equal(sparse.pool.to_dense(), dense.data)
    # only the bricks holding a non-zero voxel are kept
    n = -(-np.asarray(dense.data.shape) // 8)
    pad = np.pad(dense.data, [(0, -s % 8) for s in dense.data.shape])
    held = pad.reshape(n[0], 8, n[1], 8, n[2], 8).any(axis=(1, 3, 5))
    assert sparse.pool.brick_count == int(held.sum()) < held.size


def test_a_scene_storage_other_than_dense_or_sparse_is_refused_in_one_line():
    with pytest.raises(VolumeError, match="storage must be"):
        generate.clusters_grow(32, 0.1, storage="packed")
