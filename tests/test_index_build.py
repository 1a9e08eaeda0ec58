"""The facade: what each method builds, update_tf = fresh build, bad input, the CLI."""
import json

import numpy as np
import pytest

import hyvol
from hyvol import index
from hyvol import tf as tfmod
from hyvol.errors import MethodError, TransferFunctionError, VolumeError
from hyvol.tf import TransferFunction, from_points
from hyvol.volume import Volume
from conftest import run_cli
from test_index_classify import STEP_TF, load
from test_index_oracle import blobs, brute_mask

FIELDS = ("leaves", "nodes", "cell_minmax", "range_tree", "cell_occupied", "cell_submask", "cell_box",
          "cell_blockmask", "cell_skip")
BUILT = {
    "naive": set(), "grid": {"cell_minmax", "range_tree"}, "kd-shallow": {"leaves", "nodes"},
    "kd-deep": {"leaves", "nodes"}, "hybrid-mm": {"leaves", "nodes", "cell_minmax", "range_tree"},
    "hybrid-pc": {"leaves", "nodes", "cell_occupied", "cell_submask", "cell_box", "cell_blockmask", "cell_skip"},
}
STATS = ("method", "build_ms", "leaves", "nodes", "height_tree", "index_bytes", "classify_ms", "svt_ms",
         "sweep_ms", "grid_ms", "range_tree_ms", "leaf_fraction", "empty_cell_fraction", "occupancy")


def same_index(a, b):
    for f in FIELDS:
        x, y = getattr(a, f), getattr(b, f)
        assert (x is None) == (y is None), f
        if x is not None:
            assert x.dtype == y.dtype and np.array_equal(x, y), f
    for k in ("leaves", "nodes", "height_tree", "index_bytes", "leaf_fraction", "empty_cell_fraction",
              "occupancy"):
        assert a.stats[k] == b.stats[k], k


@pytest.mark.parametrize("method", index.METHODS)
def test_each_method_builds_what_it_needs(method):
    data = blobs((40, 41, 42), seed=41)
    ix = hyvol.build(Volume(data), from_points(STEP_TF, (0, 255)), method)
    assert isinstance(ix, hyvol.Index) and ix.method == method
    for f in FIELDS:
        v = getattr(ix, f)
        built = v is not None and v.size > 0
        assert built == (f in BUILT[method]), f
    assert set(STATS) <= set(ix.stats)
    assert ix.stats["index_bytes"] == sum(getattr(ix, f).nbytes for f in BUILT[method])
    assert json.loads(json.dumps(ix.stats)) == ix.stats
    if ix.cell_minmax is not None:
        assert ix.cell_minmax.shape == (3, 3, 3, 2)
    if ix.cell_occupied is not None:
        assert ix.cell_occupied.shape == (3, 3, 3)


def test_update_tf_equals_fresh_build(data_dir):
    vol = load(data_dir, "bonsai")
    tf1 = tfmod.default_for(vol)
    tf2 = tfmod.preset("ct-bone", vol)
    recolour = TransferFunction(np.c_[tf1.rgba[:, :3][::-1], tf1.alpha * 0.5], tf1.range)  # same zeros
    for method in index.METHODS:
        ix = hyvol.build(vol, tf1, method)
        for tf in (tf2, recolour, tf1):
            ix.update_tf(tf)
            assert ix.tf is tf
            same_index(ix, hyvol.build(vol, tf, method))
        assert "update_ms" in ix.stats


@pytest.mark.parametrize("dtype", [np.float32, np.int16])
def test_update_tf_equals_fresh_build_on_other_types(dtype):
    data = blobs((45, 38, 70), dtype=dtype, seed=48, scale=900.0, offset=-300.0)
    vol = Volume(data)
    tf1 = from_points(STEP_TF, (-300.0, 600.0), n=1000)
    tf2 = from_points(STEP_TF, (-200.0, 500.0), n=64)
    for method in ("kd-deep", "hybrid-mm", "hybrid-pc"):
        ix = hyvol.build(vol, tf1, method)
        ix.update_tf(tf2)
        same_index(ix, hyvol.build(vol, tf2, method))


def test_update_tf_skips_the_volume_when_the_occupancy_cannot_change():
    data = blobs((64, 64, 64), seed=42)
    tf = from_points(STEP_TF, (0, 255))
    ix = hyvol.build(Volume(data), tf, "hybrid-pc")
    recolour = TransferFunction(np.c_[np.zeros((tf.n, 3)), tf.alpha * 0.25], tf.range)
    ix.update_tf(recolour)
    assert ix.stats["svt_ms"] == 0 and ix.stats["sweep_ms"] == 0
    same_index(ix, hyvol.build(Volume(data), recolour, "hybrid-pc"))


def test_all_empty_volume_and_tf_give_an_empty_index():
    zero_tf = TransferFunction(np.c_[np.ones((8, 3)), np.zeros(8)], (0, 1))
    cases = [(Volume(np.zeros((20, 30, 40), np.uint8)), from_points(STEP_TF, (0, 255))),
             (Volume(blobs((20, 30, 40), seed=43)), zero_tf)]
    for vol, tf in cases:
        for method in index.METHODS:
            ix = hyvol.build(vol, tf, method)
            assert ix.leaves.shape == (0, 6) and ix.nodes.shape == (0, 8)
            assert ix.sorted_leaves((1.0, -50.0, 3.0)).shape == (0, 6)
            empty = ix.cells_empty()
            if empty is not None:
                assert empty.all()
            if ix.stats["occupancy"] is not None:
                assert ix.stats["occupancy"] == 0 and ix.stats["height_tree"] == 0


def test_dense_tf_gives_one_leaf():
    vol = Volume(blobs((33, 47, 50), seed=44))
    dense = TransferFunction(np.c_[np.ones((4, 3)), np.full(4, 0.1)], (0, 255))
    for method in ("kd-shallow", "kd-deep", "hybrid-mm", "hybrid-pc"):
        ix = hyvol.build(vol, dense, method)
        assert ix.leaves.tolist() == [[0, 0, 0, 50, 47, 33]]
        assert ix.nodes.tolist() == [[0, 0, 0, 50, 47, 33, -1, -1]]
    assert not hyvol.build(vol, dense, "hybrid-mm").cells_empty().any()
    assert hyvol.build(vol, dense, "hybrid-pc").cell_occupied.all()


@pytest.mark.parametrize("method", index.METHODS)
def test_one_voxel_volume(method):
    tf = from_points(STEP_TF, (0, 255))
    ix = hyvol.build(Volume(np.full((1, 1, 1), 240, np.uint8)), tf, method)
    if method in ("kd-shallow", "kd-deep", "hybrid-mm", "hybrid-pc"):
        assert ix.leaves.tolist() == [[0, 0, 0, 1, 1, 1]]
        assert ix.sorted_leaves((5.0, 5.0, 5.0)).tolist() == [[0, 0, 0, 1, 1, 1]]
    if ix.cell_minmax is not None:
        assert ix.cell_minmax.tolist() == [[[[240.0, 240.0]]]]


def test_odd_dims_and_8192_entries():
    data = blobs((35, 17, 66), dtype=np.uint16, seed=45, scale=4000.0)
    tf = from_points(STEP_TF, (0.0, 4000.0), n=8192)
    mask = brute_mask(data, tf)
    for method in ("kd-deep", "hybrid-pc"):
        ix = hyvol.build(Volume(data), tf, method)
        paint = np.zeros(mask.shape, bool)
        for x0, y0, z0, x1, y1, z1 in ix.leaves:
            paint[z0:z1, y0:y1, x0:x1] = True
        assert mask.any() and not np.any(mask & ~paint)


def test_bad_method_names():
    vol, tf = Volume(np.zeros((4, 4, 4), np.uint8)), from_points(STEP_TF, (0, 255))
    with pytest.raises(MethodError, match="unknown method 'octree'"):
        hyvol.build(vol, tf, "octree")
    with pytest.raises(MethodError, match="unknown method ''"):
        hyvol.build(vol, tf, "")
    with pytest.raises(MethodError, match="'auto' names no index"):
        index.Index(vol, tf, "auto")
    with pytest.raises(TransferFunctionError):
        hyvol.build(vol, "ct-bone", "grid")
    with pytest.raises(VolumeError):
        hyvol.build([1, 2, 3], tf, "grid")


def test_index_holds_no_copy_of_the_volume():
    data = blobs((64, 64, 64), seed=46)
    vol = Volume(data)
    ix = hyvol.build(vol, from_points(STEP_TF, (0, 255)), "hybrid-mm")
    assert ix.volume is vol and ix.volume.data is data
    assert ix.stats["index_bytes"] < 0.02 * data.nbytes


# ----- CLI ------------------------------------------------------------------------------------
@pytest.fixture()
def raw_volume(tmp_path):
    data = blobs((30, 40, 50), seed=47)
    path = tmp_path / "blobs_50x40x30_uint8.raw"
    data.tofile(path)
    tfp = tmp_path / "tf.json"
    from_points(STEP_TF, (0, 255)).save(tfp)
    return path, tfp, data


def test_cli_build_writes_stats_and_sorted_leaves(raw_volume, tmp_path):
    path, tfp, data = raw_volume
    before = path.read_bytes()
    stats, leaves = tmp_path / "s.json", tmp_path / "l.json"
    rc, out, err = run_cli("build", path, "--tf", tfp, "--method", "kd-deep", "--stats", stats,
                           "--leaves", leaves, "--eye", "25,-100,15")
    assert rc == 0, err
    assert "leaves" in out and err == ""
    s = json.loads(stats.read_text())
    got = json.loads(leaves.read_text())
    ix = hyvol.build(Volume(data), from_points(STEP_TF, (0, 255)), "kd-deep")
    assert s["leaves"] == len(ix.leaves) == len(got) and s["method"] == "kd-deep"
    assert got == ix.sorted_leaves((25.0, -100.0, 15.0)).tolist()
    assert path.read_bytes() == before
    rc, out, err = run_cli("build", path, "--tf", tfp, "--method", "hybrid-pc", "--leaves", leaves)
    assert rc == 0, err
    assert json.loads(leaves.read_text()) == hyvol.build(Volume(data), from_points(STEP_TF, (0, 255)),
                                                         "hybrid-pc").sorted_leaves(
        index.default_eye(Volume(data))).tolist()


@pytest.mark.parametrize("args,words", [
    (["--method", "octree"], "unknown method 'octree'"),
    (["--method", "kd_deep"], "unknown method 'kd_deep'"),
    (["--method", "kd-deep", "--eye", "1,2"], "--eye"),
])
def test_cli_bad_input_is_one_line(raw_volume, args, words):
    path, tfp, _ = raw_volume
    rc, out, err = run_cli("build", path, "--tf", tfp, *args)
    assert rc == 2
    assert words in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
