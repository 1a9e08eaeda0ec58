"""A float volume whose every value is a half (smoke.vdb) goes to the card as float16, dense or
as a pool, and renders the images of its float32 copy: bit for bit with the software filter,
within 1e-5 and with the same non-empty samples with the hardware one; every method stays
equal to naive on it, with spike TFs and cameras outside and inside."""
import numpy as np
import pytest

import hyvol
from hyvol import io
from hyvol.rendering import cuda_backend
from test_render_cuda import SKIPPING, _cams, _tf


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


@pytest.mark.parametrize("filt", ["sw", "hw"])
@pytest.mark.parametrize("storage", ["dense", "sparse"])
def test_halves_on_the_card_give_the_float_images_in_half_the_bytes(smoke, filt, storage, monkeypatch):
    vol = smoke if storage == "dense" else io.sparse(smoke)
    tf = hyvol.tf.default_for(smoke)
    cams = list(_cams(smoke, 64).values())
    half, _ = _frames(vol, tf, cams, filt, True, monkeypatch)
    full, _ = _frames(vol, tf, cams, filt, False, monkeypatch)
    sh, sf = half[0][1], full[0][1]
    assert sh["voxel_dtype"] == "float16" and sf["voxel_dtype"] == "float32"
    assert half[0][0][..., 3].max() > 0.05
    if storage == "dense":
        assert sh["resident_bytes"] == smoke.data.size * 2 and sf["resident_bytes"] == smoke.data.size * 4
    else:
        from hyvol import _core
        atlas = _core.pool_atlas(vol.pool, cuda_backend.ATLAS_GROUP)
        tables = atlas["top"].nbytes + atlas["sub"].nbytes
        assert sh["pool_layout"] == sf["pool_layout"] == "atlas"
        assert sf["resident_bytes"] == atlas["voxels"].nbytes + tables
        assert sh["resident_bytes"] == atlas["voxels"].nbytes // 2 + tables
    for i, (a, b) in enumerate(zip(half, full)):
        _same(a, b, filt, f"camera {i}")


@pytest.mark.parametrize("filt", ["sw", "hw"])
def test_the_compact_pool_of_halves_gives_the_float_images(smoke, filt, monkeypatch):
    monkeypatch.setattr(cuda_backend, "SW_LAYOUT", "compact")
    vol = io.sparse(smoke)
    tf = hyvol.tf.default_for(smoke)
    cams = list(_cams(smoke, 48).values())
    half, _ = _frames(vol, tf, cams, filt, True, monkeypatch)
    full, _ = _frames(vol, tf, cams, filt, False, monkeypatch)
    assert half[0][1]["voxel_dtype"] == "float16"
    for i, (a, b) in enumerate(zip(half, full)):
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
