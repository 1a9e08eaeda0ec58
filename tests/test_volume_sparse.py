"""Volumes held as their non-background 8³ bricks (Volume.pool, storage="sparse")."""
import numpy as np
import pytest

import hyvol
from hyvol import io, limits
from hyvol.errors import BudgetError, VolumeError

from conftest import one_line, run_cli

METHODS = ("grid", "kd-shallow", "kd-deep", "hybrid-mm", "hybrid-pc")


def _spike(vol):
    lo, hi = vol.value_range
    rgba = np.zeros((256, 4), np.float32)
    rgba[171, :] = (1.0, 0.8, 0.2, 0.9)
    return hyvol.TransferFunction(rgba, (lo, hi if hi > lo else lo + 1.0))


@pytest.fixture(scope="module")
def volumes(data_dir):
    vols = {"bonsai": hyvol.load(data_dir / "bonsai_256x256x256_uint8.raw"),
            "aneurism": hyvol.load(data_dir / "aneurism_256x256x256_uint8.raw"),
            "nbody": hyvol.generate.nbody(128, seed=2)}
    odd = np.zeros((37, 29, 45), np.float32)      # no side a multiple of 8, data on every face
    odd[0], odd[-1], odd[:, 0], odd[:, -1], odd[:, :, 0], odd[:, :, -1] = 1.0, 2.0, 3.0, 4.0, 5.0, 6.0
    odd[18, 14, 22] = 9.0
    vols["faces"] = hyvol.Volume(odd, name="faces")
    return vols


def test_a_sparse_volume_holds_the_same_voxels_in_fewer_bytes(volumes):
    for name, vol in volumes.items():
        s = io.sparse(vol)
        assert s.storage == "sparse" and s.data is None and s.dims == vol.dims and s.dtype == vol.dtype
        assert s.value_range == vol.value_range
        assert np.array_equal(s.dense().data, vol.data)
        assert np.array_equal(s.sample(1 << 14), vol.sample(1 << 14))
    nb = io.sparse(volumes["nbody"])
    assert nb.nbytes < 0.15 * volumes["nbody"].nbytes


@pytest.mark.parametrize("tf_kind", ["default", "spike"])
def test_the_index_of_a_sparse_volume_is_the_dense_ones(volumes, tf_kind):
    for name, vol in volumes.items():
        s = io.sparse(vol)
        tf = hyvol.tf.default_for(vol) if tf_kind == "default" else _spike(vol)
        assert hyvol.tf.default_for(s).fingerprint() == hyvol.tf.default_for(vol).fingerprint()
        for m in METHODS:
            a, b = hyvol.build(vol, tf, m), hyvol.build(s, tf, m)
            assert np.array_equal(np.asarray(a.leaves), np.asarray(b.leaves)), (name, m)
            assert np.array_equal(np.asarray(a.nodes), np.asarray(b.nodes)), (name, m)
            assert np.array_equal(a.cells_empty(), b.cells_empty()), (name, m)
            assert a.stats["occupancy"] == b.stats["occupancy"], (name, m)


def test_a_vdb_loads_sparse_brick_by_brick(data_dir):
    from conftest import openvdb_or_skip
    openvdb_or_skip()
    dense = hyvol.load(data_dir / "smoke.vdb")
    s = hyvol.load(data_dir / "smoke.vdb", storage="sparse")
    assert s.storage == "sparse" and s.origin == dense.origin and s.spacing == dense.spacing
    assert np.array_equal(s.dense().data, dense.data)
    active = np.count_nonzero(dense.data)
    assert s.nbytes < 0.6 * dense.nbytes and s.nbytes < 1.55 * 4 * active
    assert hyvol.load(data_dir / "smoke.vdb").storage == "dense"        # auto: dense where it fits


def test_a_vdb_past_the_budget_loads_sparse_and_renders_with_kd_deep(tmp_path, ov):
    g = ov.FloatGrid()
    g.name = "density"
    g.getAccessor().setValueOn((0, 0, 0), 1.0)
    g.getAccessor().setValueOn((100000, 100000, 100000), 2.0)
    ov.write(str(tmp_path / "apart.vdb"), grids=[g])
    with limits.overridden(max_host_bytes=256 << 20):
        vol = hyvol.load(tmp_path / "apart.vdb")          # auto: the dense box is far past the budget
        assert vol.storage == "sparse" and vol.dims == (100001,) * 3 and vol.nbytes < 100 << 20
        tf = hyvol.tf.default_for(vol)
        with pytest.raises(BudgetError, match="the hybrid-pc index of apart:density spans 6251x6251x6251 cells.*"
                                              "kd-deep indexes it"):
            hyvol.build(vol, tf, "hybrid-pc")
        cam = hyvol.Camera.look_at((100_004.0,) * 3, (100_000.5,) * 3, (0, 0, 1), 8, 8, fovy_deg=20)
        img, st, _ = hyvol.render(vol, tf, cam, method="auto", backend="cpu")
        assert st["method"] == "kd-deep" and img[..., 3].max() > 0.1
    rc, out, err = run_cli("info", tmp_path / "apart.vdb", "--max-memory", "256M")
    assert rc == 0 and "storage     sparse" in out, err
    cam.save(tmp_path / "cam.json")
    rc, out, err = run_cli("render", tmp_path / "apart.vdb", "--max-memory", "256M", "--camera", tmp_path / "cam.json",
                           "--backend", "cpu", "--out", tmp_path / "apart.npy")
    assert rc != 0 and "kd-deep" in err and len(err.strip().splitlines()) == 1
    rc, out, err = run_cli("render", tmp_path / "apart.vdb", "--max-memory", "256M", "--camera", tmp_path / "cam.json",
                           "--backend", "cpu", "--method", "auto", "--out", tmp_path / "apart.npy")
    assert rc == 0, err
    assert np.abs(np.load(tmp_path / "apart.npy") - img).max() <= 1e-6


def test_storage_is_a_load_and_cli_option(data_dir, tmp_path):
    raw = data_dir / "bonsai_256x256x256_uint8.raw"
    assert hyvol.load(raw, storage="sparse").storage == "sparse" and hyvol.load(raw).storage == "dense"
    with pytest.raises(VolumeError, match="unknown storage 'packed'"):
        hyvol.load(raw, storage="packed")
    rc, out, err = run_cli("info", raw, "--storage", "sparse")
    assert rc == 0 and "storage     sparse" in out, err
    rc, _, err = run_cli("info", raw, "--storage", "packed")
    assert rc == 2 and "invalid choice" in err
