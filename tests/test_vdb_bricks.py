"""VDB grids read as 8³ bricks without the dense box (hyvol.vdb_bricks)."""
import numpy as np
import pytest

import hyvol
from hyvol import limits, vdb_bricks
from hyvol.errors import BudgetError


def _same_as_dense(path, grid=None):
    bricks = vdb_bricks.read(path, grid, via="topology")
    vol = hyvol.load(path, grid=grid)
    cut = vdb_bricks.read(path, grid, via="box")     # the fast way: the same bricks
    order = lambda b: np.lexsort(b.coords.T[::-1])
    assert np.array_equal(cut.coords[order(cut)], bricks.coords[order(bricks)])
    assert np.array_equal(cut.values[order(cut)], bricks.values[order(bricks)])
    assert bricks.dims == vol.dims and bricks.spacing == vol.spacing and bricks.origin == vol.origin
    assert bricks.rotation == vol.rotation and bricks.grid_class == vol.grid_class
    assert np.array_equal(bricks.dense(), vol.data)
    return bricks, vol


def test_smoke_as_bricks_is_the_dense_grid_in_less_memory(data_dir):
    from conftest import openvdb_or_skip
    openvdb_or_skip()
    bricks, vol = _same_as_dense(data_dir / "smoke.vdb")
    active = np.count_nonzero(vol.data != bricks.background)
    # every brick holds a voxel other than the background, and none holding one is missing
    assert np.all(np.any(bricks.values != bricks.background, axis=(1, 2, 3)))
    occupied = {tuple(c) for c in np.argwhere(vol.data != bricks.background)[:, ::-1] // 8}
    assert occupied == {tuple(c) for c in bricks.coords}
    assert bricks.values.nbytes < 0.6 * vol.data.nbytes and bricks.values.nbytes < 1.6 * 4 * active


def test_a_level_sets_inside_tiles_become_bricks(tmp_path, ov):
    ls = ov.createLevelSetSphere(radius=30.0, center=(0.0, 0.0, 0.0), voxelSize=1.0, halfWidth=3.0)
    ov.write(str(tmp_path / "ball.vdb"), grids=[ls])
    bricks, vol = _same_as_dense(tmp_path / "ball.vdb")
    assert bricks.background == 0.0 and vol.data.max() == 1.0


def test_vector_and_integer_grids_as_bricks(tmp_path, ov):
    vel = ov.Vec3SGrid()
    vel.name = "velocity"
    for ijk in ((0, 0, 0), (9, 17, 3), (20, 1, 30)):
        vel.getAccessor().setValueOn(ijk, (3.0, 4.0, 0.0))
    ids = ov.Int32Grid()
    ids.name = "label"
    ids.fill((0, 0, 0), (11, 11, 11), 4, True)
    ov.write(str(tmp_path / "m.vdb"), grids=[vel, ids])
    _same_as_dense(tmp_path / "m.vdb", "velocity")
    _same_as_dense(tmp_path / "m.vdb", "label")


def test_bricks_touching_at_edges_and_corners_and_a_partial_high_edge(tmp_path, ov):
    g = ov.FloatGrid()
    g.name = "density"
    acc = g.getAccessor()
    rng = np.random.default_rng(2)
    for bz in range(3):
        for by in range(3):
            for bx in range(3):
                if (bx + by + bz) % 2 == 0:       # a 3-D checkerboard: neighbours meet at edges and corners
                    for _ in range(5):
                        acc.setValueOn(tuple(int(8 * b + rng.integers(8)) for b in (bx, by, bz)), 1.0 + rng.random())
    acc.setValueOn((29, 3, 5), 0.5)               # the box ends inside brick 3 along x
    ov.write(str(tmp_path / "checker.vdb"), grids=[g])
    bricks, vol = _same_as_dense(tmp_path / "checker.vdb")
    edge = bricks.coords[:, 0] == bricks.dims[0] // 8
    assert edge.any()
    m = bricks.dims[0] - 8 * (bricks.dims[0] // 8)
    for v in bricks.values[edge]:                 # past the box: its last voxel repeated
        assert np.array_equal(v[:, :, m:], np.repeat(v[:, :, m - 1:m], 8 - m, axis=2))


def test_two_voxels_far_apart_are_two_bricks(tmp_path, ov):
    g = ov.FloatGrid()
    g.name = "density"
    g.getAccessor().setValueOn((0, 0, 0), 1.0)
    g.getAccessor().setValueOn((100000, 100000, 100000), 2.0)
    ov.write(str(tmp_path / "apart.vdb"), grids=[g])
    with limits.overridden(max_host_bytes=64 << 20):
        bricks = vdb_bricks.read(tmp_path / "apart.vdb")
        with pytest.raises(BudgetError):
            hyvol.load(tmp_path / "apart.vdb", storage="dense")     # the dense box would be 10^15 voxels
    assert bricks.dims == (100001,) * 3 and len(bricks.coords) == 2 and bricks.nbytes < 5000
    assert sorted(map(tuple, bricks.coords)) == [(0, 0, 0), (12500, 12500, 12500)]
    assert bricks.values[0][0, 0, 0] == 1.0 and bricks.values[1][0, 0, 0] == 2.0


def test_bricks_past_the_budget_are_refused_in_one_line(data_dir):
    from conftest import openvdb_or_skip
    openvdb_or_skip()
    with limits.overridden(max_host_bytes=1 << 20), pytest.raises(BudgetError, match=r"bricks of 8\^3 voxels"):
        vdb_bricks.read(data_dir / "smoke.vdb")
