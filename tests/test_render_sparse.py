"""The Warp CPU renderer samples a brick pool (``_core.BrickPool``) bit for bit as the dense
array: for every method, camera (perspective outside, orthographic, inside, grazing), TF
(default, narrow spike, opaque at the background) and step 0.5 / 1, the image and the
per-pixel counters from the pool equal the dense ones exactly (np.array_equal).

Until ``Volume`` holds pools, the pool reaches the renderer through ``PoolVolume`` below, a
stand-in with just the attributes the backend and the frame code read; the index (leaves,
cell grids, tree) is the one built from the dense volume, shared by both renderers.
"""
import numpy as np
import pytest

import hyvol
from hyvol import _core
from hyvol.camera import Camera
from test_render_exact import _cam  # the cameras the dense exactness tests use

METHODS = ("naive", "grid", "kd-shallow", "kd-deep", "hybrid-mm", "hybrid-pc")
CAMERAS = ("persp", "ortho", "inside", "grazing")
STEPS = (0.5, 1.0)


class PoolVolume:
    """What the renderer reads of a volume held as a pool: dims (nx, ny, nz), spacing, extent,
    dtype, value_range, storage, nbytes, pool, and data = None."""

    def __init__(self, pool, spacing=(1.0, 1.0, 1.0)):
        self.pool = pool
        self.data = None
        self.dims = tuple(int(n) for n in pool.dims)
        self.spacing = tuple(float(s) for s in spacing)
        self.extent = tuple(n * s for n, s in zip(self.dims, self.spacing))
        self.dtype = pool.dtype
        self.value_range = tuple(pool.value_range())
        self.storage = "sparse"
        self.nbytes = int(pool.resident_bytes)


# ----- scenes ----------------------------------------------------------------------------
def _checker():
    # 3-D checkerboard of 8³ bricks, float32: stored bricks meet only at edges and corners.
    rng = np.random.default_rng(1)
    nx, ny, nz = 48, 40, 32
    z, y, x = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    on = ((x // 8 + y // 8 + z // 8) % 2) == 0
    data = np.where(on, rng.uniform(0.2, 1.0, (nz, ny, nx)), 0.0).astype(np.float32)
    return data, 0.0


def _faces():
    # uint16, background 1000, data on all six faces only; no axis a multiple of 8.
    nx, ny, nz = 37, 29, 45
    z, y, x = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    data = np.full((nz, ny, nx), 1000, np.uint16)
    face = (x == 0) | (x == nx - 1) | (y == 0) | (y == ny - 1) | (z == 0) | (z == nz - 1)
    pattern = (1000 + 600 * (np.sin(0.7 * x) * np.cos(0.5 * y) + np.sin(0.3 * z))).astype(np.uint16)
    data[face] = pattern[face]
    return data, 1000


def _blobs():
    # int16, background -300, blobs of positive values, one in the partial last brick's corner.
    nx, ny, nz = 50, 43, 27
    z, y, x = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    v = np.zeros((nz, ny, nx))
    for (cx, cy, cz, r) in ((12, 10, 8, 6.0), (30, 25, 14, 9.0), (nx - 1, ny - 1, nz - 1, 5.0), (0, ny - 3, 2, 4.0)):
        v += 900 * np.exp(-((x - cx) ** 2 + (y - cy) ** 2 + (z - cz) ** 2) / r ** 2)
    data = np.where(v > 20, -300 + v, -300).astype(np.int16)
    return data, -300


def _f64():
    # float64 (marched in float32), background 0.25, random half of the bricks, tiny partial box.
    rng = np.random.default_rng(2)
    nx, ny, nz = 19, 11, 21
    z, y, x = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    keep = rng.random((3, 2, 3)) < 0.5
    on = keep[z // 8, y // 8, x // 8]
    data = np.where(on, rng.uniform(-1.0, 3.0, (nz, ny, nx)), 0.25)
    return data, 0.25


def _shared(data_dir, name):
    return hyvol.load(data_dir / f"{name}_256x256x256_uint8.raw"), 0


# name: (how to make (volume or array, background), image side, spacing)
SCENES = {
    "bonsai": 40,
    "aneurism": 40,
    "nbody": 40,
    "checker": 32,
    "faces": 32,
    "blobs": 32,
    "f64": 24,
}
SPACING = {"checker": (1.0, 1.25, 0.8), "faces": (0.5, 0.5, 0.5), "blobs": (1.0, 1.0, 2.0)}


@pytest.fixture(scope="module")
def scenes(request):
    made = {}

    def get(name):
        if name not in made:
            if name in ("bonsai", "aneurism"):
                vol, bg = _shared(request.getfixturevalue("data_dir"), name)
            elif name == "nbody":
                vol, bg = hyvol.generate.nbody(128), 0
            else:
                data, bg = {"checker": _checker, "faces": _faces, "blobs": _blobs, "f64": _f64}[name]()
                vol = hyvol.Volume(data, spacing=SPACING.get(name, (1.0, 1.0, 1.0)), name=name)
            pool = _core.BrickPool.from_dense(vol.data, bg)
            made[name] = (vol, PoolVolume(pool, vol.spacing), bg)
        return made[name]
    return get


# ----- transfer functions and cameras ---------------------------------------------------------
def _tfs(vol, bg):
    default = hyvol.tf.default_for(vol)
    lo, hi = default.range
    n = default.n
    # a narrow spike: one entry opaque, at a value the volume holds often (but not the background)
    v = vol.data[::2, ::2, ::2].astype(np.float64)
    v = v[v != bg]
    centre = np.percentile(v, 75) if v.size else 0.5 * (lo + hi)
    spike = np.zeros((n, 4))
    spike[:, :3] = (0.9, 0.6, 0.3)
    spike[int(np.clip((centre - lo) / (hi - lo) * n, 0, n - 1)), 3] = 0.8
    # opaque at the background, which lies inside the range (not clamped to an end entry, where
    # other values would classify as it does), with a narrow bump: reading anything else there
    # changes the picture
    w = hi - lo
    blo, bhi = min(lo, bg - 0.25 * w), max(hi, bg + 0.25 * w)
    at_bg = default.rgba.astype(np.float64)
    x = (bg - blo) * n / (bhi - blo) - 0.5
    i = min(int(np.floor(x)), n - 2)
    at_bg[i:i + 2, 3] = np.maximum(at_bg[i:i + 2, 3], 0.05)
    return {"default": default, "spike": hyvol.TransferFunction(spike, (lo, hi), name="spike"),
            "opaque-bg": hyvol.TransferFunction(at_bg, (blo, bhi), name="opaque-bg")}


def _pool_renderer(dense, pool_volume):
    """A CPU renderer of the pool that shares the dense renderer's index and TF."""
    r = hyvol.Renderer(dense.volume, dense.tf, "naive", backend="cpu")
    r.volume = pool_volume
    r.backend.set_volume(pool_volume)
    return r


# ----- the comparison ----------------------------------------------------------------------
@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("scene", list(SCENES))
def test_pool_renders_the_dense_image_and_counters_bit_for_bit(scenes, scene, method):
    vol, pvol, bg = scenes(scene)
    res = SCENES[scene]
    tfs = _tfs(vol, bg)
    dense = hyvol.Renderer(vol, tfs["default"], method, backend="cpu")
    sparse = _pool_renderer(dense, pvol)
    assert hasattr(sparse.backend.vol, "sub")   # the kernel's Bricks* struct, not a dense array
    bad, lit = [], 0
    for tname, tf in tfs.items():
        dense.set_tf(tf)
        sparse.index = dense.index
        sparse.set_tf(tf)
        sparse.set_method(method)
        for kind in CAMERAS:
            cam = _cam(vol, kind, res)
            for step in STEPS:
                a, _, ca = dense.render(cam, step=step, counters=True)
                b, _, cb = sparse.render(cam, step=step, counters=True)
                lit += int(a[..., 3].max() > 0)
                if not np.array_equal(a, b):
                    bad.append(f"{tname}/{kind}/step {step}: image, max |diff| {np.abs(a - b).max():.3g}")
                for k in ("samples", "steps", "nonempty"):
                    if not np.array_equal(ca[k], cb[k]):
                        bad.append(f"{tname}/{kind}/step {step}: {k} differ at {int((ca[k] != cb[k]).sum())} pixels")
    assert not bad, "\n".join(bad)
    assert lit >= len(CAMERAS) * len(STEPS)   # not a comparison of empty pictures


# ----- the upload ------------------------------------------------------------------------
def test_the_pool_is_marched_in_place_without_a_dense_copy(scenes):
    vol, pvol, _ = scenes("blobs")
    from hyvol.rendering.warp_backend import WarpBackend
    be = WarpBackend(threads=1)
    be.set_volume(pvol)
    b, pool = be.vol, pvol.pool
    assert b.payload.ptr == pool.payload.ctypes.data and b.payload.shape == (pool.sub_brick_count * 4, 4, 4)
    assert b.mask.ptr == pool.mask.ctypes.data and b.base.ptr == pool.base.ctypes.data
    assert b.top.ptr == pool.top.ctypes.data and b.top.shape == tuple(pool.regions[::-1])
    assert b.sub.ptr == pool.sub.ctypes.data and b.shift == pool.shift
    assert b.bg == -300.0
    # the table views are read-only numpy views of the pool
    assert not pool.top.flags.writeable and not pool.sub.flags.writeable
    assert pool.top.dtype == np.int32 and pool.sub.dtype == np.int32


def test_table_views_give_the_pools_slots(scenes):
    vol, pvol, bg = scenes("checker")
    pool = pvol.pool
    top, sub, sh = pool.top, pool.sub, pool.shift
    m = (1 << sh) - 1
    bx, by, bz = np.meshgrid(*(np.arange(n) for n in pool.bricks), indexing="ij")
    blk = top[bz >> sh, by >> sh, bx >> sh]
    slot = np.where(blk >= 0, sub[np.maximum(blk, 0) * (1 << 3 * sh) + (((bz & m) << sh | (by & m)) << sh) + (bx & m)], -1)
    stored = slot >= 0
    assert stored.sum() == pool.brick_count
    assert np.array_equal(pool.coords[slot[stored]], np.stack([bx[stored], by[stored], bz[stored]], 1))
    assert np.array_equal(stored, ((bx + by + bz) % 2) == 0)


def test_the_dense_slice_limit_does_not_bind_a_pool():
    # x-y slices of 2.5 GB dense, one brick stored: the CPU backend marches it.
    dims = (50000, 50000, 8)
    coords = np.array([[3000, 3000, 0]], np.int32)
    values = np.full((1, 8, 8, 8), 200, np.uint8)
    pool = _core.BrickPool.from_bricks(dims, coords, values, 0)
    pvol = PoolVolume(pool)
    from hyvol.rendering.frame import frame_params
    from hyvol.rendering.warp_backend import WarpBackend
    be = WarpBackend(threads=1)
    be.set_volume(pvol)
    be.set_tf(hyvol.tf.preset("sparse-simulation", value_range=(0.0, 255.0)))
    c = np.array([3000 * 8 + 4.0, 3000 * 8 + 4.0, 4.0])
    cam = Camera.orthographic(c + [0, 0, 20.0], c, (0, 1, 0), 8, 8, ortho_height=16.0)
    img, counts, _ = be.render(frame_params(cam, pvol, 1.0, 1.0), "naive", pvol, True)
    assert (counts["samples"] == 8).all()
    inside = img[2:6, 2:6, 3]
    assert (inside > 0).all() and (img[0, :, 3] == 0).all()


def test_a_volume_holding_a_pool_renders_through_the_public_api(scenes):
    """Once ``Volume`` takes ``pool=`` (with data None), hyvol.render reads it through the pool."""
    import dataclasses
    if "pool" not in {f.name for f in dataclasses.fields(hyvol.Volume)}:
        pytest.skip("this hyvol's Volume holds no pool yet")
    vol, pvol, _ = scenes("faces")
    sparse = hyvol.Volume(None, spacing=vol.spacing, pool=pvol.pool)
    tf = hyvol.tf.default_for(vol)
    cam = _cam(vol, "persp", 24)
    a, sa, ca = hyvol.render(vol, tf, cam, method="naive", backend="cpu", counters=True)
    b, sb, cb = hyvol.render(sparse, tf, cam, method="naive", backend="cpu", counters=True)
    assert np.array_equal(a, b) and all(np.array_equal(ca[k], cb[k]) for k in ca)
    # the CPU reads the compact payload in place; a dense volume has no pool layout
    assert (sa["storage"], sa["pool_layout"], sb["storage"], sb["pool_layout"]) == ("dense", None, "sparse", "compact")


def test_a_pool_of_no_bricks_reads_the_background_everywhere():
    data = np.full((9, 10, 11), 7, np.uint8)
    data[0, 0, 0] = 9        # the range needs two values; one brick stays stored ...
    vol = hyvol.Volume(data)
    empty = _core.BrickPool.from_dense(np.full((9, 10, 11), 7, np.uint8), 7)
    assert empty.brick_count == 0 and empty.payload.shape == (0, 4, 4) and empty.sub.shape == (0,)
    # ... and the all-background pool renders the all-background dense volume
    full = hyvol.Volume(np.full((9, 10, 11), 7, np.uint8))
    tf = _tfs(vol, 7)["opaque-bg"]
    cam = _cam(full, "persp", 16)
    for method in ("naive", "hybrid-pc"):
        dense = hyvol.Renderer(full, tf, method, backend="cpu")
        sparse = _pool_renderer(dense, PoolVolume(empty))
        sparse.index = dense.index
        sparse.set_method(method)
        a, _, ca = dense.render(cam, counters=True)
        b, _, cb = sparse.render(cam, counters=True)
        assert a[..., 3].max() > 0 and np.array_equal(a, b)
        assert all(np.array_equal(ca[k], cb[k]) for k in ca)


# ----- boxes far larger than their voxels ----------------------------------------------------
def _two_voxels(dims):
    """Two voxels of 200 at the box's opposite corners, as a pool (the box is never dense)."""
    far = [(n - 1) // 8 for n in dims]
    vals = np.zeros((2, 8, 8, 8), np.uint8)
    vals[0, 0, 0, 0] = 200
    hi = [(n - 1) % 8 for n in dims]
    vals[1, hi[2], hi[1], hi[0]] = 200
    pool = _core.BrickPool.from_bricks(tuple(dims), np.array([[0, 0, 0], far], np.int32), vals, 0)
    return hyvol.Volume(None, pool=pool, name="two-voxels")


def test_two_voxels_1e5_apart_render_from_a_few_megabytes():
    vol = _two_voxels((100_001, 1, 1))
    tf = hyvol.tf.preset("sparse-simulation", value_range=(0.0, 255.0))
    for end in (0.5, 100_000.5):   # look along the box at each voxel in turn
        eye = (end - 4.0 if end < 1 else end + 4.0, 0.5, 0.5)
        cam = Camera.look_at(eye, (end, 0.5, 0.5), (0, 0, 1), 16, 16, fovy_deg=20)
        img, st, _ = hyvol.render(vol, tf, cam, backend="cpu")
        assert img[..., 3].max() > 0.1
        assert st["storage"] == "sparse" and st["resident_bytes"] + st["index_bytes"] < 100e6


def test_two_voxels_1e5_apart_on_every_axis_render_from_a_few_megabytes():
    """6251³ cells of 16³ do not fit: auto indexes the box with kd-deep, whose two 8³ leaves
    hold the voxels and whose bricks are the pool's neighbours only; the picture is naive's."""
    vol = _two_voxels((100_001, 100_001, 100_001))
    tf = hyvol.tf.preset("sparse-simulation", value_range=(0.0, 255.0))
    for end in (0.5, 100_000.5):   # each voxel from a corner's diagonal
        eye = (end - 4.0 if end < 1 else end + 4.0,) * 3
        cam = Camera.look_at(eye, (end,) * 3, (0, 0, 1), 12, 12, fovy_deg=20)
        img, st, ca = hyvol.render(vol, tf, cam, method="auto", backend="cpu", counters=True)
        assert st["method"] == "kd-deep" and st["leaves"] == 2
        assert img[..., 3].max() > 0.1
        assert st["storage"] == "sparse" and st["resident_bytes"] + st["index_bytes"] < 100e6
        ref, _, cn = hyvol.render(vol, tf, cam, method="naive", backend="cpu", counters=True)
        assert np.array_equal(img, ref) and np.array_equal(ca["nonempty"], cn["nonempty"])
        assert ca["samples"].sum() * 100 < cn["samples"].sum()


@pytest.mark.parametrize("method", ["grid", "hybrid-mm", "hybrid-pc"])
def test_cell_methods_on_a_box_of_6251_cubed_cells_are_refused_in_one_line(method):
    vol = _two_voxels((100_001, 100_001, 100_001))
    assert vol.nbytes < 100e6
    tf = hyvol.tf.preset("sparse-simulation", value_range=(0.0, 255.0))
    with pytest.raises(hyvol.HyvolError, match="6251x6251x6251 cells.*kd-deep") as e:
        hyvol.render(vol, tf, Camera.orbit(vol, width=8, height=8), method=method, backend="cpu")
    assert "\n" not in str(e.value)


def test_far_bricks_keep_only_the_records_near_their_voxels():
    vol = _two_voxels((100_001, 100_001, 100_001))
    tf = hyvol.tf.preset("sparse-simulation", value_range=(0.0, 255.0))
    bricks = _core.BrickSet(vol.pool, hyvol.index.classifier(vol, tf))
    assert bricks.bricks == 3126 ** 3 and bricks.records == 9 and bricks.table_bytes < 1e6
    assert bricks.total == 16 and list(bricks.bounds()) == [0] * 3 + [100_001] * 3
    assert list(bricks.tight([0, 0, 0, 50_000, 100_001, 100_001])) == [0, 0, 0, 2, 2, 2]
    assert bricks.count([99_000, 0, 0, 100_001, 100_001, 100_001]) == 8
    # A TF that shows the background would need every brick of the box: refused in one line.
    shown = hyvol.tf.from_points([[0, 0.1, 0.1, 0.1, 0.5], [255, 1, 1, 1, 1]], (0.0, 255.0))
    with pytest.raises(hyvol.HyvolError, match="bricks of 32\\^3 voxels.*background visible"):
        hyvol.build(vol, shown, "kd-deep")
