"""A float volume whose every value is a half (smoke.vdb) goes to the card as float16, dense or
as a pool. The software filter reads the same floats, so its images and counters are the
float32 copy's bit for bit; the texture unit filters half texels in its own way, so `hw`
images move within the filter's 2/255. The pool gives the dense images (bit for bit with
`sw`, within 1e-5 and the same non-empty samples with `hw`) and every method stays equal to
naive, with spike TFs and cameras outside, inside and grazing."""
import numpy as np
import pytest

import hyvol
from hyvol import io
from hyvol.rendering import cuda_backend
from test_render_exact import _cam, spike_tf
from test_render_sparse import CAMERAS, METHODS

SKIPPING = METHODS[1:]


def _cams(vol, res):
    return {kind: _cam(vol, kind, res) for kind in CAMERAS}


def _tf(vol, kind):
    return spike_tf(vol) if kind == "spike" else hyvol.tf.default_for(vol)


@pytest.fixture(scope="module")
def smoke(data_dir):
    for name in ("smoke.npy", "smoke.vdb"):
        if (data_dir / name).is_file():
            try:
                return hyvol.load(data_dir / name)
            except hyvol.HyvolError:
                pass
    pytest.skip("no readable smoke volume here")


def _frames(vol, tf, cams, filt, halves, monkeypatch, method="naive"):
    monkeypatch.setattr(cuda_backend, "HALVES", halves)
    r = hyvol.Renderer(vol, tf, method, backend="cuda", filter=filt)
    return [r.render(c, counters=True) for c in cams], r


def _same(a, b, filt, where):
    (ia, sa, ca), (ib, sb, cb) = a, b
    if filt == "sw":
        assert np.array_equal(ia, ib), where
        for k in ("samples", "steps", "nonempty"):
            assert np.array_equal(ca[k], cb[k]), (where, k)
    else:
        assert np.abs(ia - ib).max() <= 1e-5, where
        assert np.array_equal(ca["nonempty"], cb["nonempty"]), where


@pytest.mark.parametrize("tile", [0, 2])
@pytest.mark.parametrize("filt", ["sw", "hw"])
def test_halves_on_the_card_take_half_the_bytes_and_keep_the_images(smoke, filt, tile, monkeypatch):
    from hyvol import _core
    tf = hyvol.tf.default_for(smoke)
    cams = list(_cams(smoke, 64).values())
    monkeypatch.setattr(cuda_backend, "ATLAS_TILE", tile)
    sp = io.sparse(smoke)
    half, _ = _frames(smoke, tf, cams, filt, True, monkeypatch)
    full, _ = _frames(smoke, tf, cams, filt, False, monkeypatch)
    pool_half, _ = _frames(sp, tf, cams, filt, True, monkeypatch)
    pool_full, _ = _frames(sp, tf, cams, filt, False, monkeypatch)
    assert half[0][1]["voxel_dtype"] == pool_half[0][1]["voxel_dtype"] == "float16"
    assert full[0][1]["voxel_dtype"] == pool_full[0][1]["voxel_dtype"] == "float32"
    assert half[0][1]["resident_bytes"] == smoke.data.size * 2 and full[0][1]["resident_bytes"] == smoke.data.size * 4
    atlas = _core.pool_atlas(sp.pool, cuda_backend.ATLAS_TILE)
    tables = atlas["top"].nbytes + atlas["sub"].nbytes
    assert pool_half[0][1]["pool_layout"] == pool_full[0][1]["pool_layout"] == "atlas"
    assert pool_full[0][1]["resident_bytes"] == atlas["voxels"].nbytes + tables
    assert pool_half[0][1]["resident_bytes"] == atlas["voxels"].nbytes // 2 + tables
    assert half[0][0][..., 3].max() > 0.05
    for i in range(len(cams)):
        if filt == "sw":
            _same(half[i], full[i], filt, f"camera {i}: halves against floats")
        else:
            assert np.abs(half[i][0] - full[i][0]).max() <= 2 / 255, f"camera {i}: halves against floats"
        _same(pool_half[i], half[i], filt, f"camera {i}: pool against dense, halves")


@pytest.mark.parametrize("filt", ["sw", "hw"])
def test_the_compact_pool_of_halves_gives_the_dense_images(smoke, filt, monkeypatch):
    monkeypatch.setattr(cuda_backend, "SW_LAYOUT", "compact")
    tf = hyvol.tf.default_for(smoke)
    cams = list(_cams(smoke, 48).values())
    pool, _ = _frames(io.sparse(smoke), tf, cams, filt, True, monkeypatch)
    dense, _ = _frames(smoke, tf, cams, filt, True, monkeypatch)
    assert pool[0][1]["voxel_dtype"] == "float16"
    assert pool[0][1]["pool_layout"] == ("compact" if filt == "sw" else "atlas")   # hw reads only the atlas
    for i, (a, b) in enumerate(zip(pool, dense)):
        _same(a, b, filt, f"camera {i}")


@pytest.mark.parametrize("filt", ["sw", "hw"])
@pytest.mark.parametrize("tf_kind", ["default", "spike"])
def test_every_method_equals_naive_on_halves(smoke, filt, tf_kind, monkeypatch):
    monkeypatch.setattr(cuda_backend, "HALVES", True)
    tf = _tf(smoke, tf_kind)
    for cam_kind, cam in _cams(smoke, 64).items():
        for step in (0.5, 1.0):
            naive, st, nc = hyvol.render(smoke, tf, cam, method="naive", backend="cuda", filter=filt, step=step,
                                         counters=True)
            assert st["voxel_dtype"] == "float16"
            for method in SKIPPING:
                img, _, c = hyvol.render(smoke, tf, cam, method=method, backend="cuda", filter=filt, step=step,
                                         counters=True)
                where = f"{method} {cam_kind} step {step}"
                assert np.abs(img - naive).max() <= 1e-5, where
                assert np.array_equal(c["nonempty"], nc["nonempty"]), where


def test_a_float_volume_that_is_not_halves_stays_float32(smoke, monkeypatch):
    monkeypatch.setattr(cuda_backend, "HALVES", True)
    data = smoke.data.copy()
    data.flat[np.flatnonzero(data)[0]] = 0.1   # one value no half holds
    vol = hyvol.Volume(data, spacing=smoke.spacing)
    cam = _cams(smoke, 32)["persp"]
    _, st, _ = hyvol.render(vol, hyvol.tf.default_for(vol), cam, backend="cuda", filter="hw")
    assert st["voxel_dtype"] == "float32" and st["resident_bytes"] == data.nbytes


def test_hw_on_halves_stays_near_sw(smoke, monkeypatch):
    # as test_render_cuda.test_hw_filter_stays_near_sw, without early termination
    tf = hyvol.tf.default_for(smoke)
    cam = hyvol.Camera.orbit(smoke, width=128, height=128)
    err = {}
    for halves in (False, True):
        monkeypatch.setattr(cuda_backend, "HALVES", halves)
        sw, _, _ = hyvol.render(smoke, tf, cam, method="hybrid-pc", backend="cuda", filter="sw", ert=1.0)
        hw, st, _ = hyvol.render(smoke, tf, cam, method="hybrid-pc", backend="cuda", filter="hw", ert=1.0)
        assert sw[..., 3].max() > 0.1 and st["voxel_dtype"] == ("float16" if halves else "float32")
        err[halves] = float(np.abs(hw - sw).max())
    print(f"smoke: max |hw - sw| = {255 * err[False]:.2f}/255 from floats, {255 * err[True]:.2f}/255 from halves")
    assert err[True] <= 2 / 255
