"""method="auto": the cost model's inputs against independent counts, its picks on scenes
whose answer is known, hyvol.build / hyvol.render wiring, and bad input."""
import numpy as np
import pytest

import hyvol
from hyvol import auto, generate
from hyvol import tf as T
from hyvol.camera import Camera
from hyvol.errors import MethodError
from hyvol.index import METHODS


@pytest.fixture(scope="module")
def bonsai64(data_dir):
    vol = hyvol.load(data_dir / "bonsai_256x256x256_uint8.raw")
    return hyvol.Volume(np.ascontiguousarray(vol.data[96:160, 96:160, 96:160]), name="bonsai-crop")


@pytest.fixture(scope="module")
def nbody():
    return generate.nbody(128)


def _dense(tf):
    rgba = tf.rgba.astype(np.float64).copy()
    rgba[:, 3] = np.maximum(rgba[:, 3], 0.05)
    return T.TransferFunction(rgba, tf.range, name="dense")


def test_features_match_the_index(nbody):
    tf = T.default_for(nbody)
    probe = hyvol.build(nbody, tf, "hybrid-pc")
    f = auto.features(probe)
    # Occupancy and the occupied-cell fraction, recomputed from the index's own arrays.
    assert f["occupancy"] == pytest.approx(probe.stats["occupancy"])
    assert f["cell_fraction"] == pytest.approx(float(probe.cell_occupied.mean()))
    boxes = probe.leaves.astype(np.int64)
    inside = np.prod(boxes[:, 3:] - boxes[:, :3], axis=1).sum() / nbody.data.size
    assert f["leaf_fraction"] == pytest.approx(inside)
    assert 0 < f["occupancy"] <= f["cell_fraction"] <= 1


def test_frame_samples_match_naive_counters(bonsai64):
    tf = T.default_for(bonsai64)
    cam = Camera.orbit(bonsai64, width=64, height=64)
    _, st, _ = hyvol.render(bonsai64, tf, cam, "naive", backend="cpu", ert=1.0, counters=True)
    # The model counts on every 8th pixel; naive's counter takes every lattice sample.
    assert auto.frame_samples(bonsai64, cam) == pytest.approx(st["samples"], rel=0.15)


def test_nothing_to_skip_picks_naive(bonsai64):
    tf = _dense(T.default_for(bonsai64))
    for backend in ("cpu", "cuda"):
        for edits in (0.0, 1.0):
            assert auto.choose(bonsai64, tf, edits_per_frame=edits, backend=backend) == "naive"


def test_sparse_scene_skips_and_edits_favour_cheap_updates(nbody):
    tf = T.default_for(nbody)
    static = auto.choose(nbody, tf, edits_per_frame=0.0, backend="cuda")
    edited = auto.choose(nbody, tf, edits_per_frame=1.0, backend="cuda")
    assert static != "naive"
    # On the GPU a frame costs far less than re-classifying 2M voxels on the CPU: a TF edited
    # every frame must go to a structure whose update is the range tree alone (or none).
    assert edited in ("grid", "naive")
    f = auto.features(hyvol.build(nbody, tf, "hybrid-pc"))
    c0 = auto.costs(f, 1e8, 0.0, "cuda")
    c1 = auto.costs(f, 1e8, 1.0, "cuda")
    assert all(c1[m] >= c0[m] for m in c0)
    # The min-max grid's TF update is the range tree alone: far below a re-classification
    # (the fitted ratio is 1/22 on the 2-core host, bench/results/cpu-2c/auto_fit_cpu-2c.json).
    assert c1["grid"] - c0["grid"] < 0.05 * (c1["hybrid-pc"] - c0["hybrid-pc"])


def test_edited_workloads_pay_the_probes_own_update(nbody):
    tf = T.default_for(nbody)
    probe = hyvol.build(nbody, tf, "hybrid-pc")
    before = {k: np.array(getattr(probe, k)) for k in ("leaves", "nodes", "cell_occupied")}
    ms = auto.probe_update_ms(probe)
    assert ms > 0
    # the forced update re-derives the occupancy and lands where the build did
    for k, v in before.items():
        assert np.array_equal(getattr(probe, k), v), k
    f, samples = auto.features(probe), auto.frame_samples(nbody)
    static = auto.costs(f, samples, 0.0, "cpu", ms)
    edited = auto.costs(f, samples, 1.0, "cpu", ms)
    u = auto.PARAMS["cpu"]["update_ns_per_voxel_thread"]
    for m in METHODS:
        assert edited[m] - static[m] == pytest.approx(ms * u[m] / u["hybrid-pc"]), m
    assert edited["naive"] == static["naive"]


def test_pick_prefers_the_simpler_on_a_near_tie():
    cost = {m: 10.0 for m in auto.ORDER}
    cost["kd-deep"] = 10.0 * (1 - auto.SIMPLER_WITHIN / 2)
    assert auto.pick(cost) == "naive"
    cost["kd-deep"] = 5.0
    assert auto.pick(cost) == "kd-deep"


def test_build_auto_is_the_chosen_methods_index(nbody):
    tf = T.default_for(nbody)
    method = auto.choose(nbody, tf)
    ix = hyvol.build(nbody, tf, "auto")
    assert ix.method == method and ix.method in METHODS
    fresh = hyvol.build(nbody, tf, method)
    np.testing.assert_array_equal(ix.leaves, fresh.leaves)
    np.testing.assert_array_equal(ix.nodes, fresh.nodes)


def test_render_auto_equals_naive(bonsai64):
    tf = T.default_for(bonsai64)
    cam = Camera.orbit(bonsai64, width=48, height=48)
    a, st, _ = hyvol.render(bonsai64, tf, cam, "auto", backend="cpu")
    b, _, _ = hyvol.render(bonsai64, tf, cam, "naive", backend="cpu")
    assert st["method"] in METHODS
    assert np.max(np.abs(a - b)) <= 1e-5


@pytest.mark.parametrize("kw, word", [({"edits_per_frame": -1}, "edits_per_frame"),
                                      ({"edits_per_frame": float("nan")}, "edits_per_frame"),
                                      ({"edits_per_frame": "often"}, "edits_per_frame"),
                                      ({"backend": "metal"}, "backend")])
def test_bad_workload_hints(nbody, kw, word):
    with pytest.raises(MethodError, match=word):
        auto.choose(nbody, T.default_for(nbody), **kw)


def test_whole_cells_clipped_to_their_boxes_are_the_default_walk_and_sub_cells_a_choice(bonsai64):
    # Both backends march whole cells clipped to the tight box of their non-empty voxel cells
    # by default; the sub-cell walk is a choice. Either way the same image and non-empty
    # samples, and neither takes more samples than marching the shallow leaves whole (the
    # model's whole-cell fraction bounds both; its box fraction is the boxes' volume).
    from hyvol.index import cell_box_volumes
    from hyvol.rendering.frame import walks_sub_cells
    assert not walks_sub_cells("cpu") and not walks_sub_cells("cuda")
    nbody = generate.nbody(512)
    tf = T.default_for(nbody)
    sparse = hyvol.build(nbody, tf, "hybrid-pc")
    r = hyvol.Renderer(sparse, tf, "hybrid-pc", backend="cpu")
    assert not r._sub_cells()
    cam = hyvol.Camera.orbit(nbody, width=48, height=48)
    img2, _, box = r.render(cam, counters=True)
    r.sub_cells = True
    assert r._sub_cells()
    img, _, sub = r.render(cam, counters=True)
    assert np.abs(img - img2).max() <= 1e-5 and np.array_equal(sub["nonempty"], box["nonempty"])
    shallow = hyvol.render(nbody, tf, cam, method="kd-shallow", backend="cpu", counters=True)[2]
    assert np.all(sub["samples"] <= shallow["samples"]) and np.all(box["samples"] <= shallow["samples"])
    assert img[..., 3].max() > 0.01
    f = auto.features(sparse)
    walk, boxes, whole = (auto.remaining_fraction("hybrid-pc", f, w) for w in ("sub_cells", "boxes", "cells"))
    assert walk < whole == min(f["cell_fraction"], f["leaf_fraction"]) and boxes < whole
    assert f["box_fraction"] == cell_box_volumes(sparse.cell_box).sum() / (16 ** 3 * sparse.cell_box.size)
    with pytest.raises(MethodError, match="walk"):
        auto.remaining_fraction("hybrid-pc", f, "diagonal")


def test_the_cell_block_walk_defaults_follow_the_block_occupancy(bonsai64):
    # The walk over blocks of 4^3 cells is the CPU's default at any share of occupied blocks,
    # and CUDA's nowhere yet; where it runs it takes the very same samples in fewer steps than
    # crossing every cell (on a sparse grid) and the same image on a dense one.
    from hyvol.rendering.frame import CELL_BLOCKS_BELOW, walks_cell_blocks
    dense = hyvol.build(bonsai64, T.default_for(bonsai64), "hybrid-pc")
    vol = hyvol.load("gen:clusters-many:512:4")     # 4 clusters: about 13 % of the blocks
    tf = T.default_for(vol)
    sparse = hyvol.build(vol, tf, "hybrid-pc")
    occupied = {k: 1.0 - i.stats["empty_block_fraction"] for k, i in (("dense", dense), ("sparse", sparse))}
    assert CELL_BLOCKS_BELOW["cpu"] is None and occupied["sparse"] < 0.2 < occupied["dense"], occupied
    assert walks_cell_blocks("cpu", occupied["sparse"]) and walks_cell_blocks("cpu", occupied["dense"])
    assert not walks_cell_blocks("cuda", occupied["sparse"])
    r = hyvol.Renderer(sparse, tf, "hybrid-pc", backend="cpu")
    assert r._cell_blocks()
    cam = hyvol.Camera.orbit(vol, width=48, height=48)
    img, st, c = r.render(cam, counters=True)
    r.cell_blocks, r.cell_skip = False, False
    assert not r._cell_blocks()
    img2, st2, c2 = r.render(cam, counters=True)
    assert np.array_equal(img, img2) and np.array_equal(c["samples"], c2["samples"])
    assert img[..., 3].max() > 0.01 and st["steps"] < st2["steps"]
    rd = hyvol.Renderer(dense, T.default_for(bonsai64), "hybrid-pc", backend="cpu")
    assert rd._cell_blocks()
    cam = hyvol.Camera.orbit(bonsai64, width=48, height=48)
    img, _, c = rd.render(cam, counters=True)
    rd.cell_blocks = False
    img2, _, c2 = rd.render(cam, counters=True)
    assert np.array_equal(img, img2) and np.array_equal(c["samples"], c2["samples"]) and img[..., 3].max() > 0.01


def test_the_empty_cube_jump_defaults_follow_the_walk_and_the_occupancy():
    # The CPU walk jumps empty cubes always; CUDA's only where it walks whole cells (its
    # jumping instances' sub-cell walk is no faster) and under a tenth of the cells its leaves
    # overlap are occupied; an explicit choice wins either way.
    from hyvol.rendering.frame import SKIP_BELOW, skips_empty_cubes
    assert skips_empty_cubes("cpu", True, 0.5) and skips_empty_cubes("cpu", False, 1.0)
    below, above = SKIP_BELOW["cuda"] / 2, SKIP_BELOW["cuda"]
    assert skips_empty_cubes("cuda", False, below) and not skips_empty_cubes("cuda", False, above)
    assert not skips_empty_cubes("cuda", True, below)
    vol = hyvol.load("gen:clusters-many:128:3")
    tf = T.default_for(vol)
    pc = hyvol.build(vol, tf, "hybrid-pc")
    # the share the rule reads: occupied cells among those a leaf box overlaps (counted here cell
    # by cell against every leaf)
    g = pc.cell_occupied.shape
    lo = np.stack(np.meshgrid(*[np.arange(n) * 16 for n in g[::-1]], indexing="ij"), -1)   # (gx, gy, gz, 3)
    over = np.zeros(lo.shape[:3], bool)
    for leaf in pc.leaves:
        over |= np.all((lo < leaf[3:]) & (lo + 16 > leaf[:3]), axis=-1)
    over = over.transpose(2, 1, 0)
    assert 0 < over.sum() < over.size
    assert pc.stats["leaf_cell_occupancy"] == pytest.approx(pc.cell_occupied[over].mean())
    r = hyvol.Renderer(pc, tf, "hybrid-pc", backend="cpu")
    r.cell_blocks = False
    cam = hyvol.Camera.orbit(vol, width=40, height=40)
    img, st, c = r.render(cam, counters=True)
    r.cell_skip = False
    img2, st2, c2 = r.render(cam, counters=True)
    assert np.array_equal(img, img2) and np.array_equal(c["samples"], c2["samples"])
    assert img[..., 3].max() > 0.01 and st["steps"] < st2["steps"]


def test_kd_deep_is_priced_on_its_own_tree_where_it_contends(nbody):
    tf = T.default_for(nbody)
    method, probe, cost, deep = auto._decide(nbody, tf, None, 0.0, "cpu", 1.0)
    est = auto.costs(auto.features(probe), auto.frame_samples(probe.volume), 0.0, "cpu")
    assert auto.deep_contends(est, "cpu") == (deep is not None)
    if deep is not None:
        # the deep tree's own leaves, not the estimate, price kd-deep (and only kd-deep)
        f = {**auto.features(probe), "deep_leaf_fraction": deep.stats["leaf_fraction"]}
        assert cost == auto.costs(f, auto.frame_samples(probe.volume), 0.0, "cpu")
        assert all(cost[m] == est[m] for m in auto.ORDER if m != "kd-deep")
        assert auto.remaining_fraction("kd-deep", f) == min(deep.stats["leaf_fraction"], f["leaf_fraction"])
    # constants fitted on the estimate (cuda's) never read a deep tree's leaves
    f = {**auto.features(probe), "deep_leaf_fraction": 0.5}
    assert auto.costs(f, 1e8, 0.0, "cuda") == auto.costs(auto.features(probe), 1e8, 0.0, "cuda")
    assert not auto.deep_contends({m: 1.0 for m in auto.ORDER}, "cuda")


def test_a_kd_deep_pick_is_the_tree_auto_built_to_price_it(nbody, monkeypatch):
    tf = T.default_for(nbody)
    # make kd-deep the pick wherever it is priced on its own leaves
    real = auto.costs

    def costs(f, *a, **k):
        c = real(f, *a, **k)
        if f.get("deep_leaf_fraction") is not None:
            c["kd-deep"] = min(c.values()) * 0.5
        return c
    monkeypatch.setattr(auto, "costs", costs)
    monkeypatch.setattr(auto, "DEEP_CONTENDER", 1e9)
    ix = hyvol.build(nbody, tf, "auto")
    assert ix.method == "kd-deep"
    fresh = hyvol.build(nbody, tf, "kd-deep")
    np.testing.assert_array_equal(ix.nodes, fresh.nodes)
