"""The CUDA engine renders a brick pool as it renders the dense volume: with the software
filter bit for bit (image and counters), with the hardware filter through the texture atlas
within 1e-5 and with the same non-empty samples, for every method, on the repository's
volumes and generated scenes whose bricks touch in every direction, with cameras outside,
inside and grazing, spike TFs and a TF opaque at the background. The scenes and TFs are the
CPU pool test's (tests/test_render_sparse.py)."""
import importlib.util

import numpy as np
import pytest

import hyvol
from hyvol import _core, io, limits
from hyvol.rendering import cuda_backend
from test_render_exact import _cam
from test_render_sparse import CAMERAS, METHODS, SCENES, SPACING, _blobs, _checker, _f64, _faces, _tfs


@pytest.fixture(scope="module")
def pools(data_dir):
    made = {}

    def get(name):
        if name not in made:
            if name in ("bonsai", "aneurism"):
                vol, bg = hyvol.load(data_dir / f"{name}_256x256x256_uint8.raw"), 0
            elif name == "nbody":
                vol, bg = hyvol.generate.nbody(128), 0
            else:
                data, bg = {"checker": _checker, "faces": _faces, "blobs": _blobs, "f64": _f64}[name]()
                vol = hyvol.Volume(data, spacing=SPACING.get(name, (1.0, 1.0, 1.0)), name=name)
            made[name] = (vol, io.sparse(vol, bg), bg)
        return made[name]
    return get


def _pair(vol, sp, tf, method, filt):
    dense = hyvol.Renderer(vol, tf, method, backend="cuda", filter=filt)
    sparse = hyvol.Renderer(sp, tf, method, backend="cuda", filter=filt)
    # hybrid-pc leaves empty cubes of cells in one step here (whatever the card's default), so
    # every pool sampler meets the jump's walls; the cell-by-cell walk is the code path before it
    dense.cell_skip = sparse.cell_skip = True
    return dense, sparse


@pytest.fixture(params=["atlas", "atlas-tiles2", "compact"])
def layout(request, monkeypatch):
    """The sw filter's pool read from the atlas texel by texel, or from the compact payload; the
    atlas in the tiles it picks (mostly single bricks on these scenes) or in tiles of 2^3 bricks."""
    monkeypatch.setattr(cuda_backend, "SW_LAYOUT", "compact" if request.param == "compact" else "auto")
    monkeypatch.setattr(cuda_backend, "ATLAS_TILE", 2 if request.param == "atlas-tiles2" else 0)
    return request.param.split("-")[0]


@pytest.mark.parametrize("filt", ["sw", "hw"])
@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("scene", list(SCENES))
def test_a_pool_on_the_card_renders_the_dense_image(pools, scene, method, filt, layout):
    if filt == "hw" and layout == "compact":
        pytest.skip("the hw filter reads only the atlas")
    vol, sp, bg = pools(scene)
    res = SCENES[scene]
    tfs = _tfs(vol, bg)
    dense, sparse = _pair(vol, sp, tfs["default"], method, filt)
    naive = hyvol.Renderer(vol, tfs["default"], "naive", backend="cuda", filter=filt)
    bad, lit = [], 0
    for tname, tf in tfs.items():
        for r in (dense, sparse, naive):
            r.set_tf(tf)
        for kind in CAMERAS:
            cam = _cam(vol, kind, res)
            for step in (0.5, 1.0):
                a, sa, ca = dense.render(cam, step=step, counters=True)
                b, sb, cb = sparse.render(cam, step=step, counters=True)
                n, _, cn = naive.render(cam, step=step, counters=True)
                assert sb["storage"] == "sparse" and sb["backend"] == "cuda" and sb["pool_layout"] == layout
                lit += int(a[..., 3].max() > 0)
                where = f"{tname}/{kind}/step {step}"
                if filt == "sw":
                    if not np.array_equal(a, b):
                        bad.append(f"{where}: image, max |diff| {np.abs(a - b).max():.3g}")
                    for k in ("samples", "steps", "nonempty"):
                        if not np.array_equal(ca[k], cb[k]):
                            bad.append(f"{where}: {k} differ at {int((ca[k] != cb[k]).sum())} pixels")
                else:
                    err = np.abs(a - b).max()
                    if err > 1e-5:
                        bad.append(f"{where}: max |pool - dense| {err:.3g}")
                    if not np.array_equal(ca["nonempty"], cb["nonempty"]):
                        bad.append(f"{where}: non-empty samples differ at {int((ca['nonempty'] != cb['nonempty']).sum())} pixels")
                err = np.abs(b - n).max()
                if err > 1e-5:
                    bad.append(f"{where}: max |pool {method} - dense naive| {err:.3g}")
    assert not bad, "\n".join(bad)
    assert lit >= len(CAMERAS)


@pytest.mark.parametrize("filt", ["sw", "hw"])
def test_the_card_holds_the_bricks_not_the_box(pools, filt, layout):
    if filt == "hw" and layout == "compact":
        pytest.skip("the hw filter reads only the atlas")
    vol, sp, _ = pools("nbody")
    tf = hyvol.tf.default_for(vol)
    cam = _cam(vol, "persp", 32)
    _, sd, _ = hyvol.render(vol, tf, cam, backend="cuda", filter=filt)
    _, ss, _ = hyvol.render(sp, tf, cam, backend="cuda", filter=filt)
    assert sd["resident_bytes"] == vol.data.nbytes and sd["pool_layout"] is None
    # nbody 128^3 stores a small share of its bricks; the atlas adds aprons and halo slots
    assert ss["resident_bytes"] < 0.6 * sd["resident_bytes"] and ss["pool_layout"] == layout
    atlas = _core.pool_atlas(sp.pool, cuda_backend.ATLAS_TILE)
    rec = _core.pool_records(sp.pool)
    compact = sp.pool.payload.nbytes + sum(rec[k].nbytes for k in ("top", "sub", "mask", "base"))
    # the atlas: its texels and table; compact: the payload as stored, and per brick a sample
    # can start in, its record and table entry
    held = sum(atlas[k].nbytes for k in ("voxels", "top", "sub")) if layout == "atlas" else compact
    assert ss["resident_bytes"] == held
    assert rec["stored"] == len(sp.pool.coords) and rec["halo"] > 0
    assert compact < sum(atlas[k].nbytes for k in ("voxels", "top", "sub"))   # what the fallback saves


def test_a_budget_too_small_for_the_atlas_sends_the_pool_compact(pools):
    vol, sp, _ = pools("nbody")
    tf = hyvol.tf.default_for(vol)
    cam = _cam(vol, "persp", 32)
    a, _, _ = hyvol.render(vol, tf, cam, backend="cuda", filter="sw")
    atlas = _core.pool_atlas(sp.pool, cuda_backend.ATLAS_TILE)
    with limits.overridden(max_device_bytes=sum(atlas[k].nbytes for k in ("voxels", "top", "sub")) - 1):
        b, st, _ = hyvol.render(sp, tf, cam, backend="cuda", filter="sw")
    assert st["pool_layout"] == "compact" and st["backend"] == "cuda"
    assert np.array_equal(a, b)


def test_switching_filters_and_spacing_keeps_a_pool_exact(pools):
    vol, sp, _ = pools("blobs")
    tf = hyvol.tf.default_for(vol)
    cam = _cam(vol, "persp", 32)
    r = hyvol.Renderer(sp, tf, "hybrid-pc", backend="cuda", filter="sw")
    r.render(cam)
    r.filter = "hw"
    a, _, _ = r.render(cam)
    b, _, _ = hyvol.render(vol, tf, cam, backend="cuda", filter="hw")
    assert np.abs(a - b).max() <= 1e-5
    r.set_spacing((2.0, 1.0, 1.0))
    c, _, _ = r.render(cam)
    d, _, _ = hyvol.render(hyvol.Volume(vol.data, spacing=(2.0, 1.0, 1.0)), tf, cam, backend="cuda", filter="hw")
    assert np.abs(c - d).max() <= 1e-5 and not np.array_equal(a, c)


def test_a_pool_of_no_bricks_reads_the_background_on_the_card():
    data = np.full((20, 20, 20), 7, np.uint8)
    sp = io.sparse(hyvol.Volume(data), 7)
    assert sp.pool.brick_count == 0
    tf = hyvol.TransferFunction(np.tile([1.0, 0.5, 0.2, 0.1], (16, 1)), (0.0, 15.0))
    cam = _cam(sp, "persp", 24)
    for filt in ("sw", "hw"):
        a, _, _ = hyvol.render(sp, tf, cam, method="naive", backend="cuda", filter=filt)
        b, _, _ = hyvol.render(hyvol.Volume(data), tf, cam, method="naive", backend="cuda", filter=filt)
        assert a[..., 3].max() > 0.1 and np.abs(a - b).max() <= 1e-5


@pytest.mark.parametrize("filt", ["sw", "hw"])
def test_two_voxels_1e5_apart_on_every_axis_render_on_the_card(filt):
    """The pool's two bricks (and the atlas's halo slots), the table's two blocks and kd-deep's
    two leaves on the card: the CPU's naive picture, in well under 100 MB."""
    from test_render_sparse import _two_voxels
    vol = _two_voxels((100_001, 100_001, 100_001))
    tf = hyvol.tf.preset("sparse-simulation", value_range=(0.0, 255.0))
    for end in (0.5, 100_000.5):
        eye = (end - 4.0 if end < 1 else end + 4.0,) * 3
        cam = hyvol.Camera.look_at(eye, (end,) * 3, (0, 0, 1), 24, 24, fovy_deg=20)
        img, st, ca = hyvol.render(vol, tf, cam, method="auto", backend="cuda", filter=filt, counters=True)
        assert st["method"] == "kd-deep" and st["resident_bytes"] + st["index_bytes"] < 100e6
        ref, _, cn = hyvol.render(vol, tf, cam, method="naive", backend="cuda", filter=filt, counters=True)
        assert img[..., 3].max() > 0.1 and np.array_equal(img, ref)
        assert np.array_equal(ca["nonempty"], cn["nonempty"])
        if filt == "sw" and importlib.util.find_spec("warp"):   # a card's host may lack Warp
            cpu, _, _ = hyvol.render(vol, tf, cam, method="naive", backend="cpu")
            assert np.abs(img - cpu).max() <= 1e-5
