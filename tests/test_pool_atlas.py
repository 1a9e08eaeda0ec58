"""The pool's texture atlas (_core.pool_atlas), which the CUDA engine's hardware filter reads:
for every lower corner a trilinear sample can have, the 2^3 texels at the corner's place in its
tile's slot must be the dense volume's 8 voxels (edge-clamped), or the hardware filter would
blend other values. Checked exhaustively on small volumes with bricks touching in every direction,
for tiles of one brick and of 2^3."""
import numpy as np
import pytest

from hyvol import _core

from test_pool import BACKGROUND, sparse_data


def atlas_corners(atlas, lower):
    """The 8 texels the hardware filter blends for samples with lower corners ``lower`` (k, 3) as (x, y, z),
    read through the atlas's table as the kernel reads it: (k, 2, 2, 2) as [dz][dy][dx]."""
    top, shift = atlas["top"], atlas["shift"]
    sub = np.append(atlas["sub"], 0)   # entry -1: read only where top is -1, whose result is discarded
    b = lower >> 3
    blk = top[b[:, 2] >> shift, b[:, 1] >> shift, b[:, 0] >> shift].astype(np.int64)
    m = (1 << shift) - 1
    local = (((b[:, 2] & m) << shift | (b[:, 1] & m)) << shift) | (b[:, 0] & m)
    packed = np.where(blk >= 0, sub[np.where(blk >= 0, blk << (3 * shift) | local, -1)], 0).astype(np.int64)
    slot = np.stack([packed & 2047, packed >> 11 & 2047, packed >> 22], axis=1)
    t = 8 * atlas["tile"]
    base = slot * (t + 1) + (lower & (t - 1))
    d = np.arange(2)
    v = atlas["voxels"]
    return v[(base[:, 2, None, None, None] + d[:, None, None]), (base[:, 1, None, None, None] + d[None, :, None]),
             (base[:, 0, None, None, None] + d[None, None, :])]


def dense_corners(data, lower):
    nz, ny, nx = data.shape
    d = np.arange(2)
    z = np.minimum(lower[:, 2, None, None, None] + d[:, None, None], nz - 1)
    y = np.minimum(lower[:, 1, None, None, None] + d[None, :, None], ny - 1)
    x = np.minimum(lower[:, 0, None, None, None] + d[None, None, :], nx - 1)
    return data[z, y, x]


def every_lower_corner(shape):
    nz, ny, nx = shape
    z, y, x = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    return np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)


def check(data, bg, tile=1):
    atlas = _core.pool_atlas(_core.BrickPool.from_dense(data, bg), tile)
    assert atlas["tile"] == tile or tile == 0
    lower = every_lower_corner(data.shape)
    got, want = atlas_corners(atlas, lower), dense_corners(data, lower)
    bad = np.flatnonzero((got != want).reshape(len(lower), -1).any(axis=1))
    assert bad.size == 0, f"{bad.size} corners wrong, first at (x, y, z) = {tuple(lower[bad[0]])}"
    return atlas


@pytest.mark.parametrize("tile", [1, 2, 0])
@pytest.mark.parametrize("dtype", ["uint8", "uint16", "int16", "float32", "float64"])
@pytest.mark.parametrize("shape", [(17, 9, 7), (24, 16, 40), (33, 8, 1), (1, 1, 1), (41, 25, 50)])
def test_every_corner_of_a_random_sparse_volume_reads_the_dense_voxels(dtype, shape, tile):
    bg = BACKGROUND[dtype]
    atlas = check(sparse_data(shape, dtype, bg, seed=hash((dtype, shape)) % 2**32, fill=0.01), bg, tile)
    assert atlas["voxels"].dtype == np.dtype(dtype)


@pytest.mark.parametrize("offset", [(dx, dy, dz) for dz in (-1, 0, 1) for dy in (-1, 0, 1) for dx in (-1, 0, 1)])
@pytest.mark.parametrize("tile", [1, 2])
def test_a_voxel_beside_each_face_edge_and_corner_of_a_brick_is_read_from_every_neighbour(offset, tile):
    # One voxel at a brick's corner (7, 7, 7) of the middle brick of 3^3 and one just across
    # each face, edge or corner: samples straddling every kind of brick boundary, halo bricks
    # on the -x/-y/-z sides included.
    data = np.zeros((24, 24, 24), np.float32)
    data[15, 15, 15] = 1.0
    dx, dy, dz = offset
    data[15 + (dz > 0) - (dz < 0) * 8, 15 + (dy > 0) - (dy < 0) * 8, 15 + (dx > 0) - (dx < 0) * 8] = 2.0
    data[8, 8, 8] = 3.0   # the middle brick's own first voxel
    atlas = check(data, 0.0, tile)
    assert atlas["halo"] > 0 or tile == 2   # tiles of 2^3 hold the middle brick's low neighbours


@pytest.mark.parametrize("tile", [1, 2])
def test_bricks_only_at_the_far_faces_and_a_partial_last_brick_clamp_as_the_dense_volume_does(tile):
    data = np.full((19, 10, 21), 5, np.uint8)
    data[-1, -1, -1] = 200
    data[0, 9, 0] = 7
    data[18, 0, 20] = 9
    check(data, 5, tile)


def test_an_all_background_volume_is_one_background_slot():
    atlas = check(np.full((30, 20, 10), -3, np.int16), -3)
    assert (atlas["stored"], atlas["halo"], atlas["slots"]) == (0, 0, (1, 1, 1))
    assert atlas["voxels"].shape == (9, 9, 9) and (atlas["voxels"] == -3).all()


def test_the_atlas_holds_each_stored_brick_once_and_only_the_halo_whose_apron_holds_data():
    data = np.zeros((64, 64, 64), np.uint8)
    data[40:48, 40:48, 40:48] = 1       # one brick, (5, 5, 5): 7 halo neighbours on its low sides
    data[0:8, 0:8, 0:8] = 2             # brick (0, 0, 0): none (nothing below it)
    data[20:24, 20:24, 20:24] = 3       # brick (2, 2, 2) with data away from its low faces: no halo
    atlas = check(data, 0)
    assert (atlas["tile"], atlas["stored"], atlas["halo"]) == (1, 3, 7)
    n = 1 + 3 + 7
    sx, sy, sz = atlas["slots"]
    assert n <= sx * sy * sz <= n + max(sx, sy) and atlas["voxels"].shape == (9 * sz, 9 * sy, 9 * sx)
    data[16, 16, 20] = 4                # now its low y and z faces hold data: 3 halo neighbours
    assert check(data, 0)["halo"] == 7 + 3


def test_tiles_of_eight_bricks_share_their_apron_and_slot():
    data = np.zeros((40, 40, 40), np.uint8)
    data[16:32, 16:32, 16:32] = 9       # bricks (2..3)^3: one tile of 2^3
    data[0, 39, 0] = 4
    one, two = check(data, 0, 1), check(data, 0, 2)
    assert (one["stored"], two["stored"]) == (9, 2)
    top, shift, sub = two["top"], two["shift"], two["sub"]
    m = (1 << shift) - 1

    def slot(bx, by, bz):
        blk = int(top[bz >> shift, by >> shift, bx >> shift])
        return int(sub[blk << (3 * shift) | (((bz & m) << shift | (by & m)) << shift) | (bx & m)])
    assert len({slot(2 + d[2], 2 + d[1], 2 + d[0]) for d in np.ndindex(2, 2, 2)}) == 1
    assert two["voxels"].shape[0] % 17 == 0 and one["voxels"].shape[0] % 9 == 0
    with pytest.raises(ValueError, match="tile must be 0"):
        _core.pool_atlas(_core.BrickPool.from_dense(data, 0), 3)


def test_either_tile_size_gives_the_atlas_with_fewer_texels():
    rng = np.random.default_rng(5)
    scattered = np.zeros((64, 64, 64), np.float32)
    scattered[tuple(rng.integers(0, 64, (3, 40)))] = 1.0    # lone voxels: tiles of 2^3 hold mostly background
    block = np.zeros((64, 64, 64), np.float32)
    block[:48, :48, :48] = 2.0          # one block from the origin, no halo: larger tiles pay less apron
    for data in (scattered, block):
        sizes = {t: check(data, 0.0, t)["voxels"].size for t in (1, 2)}
        auto = check(data, 0.0, 0)
        assert auto["voxels"].size == min(sizes.values()) and sizes[auto["tile"]] == auto["voxels"].size
    assert check(scattered, 0.0, 0)["tile"] == 1 and check(block, 0.0, 0)["tile"] == 2
