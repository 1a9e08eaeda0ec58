"""NanoVDB (.nvdb) input: the values, placement and grid classes that hyvol.vdb gives, and
damaged files refused in one line.

Warp builds NanoVDB grids on CUDA devices only (Volume.allocate, load_from_numpy), so the grids
here are laid out by ``nano_grid`` from NanoVDB.h's layout, and written to files by Warp
(``Volume.save_to_nvdb``, which runs on the CPU) and by ``write_file``, which lays a file out
as NanoVDB's own writer does (every metadata field, zip chunks, several segments). The
assets in Warp's own tests, written by NanoVDB, stand for files from elsewhere: a zipped,
rotated level set, and int32, Vec3f and index grids.
"""
import os
import struct
import time
import zlib

import numpy as np
import pytest

import hyvol
from conftest import openvdb_or_skip, run_cli
from hyvol import limits, nvdb
from hyvol.errors import BudgetError, HyvolError, VolumeError
from hyvol.vdb import level_set_density
from test_hardening import one_line

VERSION = 32 << 21 | 6 << 10            # NanoVDB 32.6.0
FOG, LEVEL_SET = 2, 1
#: Per numpy type: NanoVDB grid type, root size, the root's background offset, a leaf's
#: value-table offset and a leaf's size (PNanoVDB.h's table of layouts).
LAYOUT = {np.float32: (1, 64, 28, 96, 2144), np.float64: (2, 96, 32, 128, 4224)}
UPPER, LOWER, TILE = 270400, 33856, 32
GRID_NAME, GRID_MAP, GRID_SIZE_AT, GRID_CLASS = 40, 296, 32, 632


def nano_grid(values, lo=(0, 0, 0), matrix=None, translation=(0.0, 0.0, 0.0), name="density", grid_class=FOG,
              background=0.0, active=None, magic=b"NanoVDB1") -> bytes:
    """A NanoVDB grid buffer: ``values`` ``(nz, ny, nx)`` from index ``lo`` (all active unless
    ``active`` says), world = ``matrix @ ijk + translation``; nodes in breadth-first order."""
    values = np.asarray(values)
    kind, root_size, bg_at, leaf_table, leaf_size = LAYOUT[values.dtype.type]
    active = np.ones(values.shape, bool) if active is None else np.asarray(active, bool)
    lo = tuple(int(v) for v in lo)
    hi = tuple(a + n - 1 for a, n in zip(lo, values.shape[::-1]))
    leaves = []
    for ox in range(lo[0] & ~7, hi[0] + 1, 8):
        for oy in range(lo[1] & ~7, hi[1] + 1, 8):
            for oz in range(lo[2] & ~7, hi[2] + 1, 8):
                table = np.full((8, 8, 8), background, values.dtype)     # [x][y][z], z fastest
                mask = np.zeros((8, 8, 8), bool)
                (x0, x1), (y0, y1), (z0, z1) = ((max(o, a), min(o + 8, b + 1)) for o, a, b in
                                                zip((ox, oy, oz), lo, hi))
                box = np.s_[z0 - lo[2]:z1 - lo[2], y0 - lo[1]:y1 - lo[1], x0 - lo[0]:x1 - lo[0]]
                table[x0 - ox:x1 - ox, y0 - oy:y1 - oy, z0 - oz:z1 - oz] = values[box].transpose(2, 1, 0)
                mask[x0 - ox:x1 - ox, y0 - oy:y1 - oy, z0 - oz:z1 - oz] = active[box].transpose(2, 1, 0)
                leaves.append(((ox, oy, oz), table.ravel(), mask.ravel()))
    lowers, uppers = {}, {}
    for i, (o, _, _) in enumerate(leaves):
        slot = ((o[0] & 127) >> 3) << 8 | ((o[1] & 127) >> 3) << 4 | ((o[2] & 127) >> 3)
        lowers.setdefault(tuple(c & ~127 for c in o), []).append((i, slot))
    lower_list = sorted(lowers)
    for i, o in enumerate(lower_list):
        slot = ((o[0] & 4095) >> 7) << 10 | ((o[1] & 4095) >> 7) << 5 | ((o[2] & 4095) >> 7)
        uppers.setdefault(tuple(c & ~4095 for c in o), []).append((i, slot))
    upper_list = sorted(uppers)
    root = 672 + 64
    first_upper = root + root_size + TILE * len(upper_list)
    first_lower = first_upper + UPPER * len(upper_list)
    first_leaf = first_lower + LOWER * len(lower_list)
    size = first_leaf + leaf_size * len(leaves)
    raw = bytearray(size)
    buf = np.frombuffer(raw, np.uint8)

    def internal(at, origin, span, mask_at, table_at, entries, kids, child_at):
        struct.pack_into("<6i", raw, at, *origin, *(c + span - 1 for c in origin))
        np.ndarray((entries,), values.dtype, buf, at + table_at, (8,))[:] = background
        bits = np.zeros(entries, bool)
        offsets = np.ndarray((entries,), "<i8", buf, at + table_at, (8,))
        for child, slot in kids:
            bits[slot] = True
            offsets[slot] = child_at(child) - at
        buf[at + mask_at:at + mask_at + entries // 8] = np.packbits(bits, bitorder="little")

    for i, o in enumerate(upper_list):
        internal(first_upper + i * UPPER, o, 4096, 4128, 8256, 32768, uppers[o], lambda c: first_lower + c * LOWER)
    for i, o in enumerate(lower_list):
        internal(first_lower + i * LOWER, o, 128, 544, 1088, 4096, lowers[o], lambda c: first_leaf + c * leaf_size)
    for i, (o, table, mask) in enumerate(leaves):
        at = first_leaf + i * leaf_size
        struct.pack_into("<3i3B", raw, at, *o, 7, 7, 7)
        buf[at + 16:at + 80] = np.packbits(mask, bitorder="little")
        np.ndarray((512,), values.dtype, buf, at + leaf_table)[:] = table
    ijk = np.argwhere(active.transpose(2, 1, 0)) + lo
    box = (*ijk.min(0), *ijk.max(0)) if len(ijk) else (2**31 - 1,) * 3 + (-2**31,) * 3
    struct.pack_into("<6iI", raw, root, *box, len(upper_list))
    np.ndarray((1,), values.dtype, buf, root + bg_at)[0] = background
    for i, o in enumerate(upper_list):
        key = ((o[0] & 0xFFFFFFFF) >> 12) << 42 | ((o[1] & 0xFFFFFFFF) >> 12) << 21 | ((o[2] & 0xFFFFFFFF) >> 12)
        struct.pack_into("<QqI", raw, root + root_size + i * TILE, key, first_upper + i * UPPER - root, 0)
    struct.pack_into("<4Q3I3IQ", raw, 672, first_leaf - 672 if leaves else 0, first_lower - 672 if lower_list else 0,
                     first_upper - 672 if upper_list else 0, root - 672, len(leaves), len(lower_list),
                     len(upper_list), 0, 0, 0, int(active.sum()))
    m = np.eye(3) if matrix is None else np.asarray(matrix, dtype=np.float64)
    inv, t = np.linalg.inv(m), np.asarray(translation, dtype=np.float64)
    struct.pack_into("<8sQ4IQ256s", raw, 0, magic, 2**64 - 1, VERSION, 2, 0, 1, size, name.encode())
    struct.pack_into("<9f9f3ff9d9d3dd", raw, GRID_MAP, *m.ravel(), *inv.ravel(), *t, 1.0, *m.ravel(), *inv.ravel(),
                     *t, 1.0)
    corners = np.array(np.meshgrid(*zip(lo, hi))).reshape(3, -1)
    world = m @ corners + t[:, None]
    struct.pack_into("<9d2I", raw, 560, *world.min(1), *world.max(1), *np.linalg.norm(m, axis=0), grid_class, kind)
    return bytes(raw)


def file_meta(grid: bytes, codec: int, stored: int) -> bytes:
    """A grid's FileMetaData and name, every field filled as NanoVDB's writer fills it."""
    name = grid[GRID_NAME:GRID_MAP].split(b"\0")[0]
    tree = struct.unpack_from("<4Q3I3IQ", grid, 672)
    box = struct.unpack_from("<6i", grid, 672 + tree[3])
    world, voxel = struct.unpack_from("<6d", grid, 560), struct.unpack_from("<3d", grid, 608)
    grid_class, kind = struct.unpack_from("<2I", grid, GRID_CLASS)
    return struct.pack("<4Q2I6d6i3dI4I3IHHI", len(grid), stored, 0, tree[10], kind, grid_class, *world, *box, *voxel,
                       len(name) + 1, *tree[4:7], 1, 0, 0, 0, codec, 0, VERSION) + name + b"\0"


def write_file(path, *segments, codec=0, magic=b"NanoVDB2"):
    """A .nvdb file as NanoVDB's io::writeGrid lays it out: per segment a header, every grid's
    metadata, then the grids (a zipped one as its length and zlib's stream)."""
    out = b""
    for grids in segments:
        stored = [g if codec == 0 else struct.pack("<Q", len(zlib.compress(g))) + zlib.compress(g) for g in grids]
        out += struct.pack("<8sIHH", magic, VERSION, len(grids), codec)
        out += b"".join(file_meta(g, codec, len(s)) for g, s in zip(grids, stored)) + b"".join(stored)
    path.write_bytes(out)
    return path


@pytest.fixture(scope="module")
def wp():
    from hyvol.rendering.warp_backend import warp
    w = warp()
    if w is None:
        pytest.skip("warp-lang is not installed")
    return w


def warp_save(wp, path, grids, codec="none"):
    """Warp's own .nvdb writer, over one buffer holding ``grids`` one after the other."""
    parts = []
    for i, g in enumerate(grids):
        b = bytearray(g)
        struct.pack_into("<2I", b, 24, i, len(grids))     # grid index and count, as one buffer has them
        parts.append(bytes(b))
    volume = wp.Volume(wp.array(np.frombuffer(b"".join(parts), np.uint8), dtype=wp.uint8, device="cpu"))
    volume.save_to_nvdb(str(path), codec=codec)
    return path


def warp_asset(name):
    import warp
    path = os.path.join(os.path.dirname(warp.__file__), "tests", "assets", name)
    if not os.path.isfile(path):
        pytest.skip(f"this Warp ships no {name}")
    return path


def asset_grid(name) -> bytes:
    """The (zipped) first grid of one of Warp's test assets, unzipped."""
    data = open(warp_asset(name), "rb").read()
    name_size = struct.unpack_from("<I", data, 16 + 136)[0]
    at = 16 + 176 + name_size
    return zlib.decompress(data[at + 8:at + 8 + struct.unpack_from("<Q", data, at)[0]])


def renamed(grid: bytes, name: str) -> bytes:
    b = bytearray(grid)
    b[GRID_NAME:GRID_MAP] = name.encode().ljust(256, b"\0")
    return bytes(b)


def same_volume(a, b, tol=1e-9):
    return (a.data.dtype == b.data.dtype and np.array_equal(a.data, b.data) and a.grid_class == b.grid_class
            and np.allclose(a.spacing, b.spacing, rtol=tol) and np.allclose(a.origin, b.origin, rtol=tol, atol=tol)
            and a.rotation == b.rotation)


RNG = np.random.default_rng(7)
SMALL = RNG.random((5, 6, 7), dtype=np.float32)


# ----- values and placement ---------------------------------------------------------------
def test_smoke_vdb_rewritten_by_warp_loads_voxel_for_voxel(tmp_path, data_dir, wp):
    ov = openvdb_or_skip()
    src = data_dir / "smoke.vdb"
    vol = hyvol.load(src)
    g = ov.read(str(src), vol.name.split(":", 1)[1])
    lo = g.evalActiveVoxelBoundingBox()[0]
    o = np.array(g.transform.indexToWorld((0.0, 0.0, 0.0)))
    m = np.stack([np.array(g.transform.indexToWorld(tuple(float(i == j) for i in range(3)))) - o
                  for j in range(3)], axis=1)
    del g
    grid = nano_grid(vol.data, lo, matrix=m, translation=o)
    for codec in ("none", "zip"):
        path = warp_save(wp, tmp_path / f"smoke_{codec}.nvdb", [grid], codec)
        nv = hyvol.load(path)
        assert nv.name == f"smoke_{codec}:density" and nv.source == str(path) and nv.grid_class == "fog"
        assert nv.data.dtype == np.float32 and nv.data.shape == vol.data.shape
        assert np.array_equal(nv.data, vol.data)
        assert np.allclose(nv.spacing, vol.spacing, rtol=1e-12) and np.allclose(nv.origin, vol.origin, atol=1e-9)
        assert nv.rotation is None and vol.rotation is None


@pytest.mark.parametrize("lo, voxel, t", [
    ((0, 0, 0), 1.0, (0.0, 0.0, 0.0)),
    ((-20, 5, 4090), 2.0, (10.0, -3.0, 0.5)),                 # across two upper nodes, in z
    ((-4100, -9, 130), (0.5, 1.0, 2.0), (0.0, 1e3, -7.25)),   # across x = -4096, anisotropic
])
def test_values_and_placement_of_a_translated_scaled_grid(tmp_path, wp, lo, voxel, t):
    data = RNG.random((11, 13, 17), dtype=np.float32)
    s = np.broadcast_to(np.asarray(voxel, dtype=np.float64), 3)
    path = warp_save(wp, tmp_path / "g.nvdb", [nano_grid(data, lo, matrix=np.diag(s), translation=t)])
    vol = hyvol.load(path)
    assert vol.dims == (17, 13, 11) and vol.data.dtype == np.float32 and np.array_equal(vol.data, data)
    assert vol.spacing == pytest.approx(tuple(s), rel=1e-12)
    # hyvol.vdb's convention: voxel i's value sits at index point i, the centre of the cell
    # [i - 0.5, i + 0.5], so the box's corner is the world point of the first index - 0.5.
    assert vol.origin == pytest.approx(tuple(np.asarray(t) + s * (np.asarray(lo) - 0.5)), rel=1e-12, abs=1e-12)
    assert vol.rotation is None and vol.grid_class == "fog"
    assert hyvol.load(path, spacing=(3, 3, 3)).spacing == (3.0, 3.0, 3.0)


def test_a_rotated_grid_keeps_its_rotation_and_a_sheared_one_is_refused(tmp_path, wp):
    a, b = np.radians(30), np.radians(-50)
    rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, np.cos(b), -np.sin(b)], [0, np.sin(b), np.cos(b)]])
    r, s, lo, t = rz @ rx, np.array([0.5, 0.5, 1.5]), (3, -4, 9), np.array([1.0, 2.0, 3.0])
    path = warp_save(wp, tmp_path / "turned.nvdb", [nano_grid(SMALL, lo, matrix=r @ np.diag(s), translation=t)])
    vol = hyvol.load(path)
    assert np.array_equal(vol.data, SMALL) and vol.spacing == pytest.approx(tuple(s))
    assert np.allclose(vol.rotation, r, atol=1e-12)
    assert np.allclose(vol.origin, t + r @ np.diag(s) @ (np.asarray(lo) - 0.5), atol=1e-12)
    shear = np.array([[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    path = warp_save(wp, tmp_path / "sheared.nvdb", [nano_grid(SMALL, matrix=shear)])
    with pytest.raises(VolumeError, match="shears its voxels"):
        hyvol.load(path)


def test_a_double_grid_reads_as_float64(tmp_path, wp):
    data = RNG.random((4, 9, 10)) * 1e10
    vol = hyvol.load(warp_save(wp, tmp_path / "d.nvdb", [nano_grid(data, (-1, 2, -3))]))
    assert vol.data.dtype == np.float64 and np.array_equal(vol.data, data)


def test_a_level_set_becomes_a_density_as_in_hyvol_vdb(tmp_path, wp):
    n, half = 24, 0.3                        # a sphere of radius 0.8, narrow band 3 voxels of 0.1
    x = (np.arange(n) - n / 2 + 0.5) * 0.1
    phi = np.sqrt(x[:, None, None] ** 2 + x[None, :, None] ** 2 + x[None, None, :] ** 2) - 0.8
    phi = np.clip(phi, -half, half).astype(np.float32)
    band = np.abs(phi) < half
    grid = nano_grid(phi, (-12, -12, -12), matrix=np.eye(3) * 0.1, name="surface", grid_class=LEVEL_SET,
                     background=half, active=band)
    vol = hyvol.load(warp_save(wp, tmp_path / "ball.nvdb", [grid]))
    assert vol.grid_class == "level set" and vol.name == "ball:surface"
    # the box is the narrow band's, one voxel in from the array's edge on every side
    assert vol.dims == (22, 22, 22) and vol.origin == pytest.approx((-1.15, -1.15, -1.15))
    assert np.array_equal(vol.data, level_set_density(phi[1:-1, 1:-1, 1:-1], half))
    assert vol.data[11, 11, 11] == 1.0 and vol.data[0, 0, 0] == 0.0


def test_warps_zipped_rotated_torus_level_set(wp):
    vol = hyvol.load(warp_asset("torus.nvdb"))
    assert vol.name == "torus:surface" and vol.grid_class == "level set" and vol.dims == (21, 11, 21)
    assert vol.spacing == pytest.approx((0.1, 0.1, 0.1)) and vol.rotation is not None
    lo, hi = vol.value_range
    assert lo == 0.0 and 0.5 < hi <= 1.0 and 0 < np.count_nonzero(vol.data) < vol.data.size


def test_bare_grid_buffers_zipped_files_and_segments_read_alike(tmp_path, wp):
    grid = nano_grid(SMALL, (-3, 2, 9), matrix=np.eye(3) * 0.25, translation=(1, 1, 1))
    want = hyvol.load(warp_save(wp, tmp_path / "a.nvdb", [grid]))
    other = nano_grid(SMALL * 2, name="heat")
    (tmp_path / "b.nvdb").write_bytes(grid)                  # NanoVDB 32.6's raw grid file
    write_file(tmp_path / "c.nvdb", [grid])
    write_file(tmp_path / "d.nvdb", [other], [grid], codec=1, magic=b"NanoVDB0")
    warp_save(wp, tmp_path / "e.nvdb", [other, grid], codec="zip")
    for name in "bcde":
        vol = hyvol.load(tmp_path / f"{name}.nvdb", grid="density")
        assert same_volume(vol, want), name
    assert nvdb.grids(tmp_path / "d.nvdb") == [("heat", "float"), ("density", "float")]


def test_the_first_float_grid_is_the_default_and_names_pick_others(tmp_path, wp):
    vec = renamed(asset_grid("test_vec_grid.nvdb"), "velocity")
    path = write_file(tmp_path / "three.nvdb", [vec, nano_grid(SMALL), nano_grid(SMALL * 3, name="heat")])
    assert hyvol.load(path).name == "three:density"
    assert np.array_equal(hyvol.load(path, grid="heat").data, SMALL * 3)
    with pytest.raises(VolumeError, match=r"holds Vec3f values, which hyvol cannot render") as e:
        hyvol.load(path, grid="velocity")
    with pytest.raises(VolumeError, match=r"'smoke' does not exist .* velocity \(Vec3f\), density \(float\), "
                                          r"heat \(float\)") as e:
        hyvol.io.load(path, grid="smoke")
    assert "\n" not in str(e.value)


@pytest.mark.parametrize("asset, kind", [("test_vec_grid.nvdb", "Vec3f"), ("test_int32_grid.nvdb", "int32"),
                                         ("test_index_grid.nvdb", "OnIndex")])
def test_grids_of_other_types_are_refused_naming_the_type(asset, kind):
    rc, _, err = run_cli("info", warp_asset(asset), timeout=60)
    assert rc == 2 and f"({kind})" in one_line(err) and "hyvol reads float and double grids" in err


@pytest.mark.parametrize("kind", [9, 13, 14, 15, 16])       # Half, Float4, Float8, Float16, FloatN
def test_quantized_float_grids_are_refused_naming_the_type(tmp_path, kind):
    grid = bytearray(nano_grid(SMALL))
    struct.pack_into("<I", grid, GRID_CLASS + 4, kind)
    with pytest.raises(VolumeError, match=rf"\(({nvdb.TYPES[kind]})\); hyvol reads float and double grids"):
        hyvol.load(write_file(tmp_path / "q.nvdb", [bytes(grid)]))


def test_an_empty_grid_is_refused(tmp_path, wp):
    for i, grid in enumerate([nano_grid(np.zeros((0, 0, 0), np.float32)),
                              nano_grid(SMALL, active=np.zeros(SMALL.shape, bool))]):
        with pytest.raises(VolumeError, match="has no active voxels"):
            hyvol.load(warp_save(wp, tmp_path / f"empty{i}.nvdb", [grid]))


# ----- the command line and the renderers ---------------------------------------------------
def test_cli_info_reads_an_nvdb(tmp_path, wp):
    path = warp_save(wp, tmp_path / "g.nvdb", [nano_grid(SMALL, (-3, 2, 9), matrix=np.eye(3) * 2.0)])
    rc, out, err = run_cli("info", path, timeout=60)
    assert rc == 0, err
    assert "dims        7 x 6 x 5" in out and "spacing     2 x 2 x 2" in out and "origin      -7, 3, 17" in out


def test_hybrid_pc_renders_an_nvdb_exactly_as_naive(tmp_path, wp):
    gen = hyvol.generate.nbody(40, seed=3)           # uint8; NanoVDB's float grids hold float32
    src = hyvol.Volume(gen.data.astype(np.float32), spacing=gen.spacing)
    path = warp_save(wp, tmp_path / "nbody.nvdb", [nano_grid(src.data, (100, -50, 7))])
    vol = hyvol.load(path)
    assert np.array_equal(vol.data, src.data) and vol.spacing == src.spacing
    tf = hyvol.tf.default_for(vol)
    cam = hyvol.Camera.orbit(vol, width=24, height=20)
    naive, _, nc = hyvol.render(vol, tf, cam, method="naive", backend="cpu", counters=True)
    img, _, c = hyvol.Renderer(vol, tf, "hybrid-pc", backend="cpu").render(cam, counters=True)
    assert naive[..., 3].max() > 0.01, "the scene must show the volume"
    assert np.abs(img - naive).max() <= 1e-5 and np.array_equal(c["nonempty"], nc["nonempty"])
    same, _, _ = hyvol.render(src, tf, cam, method="naive", backend="cpu")
    assert np.array_equal(same, naive)


def test_the_dense_box_is_checked_against_the_budget(tmp_path, wp):
    path = warp_save(wp, tmp_path / "g.nvdb", [nano_grid(SMALL)])
    with limits.overridden(max_host_bytes=SMALL.nbytes - 1), pytest.raises(BudgetError) as e:
        hyvol.load(path)
    assert f"{SMALL.nbytes / 2**30:.3g} GiB" in str(e.value) and f"{(SMALL.nbytes - 1) / 2**30:.3g} GiB" in str(e.value)
    with limits.overridden(max_host_bytes=SMALL.nbytes):
        hyvol.load(path)
    # NanoVDB's own files list the box in their metadata: refused before the grid is read
    path = write_file(tmp_path / "n.nvdb", [nano_grid(SMALL)])
    with limits.overridden(max_host_bytes=SMALL.nbytes - 1), pytest.raises(BudgetError):
        nvdb.load(path)
    path = warp_save(wp, tmp_path / "h.nvdb", [nano_grid(RNG.random((8, 12, 16), dtype=np.float32))])
    rc, _, err = run_cli("info", path, "--max-memory", "1K", timeout=60)
    assert rc == 2 and "spans 16x12x8 voxels" in one_line(err) and "--max-memory" in err


# ----- damaged files ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def good(tmp_path_factory, wp):
    """An uncompressed and a zipped file as Warp writes them, and one as NanoVDB does."""
    d = tmp_path_factory.mktemp("nvdb")
    grid = nano_grid(SMALL, (-3, 2, 9), matrix=np.eye(3) * 0.5, translation=(1, 2, 3))
    return {"warp": warp_save(wp, d / "w.nvdb", [grid]), "zip": warp_save(wp, d / "z.nvdb", [grid], "zip"),
            "nanovdb": write_file(d / "n.nvdb", [grid])}


def damaged(src, dst, cut=None, at=None, value=None):
    data = bytearray(src.read_bytes())
    if at is not None:
        data[at:at + len(value)] = value
    dst.write_bytes(bytes(data[:cut]))
    return dst


META = 16                         # where the first grid's metadata starts
GRID = META + 176 + len(b"density\0")
CASES = {
    "empty": ("warp", 0, None, None),
    "cut in the header": ("warp", 11, None, None),
    "cut in the metadata": ("warp", META + 100, None, None),
    "cut in the name": ("warp", GRID - 3, None, None),
    "cut after the metadata": ("warp", GRID, None, None),
    "cut in the grid header": ("warp", GRID + 300, None, None),
    "cut in the tree": ("warp", GRID + 5000, None, None),
    "one byte short": ("warp", -1, None, None),
    "cut in the zip stream": ("zip", -40, None, None),
    "magic": ("warp", None, 0, b"X"),
    "version": ("warp", None, 11, b"\x0f"),
    "grid count": ("warp", None, 12, b"\xff\xff"),
    "codec": ("warp", None, 14, b"\x07"),
    "grid size": ("warp", None, META, struct.pack("<Q", 1 << 60)),
    "stored size": ("nanovdb", None, META + 8, b"\x01"),
    "grid type": ("nanovdb", None, META + 32, b"\x02"),
    "name size": ("warp", None, META + 136, struct.pack("<I", 0x7FFFFFFF)),
    "zip chunk size": ("zip", None, GRID, struct.pack("<Q", 1 << 40)),
    "zip stream": ("zip", None, GRID + 20, b"\x00" * 8),
    "grid magic": ("warp", None, GRID + 3, b"!"),
    "grid's own size": ("warp", None, GRID + GRID_SIZE_AT, b"\x01"),
    "map": ("warp", None, GRID + GRID_MAP + 88 + 7, b"\x7f"),
    "root offset": ("warp", None, GRID + 672 + 24, b"\x60"),
    "leaf count": ("warp", None, GRID + 672 + 32, b"\x09"),
    "voxel count": ("nanovdb", None, GRID + 672 + 56, b"\x07"),
}


@pytest.mark.parametrize("case", CASES)
def test_a_damaged_file_is_refused_in_one_line_and_at_once(tmp_path, good, case):
    kind, cut, at, value = CASES[case]
    path = damaged(good[kind], tmp_path / "bad.nvdb", cut, at, value)
    t0 = time.perf_counter()
    rc, out, err = run_cli("info", path, timeout=60)
    assert rc == 2 and not out, err
    line = one_line(err)
    assert str(path) in line
    assert time.perf_counter() - t0 < 20


def test_a_blosc_file_and_another_version_are_refused(tmp_path, good):
    blosc = damaged(good["nanovdb"], tmp_path / "blosc.nvdb", at=14, value=b"\x02")
    with pytest.raises(VolumeError, match="compressed with Blosc, which hyvol does not read"):
        hyvol.load(blosc)
    old = damaged(good["warp"], tmp_path / "old.nvdb", at=8, value=struct.pack("<I", 29 << 21 | 3 << 10))
    with pytest.raises(VolumeError, match=r"is damaged or of another NanoVDB: its header says version 29\.3\.0 "
                                          r"\(hyvol reads version 32\.x\)"):
        hyvol.load(old)


@pytest.mark.parametrize("kind", ["warp", "nanovdb"])
def test_every_byte_of_the_frame_flipped_is_refused_or_harmless(tmp_path, good, kind):
    """Each byte of the file header, the metadata, the grid and tree headers and (NanoVDB's
    file, whose metadata repeats the bounding box) the root, with one bit flipped (bit
    ``byte % 8``: the top bit of each 8-byte field's last byte, the lowest of its first): the
    result is a one-line error or the very volume of the intact file, never another.
    The grid's map is stored in float and in double, so a flip in it shows down to float
    precision: placement is compared that closely."""
    src = good[kind].read_bytes()
    want = nvdb.load(good[kind])
    end = GRID + 672 + 64 + (64 if kind == "nanovdb" else 0)
    name_padding = range(GRID + GRID_NAME + 16, GRID + GRID_MAP)     # zeros past the name's end
    refused = tried = 0
    for at in (a for a in range(end) if a not in name_padding):
        data = bytearray(src)
        data[at] ^= 1 << (at % 8)
        path = tmp_path / f"flip{kind}.nvdb"
        path.write_bytes(bytes(data))
        tried += 1
        try:
            vol = nvdb.load(path)
        except HyvolError as e:         # a box grown past the memory budget is refused as such
            assert "\n" not in str(e), at
            refused += 1
            continue
        assert same_volume(vol, want, tol=1e-5), f"byte {at} ^ {1 << (at % 8):#x} gave another volume"
    assert refused > tried // 4, (refused, tried)       # most fields matter; the rest are unread
