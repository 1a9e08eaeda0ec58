"""Grids: the min-max grid with its apron, the range tree, the pre-classified bits."""
import numpy as np
import pytest

import hyvol
from hyvol import contract, generate, index
from hyvol import tf as tfmod
from hyvol.tf import TransferFunction, from_points
from hyvol.volume import Volume
from test_index_classify import STEP_TF, load
from test_index_oracle import blobs, brute_mask, spike_tf


def brute_minmax(data, cell=16):
    nz, ny, nx = data.shape
    g = [(n + cell - 1) // cell for n in (nz, ny, nx)]
    out = np.zeros((*g, 2), np.float64)
    for cz in range(g[0]):
        for cy in range(g[1]):
            for cx in range(g[2]):
                sub = data[max(0, cz * cell - 1):(cz + 1) * cell + 1, max(0, cy * cell - 1):(cy + 1) * cell + 1,
                           max(0, cx * cell - 1):(cx + 1) * cell + 1]
                out[cz, cy, cx] = sub.min(), sub.max()
    return out


def cells_of(mask, cell=16):
    """Which grid cells hold a non-empty voxel cell."""
    nz, ny, nx = mask.shape
    g = [(n + cell - 1) // cell for n in (nz, ny, nx)]
    pad = np.zeros([gi * cell for gi in g], bool)
    pad[:nz, :ny, :nx] = mask
    return pad.reshape(g[0], cell, g[1], cell, g[2], cell).any(axis=(1, 3, 5))


@pytest.mark.parametrize("dtype", [np.uint8, np.int16, np.float32, np.float64])
def test_cell_minmax_includes_the_apron(dtype):
    data = blobs((37, 50, 33), dtype=dtype, seed=31, scale=150.0 if np.dtype(dtype).kind != "f" else 1.3)
    if np.dtype(dtype).kind == "f":
        data = data + np.asarray(1e-9, dtype) * np.arange(data.size, dtype=dtype).reshape(data.shape)
    mm = index.build(Volume(data), from_points(STEP_TF, (0, 1)), "grid").cell_minmax
    want = brute_minmax(data)
    assert mm.dtype == np.float32 and mm.shape == want.shape
    assert np.all(mm[..., 0] <= want[..., 0]) and np.all(mm[..., 1] >= want[..., 1])
    assert np.allclose(mm, want, rtol=1e-6, atol=0)
    if np.dtype(dtype).kind != "f":
        assert np.array_equal(mm, want)


def test_range_tree_equals_brute_force_max():
    rng = np.random.default_rng(32)
    for n in (2, 7, 256, 1000, 1024, 8192):
        a = np.where(rng.random(n) < 0.3, rng.random(n), 0.0).astype(np.float32)
        tree = index.range_tree(a)
        p = 1 << (n - 1).bit_length()
        assert tree.dtype == np.float32 and tree.shape == (2 * p - 1,)
        assert np.array_equal(tree[:n], a) and not tree[n:p].any()
        assert tree[-1] == a.max()
        i0 = rng.integers(0, n, 500)
        i1 = np.minimum(n - 1, i0 + rng.integers(0, max(1, n // 3), 500))
        got = index.range_tree_max(tree, i0, i1)
        want = np.array([a[l:h + 1].max() for l, h in zip(i0, i1)])
        assert np.array_equal(got, want)
        assert index.range_tree_max(tree, 0, n - 1) == a.max()


@pytest.mark.parametrize("n", [1, 7, 256, 1000])
def test_the_native_range_query_is_the_brute_force_maximum_in_the_kernels_arithmetic(n):
    # native/src/range_tree.h, as the host build of the index runs it (the CUDA kernels' build:
    # tests/gpu/test_traversal_pieces_cuda.py)
    from traversal_oracles import range_cases, range_max_brute

    from hyvol import _core
    for alpha, vmin, vmax, tree, lo, hi in range_cases(n):
        mm = np.ascontiguousarray(np.stack([lo, hi], axis=1).reshape(len(lo), 1, 1, 2))
        empty = _core.grid_cells_empty(mm, tree, vmin, vmax, n).ravel().astype(bool)
        want = range_max_brute(alpha, vmin, vmax, lo, hi)
        assert np.array_equal(empty, want == 0.0), np.flatnonzero(empty != (want == 0.0))[:10]
        assert n == 1 or (empty.any() and not empty.all())


def check_grids(vol, tf):
    mask = brute_mask(vol.data, tf)
    holds = cells_of(mask)
    mm = hyvol.build(vol, tf, "hybrid-mm")
    empty = mm.cells_empty()
    # the native query the index uses equals the numpy walk of the range tree
    assert np.array_equal(empty, index.grid_cells_empty(mm.cell_minmax, mm.range_tree, tf))
    assert not np.any(empty & holds), "min-max grid skips a cell with a non-empty voxel cell"
    # an empty cell's whole value range has zero alpha (what the renderer relies on)
    assert np.all(tf.max_alpha(mm.cell_minmax[empty][:, 0], mm.cell_minmax[empty][:, 1]) == 0)
    pc = hyvol.build(vol, tf, "hybrid-pc")
    assert pc.cell_occupied.dtype == np.uint8
    assert np.array_equal(pc.cell_occupied.astype(bool), holds)
    # bit sz * 16 + sy * 4 + sx of a cell's mask: its 4^3 sub-cell holds a non-empty voxel cell
    subs = cells_of(mask, 4)
    g = holds.shape
    pad = np.zeros([4 * n for n in g], bool)
    pad[:subs.shape[0], :subs.shape[1], :subs.shape[2]] = subs
    per_cell = pad.reshape(g[0], 4, g[1], 4, g[2], 4).transpose(0, 2, 4, 1, 3, 5).reshape(*g, 64)
    want = (per_cell.astype(np.uint64) << np.arange(64, dtype=np.uint64)).sum(axis=-1, dtype=np.uint64)
    assert pc.cell_submask.dtype == np.uint64 and np.array_equal(pc.cell_submask, want)
    assert np.array_equal(pc.cell_submask != 0, holds)
    # a cell's box: the tight box of its non-empty voxel cells, relative to the cell, 5 bits a bound
    assert pc.cell_box.dtype == np.uint32 and pc.cell_box.shape == g
    assert np.array_equal(pc.cell_box != 0, holds)
    C = contract.CELL
    for z, y, x in zip(*np.nonzero(holds)):
        sub = mask[z * C:(z + 1) * C, y * C:(y + 1) * C, x * C:(x + 1) * C]
        bounds = []
        for ax in (2, 1, 0):   # x, y, z of the (z, y, x) array
            on = np.flatnonzero(sub.any(axis=tuple(a for a in range(3) if a != ax)))
            bounds.append((on[0], on[-1] + 1))
        lo, hi = zip(*bounds)
        want_box = sum(int(v) << (contract.CELL_BOX_BITS * i) for i, v in enumerate(lo + hi))
        assert int(pc.cell_box[z, y, x]) == want_box, (z, y, x)
    # bit cz * 16 + cy * 4 + cx of a block's mask: that cell of its 4^3 is occupied
    want_blocks = np.zeros([-(-n // 4) for n in g], np.uint64)
    for z, y, x in zip(*np.nonzero(holds)):
        want_blocks[z // 4, y // 4, x // 4] |= np.uint64(1) << np.uint64(z % 4 * 16 + y % 4 * 4 + x % 4)
    assert pc.cell_blockmask.dtype == np.uint64 and np.array_equal(pc.cell_blockmask, want_blocks)
    assert pc.cell_skip.dtype == np.uint8 and np.array_equal(pc.cell_skip, occupied_distance_brute(holds))
    assert pc.stats["empty_block_fraction"] == pytest.approx((want_blocks == 0).mean())
    assert pc.stats["empty_cell_fraction"] == pytest.approx(1 - holds.mean())
    assert mm.stats["empty_cell_fraction"] == pytest.approx(empty.mean())
    return mm, pc


@pytest.mark.parametrize("name", ["bonsai", "aneurism"])
def test_grids_on_real_data(data_dir, name):
    vol = load(data_dir, name)
    mm, pc = check_grids(vol, tfmod.default_for(vol))
    # pre-classification is never coarser than the min-max test
    assert pc.stats["empty_cell_fraction"] >= mm.stats["empty_cell_fraction"] > 0.3


def test_grids_on_generated_and_spike_volumes():
    for vol in (generate.nbody(100), generate.holes(64)):
        check_grids(vol, tfmod.default_for(vol))
    check_grids(Volume(blobs((70, 45, 37), seed=33)), from_points(STEP_TF, (0, 255)))
    spike = np.full((40, 40, 40), 127, np.uint8)
    spike[15:17, 31:33, 0] = 128
    check_grids(Volume(spike), spike_tf())


def test_grid_with_8192_entry_tf():
    data = blobs((33, 34, 35), dtype=np.uint16, seed=34, scale=60000.0)
    tf = from_points(STEP_TF, (0.0, 60000.0), n=8192)
    mm, pc = check_grids(Volume(data), tf)
    assert mm.range_tree.shape == (2 * 8192 - 1,)


def occupied_distance_brute(occupied):
    """Per cell the Chebyshev distance to the nearest occupied cell, at most 255 (0 for occupied
    cells)."""
    occ = np.argwhere(occupied)
    out = np.full(occupied.shape, 255, np.int64)
    if len(occ):
        for idx in np.ndindex(occupied.shape):
            out[idx] = np.abs(occ - np.array(idx)).max(axis=1).min()
    return np.clip(out, 0, 255).astype(np.uint8)


@pytest.mark.parametrize("shape, p", [((1, 1, 1), 0.0), ((1, 1, 1), 1.0), ((5, 7, 9), 0.0), ((6, 5, 4), 1.0),
                                      ((9, 11, 13), 0.01), ((12, 3, 17), 0.03), ((8, 8, 8), 0.2)])
def test_the_skip_distance_per_cell_is_the_chebyshev_distance_to_the_nearest_occupied_cell(shape, p):
    from hyvol import _core
    rng = np.random.default_rng(int(p * 1000) + sum(shape))
    occ = rng.random(shape) < p
    if 0 < p < 0.05 and not occ.any():
        occ[tuple(s // 2 for s in shape)] = True
    got = _core.cell_skip(occ.astype(np.uint8))
    assert got.dtype == np.uint8 and got.shape == shape
    assert np.array_equal(got, occupied_distance_brute(occ))
    assert np.array_equal(got == 0, occ)   # 0 is exactly "occupied": the walk needs no other load
    # a lone occupied cell in a long row: distances grow by one per cell up to the cap
    row = np.zeros((1, 1, 300), np.uint8)
    row[0, 0, 0] = 1
    assert list(_core.cell_skip(row)[0, 0, [0, 1, 2, 100, 254, 255, 299]]) == [0, 1, 2, 100, 254, 255, 255]

