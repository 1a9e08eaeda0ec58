"""The pool's per-brick records (_core.pool_records), which the CUDA engine's software filter
reads: for every lower corner a trilinear sample can have, the 2^3 voxels read through the
corner's record as the kernel reads them (one table entry, then each corner's brick picked by
the faces the footprint crosses) must be the dense volume's 8 voxels, edge-clamped. Checked
exhaustively on small volumes with bricks touching in every direction."""
import numpy as np
import pytest

from hyvol import _core

from test_pool import BACKGROUND, sparse_data
from test_pool_atlas import dense_corners, every_lower_corner

POPCOUNT = np.array([bin(i).count("1") for i in range(256)], np.int64)


def record_corners(pool, rec, lower):
    """The 8 voxels of samples with lower corners ``lower`` (k, 3) as (x, y, z), read through the
    records as native/cuda/march.cuh reads them: (k, 2, 2, 2) as [dz][dy][dx]."""
    top, shift = rec["top"], rec["shift"]
    sub = np.append(rec["sub"], -1)
    nx, ny, nz = pool.dims
    bg = pool.payload.dtype.type(pool.background)
    payload = pool.payload.reshape(-1, 64)
    b = lower >> 3
    blk = top[b[:, 2] >> shift, b[:, 1] >> shift, b[:, 0] >> shift].astype(np.int64)
    m = (1 << shift) - 1
    local = (((b[:, 2] & m) << shift | (b[:, 1] & m)) << shift) | (b[:, 0] & m)
    r = np.where(blk >= 0, sub[np.where(blk >= 0, blk << (3 * shift) | local, -1)], -1).astype(np.int64)
    upper = np.minimum(lower + 1, np.array([nx - 1, ny - 1, nz - 1]))
    cross = (upper >> 3) != (lower >> 3)
    out = np.full((len(lower), 2, 2, 2), bg, payload.dtype)
    if not len(rec["mask"]):
        assert (r < 0).all()
        return out
    masks = rec["mask"].astype(np.uint64)
    for cz in range(2):
        for cy in range(2):
            for cx in range(2):
                c = np.array([cx, cy, cz])
                p = np.where(c == 1, upper, lower)
                take = (c == 1) & cross
                d = take[:, 0] | take[:, 1] << 1 | take[:, 2] << 2
                ok = r >= 0
                rr = np.where(ok, r, 0)
                mk = np.where(ok, (masks[rr] >> (8 * d).astype(np.uint64)) & np.uint64(255), 0).astype(np.int64)
                base = rec["base"][rr, d].astype(np.int64)
                sb = ((p[:, 2] & 7) >> 2) << 2 | ((p[:, 1] & 7) >> 2) << 1 | ((p[:, 0] & 7) >> 2)
                kept = (mk >> sb & 1) == 1
                k = base + POPCOUNT[mk & ((1 << sb) - 1)]
                off = (p[:, 2] & 3) << 4 | (p[:, 1] & 3) << 2 | (p[:, 0] & 3)
                vals = payload[np.where(kept, k, 0), off]
                out[:, cz, cy, cx] = np.where(kept, vals, bg)
    return out


def check(data, bg):
    pool = _core.BrickPool.from_dense(data, bg)
    rec = _core.pool_records(pool)
    lower = every_lower_corner(data.shape)
    got, want = record_corners(pool, rec, lower), dense_corners(data, lower)
    bad = np.flatnonzero((got != want).reshape(len(lower), -1).any(axis=1))
    assert bad.size == 0, f"{bad.size} corners wrong, first at (x, y, z) = {tuple(lower[bad[0]])}"
    assert rec["mask"].dtype == np.uint64 and rec["base"].shape == (len(rec["mask"]), 8)
    assert rec["stored"] == pool.brick_count
    return pool, rec


@pytest.mark.parametrize("dtype", ["uint8", "uint16", "int16", "float32", "float64"])
@pytest.mark.parametrize("shape", [(17, 9, 7), (24, 16, 40), (33, 8, 1), (1, 1, 1)])
def test_every_corner_of_a_random_sparse_volume_reads_the_dense_voxels(dtype, shape):
    bg = BACKGROUND[dtype]
    check(sparse_data(shape, dtype, bg, seed=hash((dtype, shape)) % 2**32, fill=0.01), bg)


@pytest.mark.parametrize("offset", [(dx, dy, dz) for dz in (-1, 0, 1) for dy in (-1, 0, 1) for dx in (-1, 0, 1)])
def test_a_voxel_beside_each_face_edge_and_corner_of_a_brick_is_read_from_every_neighbour(offset):
    # As for the atlas: one voxel at the middle brick's corner (7, 7, 7) and one across each
    # face, edge or corner, so footprints straddle every kind of brick boundary, from halo
    # records on the -x/-y/-z sides too; each sub-brick of a brick is its own mask bit.
    data = np.zeros((24, 24, 24), np.float32)
    data[15, 15, 15] = 1.0
    dx, dy, dz = offset
    data[15 + (dz > 0) - (dz < 0) * 8, 15 + (dy > 0) - (dy < 0) * 8, 15 + (dx > 0) - (dx < 0) * 8] = 2.0
    data[8, 8, 8] = 3.0
    data[11, 12, 12] = 4.0   # another sub-brick of the middle brick
    _, rec = check(data, 0.0)
    assert rec["halo"] > 0


def test_records_cover_the_stored_bricks_and_their_low_neighbours_only():
    data = np.zeros((64, 64, 64), np.uint8)
    data[40:48, 40:48, 40:48] = 1       # brick (5, 5, 5), all 8 sub-bricks: 7 halo records below it
    data[0:4, 0:4, 4:8] = 2             # brick (0, 0, 0), one sub-brick (bit 1): nothing below it
    pool, rec = check(data, 0)
    assert (rec["stored"], rec["halo"]) == (2, 7) and len(rec["mask"]) == 9
    top, shift, sub = rec["top"], rec["shift"], rec["sub"]
    m = (1 << shift) - 1

    def record(bx, by, bz):
        blk = int(top[bz >> shift, by >> shift, bx >> shift])
        return -1 if blk < 0 else int(sub[blk << (3 * shift) | (((bz & m) << shift | (by & m)) << shift) | (bx & m)])
    assert int(rec["mask"][record(0, 0, 0)]) == 0b10
    assert int(rec["mask"][record(5, 5, 5)]) == 0xff          # itself; its +neighbours are background
    assert int(rec["mask"][record(4, 4, 4)]) == 0xff << 56    # the halo brick's +x+y+z neighbour
    assert int(rec["mask"][record(5, 4, 5)]) == 0xff << 16    # +y
    assert record(6, 5, 5) == -1 and record(3, 3, 3) == -1 and record(1, 0, 0) == -1


def test_an_all_background_volume_has_no_records():
    pool, rec = check(np.full((30, 20, 10), -3, np.int16), -3)
    assert len(rec["mask"]) == 0 and (rec["top"] == -1).all()
