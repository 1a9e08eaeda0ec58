"""The host brick pool (_core.BrickPool) and the index built from it, which must equal the dense build."""
import numpy as np
import pytest

import hyvol
from hyvol import _core, contract, generate, index
from hyvol import tf as tfmod
from hyvol.volume import Volume

DTYPES = ("uint8", "uint16", "int16", "float32", "float64")
BACKGROUND = {"uint8": 3, "uint16": 1000, "int16": -7, "float32": 1.5, "float64": -0.25}
SHAPES = [(1, 1, 1), (17, 9, 7), (1, 8, 33), (65, 3, 257)]  # (nz, ny, nx): dims 1^3, 7x9x17, 33x8x1, 257x3x65


def sparse_data(shape, dtype, bg, seed, fill=0.02):
    rng = np.random.default_rng(seed)
    data = np.full(shape, bg, dtype=dtype)
    hit = rng.random(shape) < fill
    if np.dtype(dtype).kind == "f":
        vals = rng.normal(0, 10, size=shape)
    else:
        info = np.iinfo(dtype)
        vals = rng.integers(info.min, info.max, size=shape, endpoint=True)
    data[hit] = vals[hit].astype(dtype)
    return data


def brick_grid(data):
    """Every 8^3 brick of data, the outside of partial bricks filled with the edge: (coords, values)."""
    nz, ny, nx = data.shape
    pad = [(0, -n % 8) for n in data.shape]
    p = np.pad(data, pad, mode="edge")
    bz, by, bx = (s // 8 for s in p.shape)
    v = p.reshape(bz, 8, by, 8, bx, 8).transpose(0, 2, 4, 1, 3, 5).reshape(-1, 8, 8, 8)
    z, y, x = np.meshgrid(np.arange(bz), np.arange(by), np.arange(bx), indexing="ij")
    coords = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1).astype(np.int32)
    return coords, np.ascontiguousarray(v)


def expected_coords(data, bg):
    coords, values = brick_grid(data)
    keep = (values != values.dtype.type(bg)).reshape(len(values), -1).any(axis=1)
    return coords[keep]


def expected_masks(coords, values, dims, bg):
    """Per stored brick, the mask of its 4^3 sub-bricks that lie in the box and hold a voxel != bg."""
    masks = []
    for c, v in zip(coords, values):
        m = 0
        for b in range(8):
            o = ((b & 1) * 4, (b >> 1 & 1) * 4, (b >> 2) * 4)
            inside = all(8 * c[a] + o[a] < dims[a] for a in range(3))
            if inside and (v[o[2]:o[2] + 4, o[1]:o[1] + 4, o[0]:o[0] + 4] != v.dtype.type(bg)).any():
                m |= 1 << b
        masks.append(m)
    return np.array(masks, np.uint8)


def slot_brick(p, s):
    """Slot s's 8^3 voxels read back through mask and base (sub-bricks not kept: the background)."""
    out = np.full((8, 8, 8), p.payload.dtype.type(p.background), p.payload.dtype)
    m, k = int(p.mask[s]), int(p.base[s])
    for b in range(8):
        if m >> b & 1:
            o = ((b & 1) * 4, (b >> 1 & 1) * 4, (b >> 2) * 4)
            out[o[2]:o[2] + 4, o[1]:o[1] + 4, o[0]:o[0] + 4] = p.payload[4 * k:4 * k + 4]
            k += 1
    return out


def expected_table_bytes(dims, coords):
    bricks = [-(-n // 8) for n in dims]
    shift = 2
    while max(bricks) > 128 << shift:
        shift += 1
    regions = [-(-b // (1 << shift)) for b in bricks]
    occupied = len({tuple(c) for c in (np.asarray(coords) >> shift).tolist()})
    # top + sub entries and coords (int32), then each slot's sub-brick mask (uint8) and base (int32)
    return 4 * (int(np.prod(regions)) + occupied * (1 << 3 * shift) + 3 * len(coords)) + 5 * len(coords)


# ----- the pool -------------------------------------------------------------------------------
@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("shape", SHAPES)
def test_round_trip_and_stored_set(dtype, shape):
    bg = BACKGROUND[dtype]
    data = sparse_data(shape, dtype, bg, seed=sum(shape))
    p = _core.BrickPool.from_dense(data, bg)
    assert p.dtype == dtype and list(p.dims) == list(shape[::-1])
    assert p.background == float(np.dtype(dtype).type(bg))
    out = p.to_dense()
    assert out.dtype == data.dtype and out.shape == data.shape
    assert np.array_equal(out, data)
    want = expected_coords(data, bg)
    assert p.brick_count == len(want)
    assert np.array_equal(p.coords, want)  # slots in brick order, bz slowest
    coords, values = brick_grid(data)
    row = {tuple(c): i for i, c in enumerate(coords.tolist())}
    stored = values[[row[tuple(c)] for c in p.coords.tolist()]] if len(want) else values[:0]
    masks = expected_masks(p.coords, stored, p.dims, bg)
    assert np.array_equal(p.mask, masks)
    kept = int(sum(bin(m).count("1") for m in masks.tolist()))
    assert p.sub_brick_count == kept and np.array_equal(p.base, np.cumsum([0] + [bin(m).count("1") for m in masks.tolist()])[:-1])
    assert p.payload.shape == (4 * kept, 4, 4) and p.payload.dtype == data.dtype
    itemsize = np.dtype(dtype).itemsize
    assert p.payload_bytes == kept * 64 * itemsize
    assert p.table_bytes == expected_table_bytes(p.dims, want)
    assert p.resident_bytes == p.payload_bytes + p.table_bytes
    assert p.value_range() == (float(data.min()), float(data.max()))
    # Each stored brick reads back as the volume's brick, its outside part clamped to the edge,
    # wherever a sub-brick lies in the box; sub-brick that are not kept are all background.
    for s, v in enumerate(stored):
        got = slot_brick(p, s)
        for b in range(8):
            o = ((b & 1) * 4, (b >> 1 & 1) * 4, (b >> 2) * 4)
            sl = np.s_[o[2]:o[2] + 4, o[1]:o[1] + 4, o[0]:o[0] + 4]
            if int(masks[s]) >> b & 1:
                assert np.array_equal(got[sl], v[sl])
            elif all(8 * p.coords[s][a] + o[a] < p.dims[a] for a in range(3)):
                assert (v[sl] == v.dtype.type(bg)).all()


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("shape", SHAPES)
def test_from_bricks_agrees_with_from_dense(dtype, shape):
    bg = BACKGROUND[dtype]
    data = sparse_data(shape, dtype, bg, seed=7 + sum(shape), fill=0.01)
    dense = _core.BrickPool.from_dense(data, bg)
    coords, values = brick_grid(data)
    # A reader's order, all-background bricks among them, and junk outside the box of partial bricks.
    order = np.random.default_rng(3).permutation(len(coords))
    coords, values = np.ascontiguousarray(coords[order]), values[order].copy()
    for i, c in enumerate(coords):
        lim = [min(8, n - 8 * b) for n, b in zip(shape[::-1], c)]
        junk = np.ones((8, 8, 8), bool)
        junk[:lim[2], :lim[1], :lim[0]] = False
        values[i][junk] = np.asarray(42, dtype=dtype)
    p = _core.BrickPool.from_bricks(tuple(shape[::-1]), coords, values, bg)
    assert np.array_equal(p.to_dense(), data)
    assert np.array_equal(p.coords, dense.coords)
    assert np.array_equal(p.payload, dense.payload)
    assert np.array_equal(p.mask, dense.mask) and np.array_equal(p.base, dense.base)
    assert p.resident_bytes == dense.resident_bytes


def test_views_do_not_copy():
    data = sparse_data((20, 30, 40), "uint16", 0, seed=1)
    p = _core.BrickPool.from_dense(data, 0)
    a, b = p.payload, p.payload
    assert a.__array_interface__["data"][0] == b.__array_interface__["data"][0]
    assert not a.flags.writeable and not p.coords.flags.writeable
    del p
    assert np.array_equal(a, b)  # the views keep the pool alive
    empty = _core.BrickPool.from_dense(np.zeros((5, 5, 5), np.float32), 0.0)
    assert empty.brick_count == 0 and empty.payload.shape == (0, 4, 4) and empty.coords.shape == (0, 3)
    assert empty.value_range() == (0.0, 0.0)
    assert empty.resident_bytes == 4  # one top entry
    assert np.array_equal(empty.to_dense(), np.zeros((5, 5, 5), np.float32))


def test_from_bricks_refuses_bad_input():
    v = np.ones((1, 8, 8, 8), np.uint8)
    with pytest.raises(ValueError, match="outside"):
        _core.BrickPool.from_bricks((16, 16, 16), np.array([[2, 0, 0]], np.int32), v, 0)
    with pytest.raises(ValueError, match="outside"):
        _core.BrickPool.from_bricks((16, 16, 16), np.array([[0, -1, 0]], np.int32), v, 0)
    two = np.ones((2, 8, 8, 8), np.uint8)
    with pytest.raises(ValueError, match="twice"):
        _core.BrickPool.from_bricks((16, 16, 16), np.array([[1, 0, 1], [1, 0, 1]], np.int32), two, 0)
    with pytest.raises(ValueError):
        _core.BrickPool.from_bricks((16, 16, 16), np.array([[1, 0, 1]], np.int32), two, 0)
    with pytest.raises(ValueError, match="not a value"):
        _core.BrickPool.from_dense(np.zeros((4, 4, 4), np.uint8), 300)
    with pytest.raises(ValueError, match="not a value"):
        _core.BrickPool.from_dense(np.zeros((4, 4, 4), np.int16), 0.5)
    with pytest.raises(ValueError, match="finite"):
        _core.BrickPool.from_dense(np.zeros((4, 4, 4), np.float32), float("nan"))
    with pytest.raises(ValueError):
        _core.BrickPool.from_dense(np.zeros((4, 4, 4), np.int32), 0)
    # Whole bricks of the background are dropped.
    p = _core.BrickPool.from_bricks((16, 16, 16), np.array([[1, 0, 1]], np.int32), np.zeros((1, 8, 8, 8), np.uint8), 0)
    assert p.brick_count == 0


@pytest.mark.parametrize("dtype", ["uint8", "float32"])
def test_values_at_clamps_like_the_renderers(dtype):
    shape = (65, 3, 257)
    bg = BACKGROUND[dtype]
    data = sparse_data(shape, dtype, bg, seed=5, fill=0.05)
    p = _core.BrickPool.from_dense(data, bg)
    rng = np.random.default_rng(0)
    z, y, x = (rng.integers(-20, n + 20, size=5000) for n in shape)
    want = data[np.clip(z, 0, shape[0] - 1), np.clip(y, 0, shape[1] - 1), np.clip(x, 0, shape[2] - 1)]
    got = p.values_at(z, y, x)
    assert got.dtype == data.dtype and np.array_equal(got, want)
    # Faces, edges and corners: every combination of below, at and beyond each end of each axis.
    near = [np.array([-9, -1, 0, 1, 7, 8, n - 9, n - 8, n - 2, n - 1, n, n + 9]) for n in shape]
    z, y, x = np.meshgrid(*near, indexing="ij")
    got = p.values_at(z, y, x)
    assert got.shape == z.shape
    assert np.array_equal(got, data[np.clip(z, 0, shape[0] - 1), np.clip(y, 0, shape[1] - 1),
                                    np.clip(x, 0, shape[2] - 1)])
    # Scalars, lists and other integer types broadcast as in numpy indexing.
    assert p.values_at(64, 2, 256) == data[64, 2, 256] and p.values_at(64, 2, 256).shape == ()
    assert np.array_equal(p.values_at(np.arange(3, dtype=np.int32)[:, None], [0, 1, 2, 9], np.uint16(5)),
                          data[np.arange(3)[:, None], [0, 1, 2, 2], 5])
    with pytest.raises(TypeError, match="integers"):
        p.values_at(1.5, 0, 0)


def test_huge_box_has_small_tables():
    """4096^3 voxels, two of them not background, far apart: built from bricks, no dense box."""
    n = 4096
    v = np.zeros((2, 8, 8, 8), np.uint8)
    v[0, 0, 0, 0] = 200
    v[1, 7, 7, 7] = 200
    coords = np.array([[0, 0, 0], [511, 511, 511]], np.int32)
    p = _core.BrickPool.from_bricks((n, n, n), coords, v, 0)
    assert p.brick_count == 2
    assert p.table_bytes == 4 * (128 ** 3 + 2 * 64 + 6) + 2 * 5 == expected_table_bytes((n, n, n), coords)
    assert p.sub_brick_count == 2   # one 4^3 sub-brick of each brick holds its voxel
    assert p.resident_bytes == 2 * 64 + p.table_bytes < 9 << 20
    assert p.value_range() == (0.0, 200.0)
    z = np.array([0, n - 1, n + 5, 0, 2048, -3])
    y = np.array([0, n - 1, n + 5, n - 1, 2048, -3])
    x = np.array([0, n - 1, n + 5, 0, 2048, -3])
    assert list(p.values_at(z, y, x)) == [200, 200, 200, 0, 0, 200]
    # The index over it reads only the two bricks' windows.
    rgba = np.zeros((256, 4), np.float32)
    rgba[200, 3] = 1.0
    tf = hyvol.TransferFunction(rgba, (0.0, 255.0))
    cls = _core.Classifier(np.ascontiguousarray(tf.alpha), 0.0, 255.0, "uint8", 0.0, 0.0, index.FLOAT_BINS)
    bricks = _core.BrickSet(p, cls)
    assert bricks.total == 16  # 2^3 voxel cells around each corner voxel
    assert list(bricks.bounds()) == [0, 0, 0, n, n, n]
    assert bricks.count([0, 0, 0, 2, 2, 2]) == 8 and bricks.count([2, 2, 2, n - 2, n - 2, n - 2]) == 0


def test_long_axis_takes_wider_regions():
    """Past 4096 voxels on an axis a region spans more bricks, so the top grid stays <= 128^3."""
    shape = (17, 9, 8200)  # 1025 bricks along x: regions of 16 bricks
    data = np.zeros(shape, np.uint8)
    data[0, 0, 0] = 1
    data[16, 8, 8199] = 2
    data[5, 3, 4100:4110] = 3
    p = _core.BrickPool.from_dense(data, 0)
    assert p.brick_count == 4
    assert p.table_bytes == expected_table_bytes(p.dims, p.coords) == 4 * (65 + 3 * 16 ** 3 + 12) + 4 * 5
    assert np.array_equal(p.to_dense(), data)
    z, y, x = np.meshgrid([0, 5, 16], [0, 3, 8], [0, 4099, 4100, 4109, 4110, 8199, 9000], indexing="ij")
    assert np.array_equal(p.values_at(z, y, x), data[z, y, np.minimum(x, 8199)])
    vol = Volume(data)
    cls = index.classifier(vol, spike_tf(vol, 3))
    same_brickset(_core.BrickSet(data, cls), _core.BrickSet(p, cls), vol.dims, np.random.default_rng(1))
    assert np.array_equal(_core.cell_minmax(p, 16), _core.cell_minmax(data, 16))
    with pytest.raises(ValueError, match="at most 262144 voxels per axis"):
        _core.BrickPool.from_bricks((300000, 8, 8), np.zeros((0, 3), np.int32), np.zeros((0, 8, 8, 8), np.uint8), 0)


# ----- the index from the pool ----------------------------------------------------------------
def _checkerboard():
    """8^3 bricks in a 3-D checkerboard: same-colour bricks touch at edges and corners only."""
    shape = (72, 80, 88)
    rng = np.random.default_rng(4)
    z, y, x = np.meshgrid(*(np.arange(n) // 8 for n in shape), indexing="ij")
    data = np.where((x + y + z) % 2 == 0, rng.integers(1, 256, size=shape), 0).astype(np.uint8)
    return data, 0


def _six_faces():
    data = np.zeros((40, 50, 60), np.uint8)
    rng = np.random.default_rng(5)
    for sl in [np.s_[0], np.s_[-1], np.s_[:, 0], np.s_[:, -1], np.s_[:, :, 0], np.s_[:, :, -1]]:
        data[sl] = rng.integers(100, 256, size=data[sl].shape)
    return data, 0


def _partial_last_brick():
    data = np.zeros((45, 21, 37), np.uint8)
    data[40:, 16:, 32:] = 180   # the corner brick, partial along every axis
    data[44, 20, 36] = 255
    data[44, 3, 5] = 90         # the partial z layer alone
    return data, 0


def _background(dtype, bg):
    rng = np.random.default_rng(6)
    shape = (70, 50, 90)
    data = np.full(shape, bg, dtype=dtype)
    z, y, x = np.meshgrid(*(np.arange(n) for n in shape), indexing="ij")
    for _ in range(6):
        c = [rng.uniform(0, n) for n in shape]
        r = rng.uniform(3, 12)
        inside = (z - c[0]) ** 2 + (y - c[1]) ** 2 + (x - c[2]) ** 2 < r * r
        v = rng.uniform(bg + 20, bg + 200, size=shape) if np.dtype(dtype).kind == "f" else \
            rng.integers(bg + 20, bg + 200, size=shape)
        data[inside] = v[inside].astype(dtype)
    return data, bg


def _mode(data):
    if data.dtype.kind == "f":
        vals, counts = np.unique(data, return_counts=True)
        return float(vals[np.argmax(counts)])
    return float(np.argmax(np.bincount((data.astype(np.int64) - data.min()).ravel())) + int(data.min()))


def _scene(name, data_dir):
    if name in ("bonsai", "aneurism"):
        vol = hyvol.load(data_dir / f"{name}_256x256x256_uint8.raw")
        return vol.data, _mode(vol.data)
    if name == "bonsai-bg255":           # nearly every brick stored
        return hyvol.load(data_dir / "bonsai_256x256x256_uint8.raw").data, 255
    if name == "nbody128":
        data = generate.nbody(128).data
        return data, _mode(data)
    return {"checkerboard": _checkerboard, "six-faces": _six_faces, "partial-last-brick": _partial_last_brick,
            "bg-uint8": lambda: _background(np.uint8, 7), "bg-int16": lambda: _background(np.int16, -1000),
            "bg-float32": lambda: _background(np.float32, 0.5)}[name]()


SCENES = ["bonsai", "aneurism", "bonsai-bg255", "nbody128", "checkerboard", "six-faces", "partial-last-brick",
          "bg-uint8", "bg-int16", "bg-float32"]


def spike_tf(vol, at, entries=256):
    """alpha non-zero in one or two entries: the one holding value `at` (and its neighbour)."""
    lo, hi = vol.value_range
    if hi <= lo:
        hi = lo + 1
    rgba = np.zeros((entries, 4), np.float32)
    rgba[:, :3] = 1
    i = int(np.clip(np.floor((at - lo) / (hi - lo) * entries), 0, entries - 1))
    rgba[i, 3] = 1.0
    rgba[min(i + 1, entries - 1), 3] = 0.5
    return hyvol.TransferFunction(rgba, (lo, hi))


def tfs_for(vol, bg):
    data = vol.data
    off = data[data != data.dtype.type(bg)]
    mid = float(np.median(off)) if off.size else float(bg)
    return {"default": tfmod.default_for(vol), "spike": spike_tf(vol, mid), "opaque-bg": spike_tf(vol, bg)}


def random_boxes(rng, dims, k):
    out = []
    for _ in range(k):
        lo = [int(rng.integers(0, d)) for d in dims]
        hi = [int(rng.integers(l + 1, d + 1)) for l, d in zip(lo, dims)]
        out.append(lo + hi)
    return out


def same_brickset(a, b, dims, rng):
    """a from the dense array, b from the pool: the same answers; b keeps at most a's records."""
    assert list(a.dims) == list(b.dims)
    for k in ("total", "bricks", "mixed_bricks", "full_bricks"):
        assert getattr(a, k) == getattr(b, k), k
    assert list(a.bounds()) == list(b.bounds())
    assert a.records == a.bricks and b.records <= a.records
    ids = b.record_ids()
    assert np.all(np.diff(ids) > 0)
    assert np.array_equal(a.key_ranges()[ids], b.key_ranges())
    # A brick the pool keeps no record of read background alone (one key) in the dense pass.
    others = np.setdiff1d(np.arange(a.bricks), ids)
    rest = a.key_ranges()[others]
    rest = rest[rest[:, 0] >= 0]
    assert np.all(rest[:, 0] == rest[:, 1]) and len(np.unique(rest[:, 0])) <= 1
    for box in random_boxes(rng, dims, 150):
        assert a.count(box) == b.count(box), box
        assert list(a.tight(box)) == list(b.tight(box)), box
    assert np.array_equal(_core.cell_occupied(a, contract.CELL), _core.cell_occupied(b, contract.CELL))
    for fraction, min_volume in ((index.SHALLOW_FRACTION, 1), (0.0, index.DEEP_MIN_VOLUME)):
        ta = _core.build_kdtree(a, fraction, min_volume, 4, 64, True)
        tb = _core.build_kdtree(b, fraction, min_volume, 4, 64, True)
        assert np.array_equal(ta[0], tb[0]) and ta[1] == tb[1]


@pytest.mark.parametrize("scene", SCENES)
def test_index_from_pool_equals_dense(data_dir, scene):
    data, bg = _scene(scene, data_dir)
    vol = Volume(data)
    pool = _core.BrickPool.from_dense(vol.data, bg)
    assert np.array_equal(pool.to_dense(), vol.data)
    mm = _core.cell_minmax(vol.data, contract.CELL)
    assert np.array_equal(_core.cell_minmax(pool, contract.CELL).view(np.uint32), mm.view(np.uint32))
    for cell in (1, 5, 32):
        assert np.array_equal(_core.cell_minmax(pool, cell), _core.cell_minmax(vol.data, cell)), cell
    rng = np.random.default_rng(8)
    tfs = tfs_for(vol, bg)
    previous = None
    for name, tf in tfs.items():
        cls = index.classifier(vol, tf)
        dense = _core.BrickSet(vol.data, cls)
        sparse = _core.BrickSet(pool, cls)
        same_brickset(dense, sparse, vol.dims, rng)
        assert np.array_equal(_core.voxel_cell_mask(pool, cls), _core.voxel_cell_mask(vol.data, cls)), name
        if previous is not None and cls.same_keys(previous[0]):
            # key_ranges of an earlier pass skip bricks unread, in either source.
            kd, kp = previous[1].key_ranges(), previous[2].key_ranges()
            same_brickset(_core.BrickSet(vol.data, cls, kd), _core.BrickSet(pool, cls, kp), vol.dims, rng)
            same_brickset(dense, _core.BrickSet(pool, cls, kp), vol.dims, rng)
        previous = (cls, dense, sparse)
    assert previous[2].total >= 0


def test_classifier_type_must_match_pool():
    pool = _core.BrickPool.from_dense(np.zeros((8, 8, 8), np.uint16), 0)
    cls = index.classifier(Volume(np.zeros((8, 8, 8), np.uint8)), tfmod.from_points(
        [[0, 0, 0, 0, 0], [255, 1, 1, 1, 1]], (0, 255)))
    with pytest.raises(ValueError, match="another voxel type"):
        _core.BrickSet(pool, cls)
    with pytest.raises(ValueError, match="another voxel type"):
        _core.voxel_cell_mask(pool, cls)
