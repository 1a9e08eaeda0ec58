"""Volume loading: raw and .npy files (read once, byte-exact), OpenVDB grids against
OpenVDB's own accessors, generated-volume names, and the engine never importing bpy."""
import os
import subprocess
import sys

import numpy as np
import pytest

from conftest import run_cli
from hyvol import generate, io, tf
from hyvol.errors import VolumeError
from hyvol.volume import DTYPES


# ----- raw ------------------------------------------------------------------------------------
def test_raw_from_name_is_read_once_read_only_and_byte_exact(data_dir):
    path = data_dir / "bonsai_256x256x256_uint8.raw"
    vol = io.load(path)
    assert vol.dims == (256, 256, 256) and vol.dtype == "uint8"
    assert vol.name == "bonsai" and vol.source == str(path) and vol.spacing == (1.0, 1.0, 1.0)
    # In memory, not mapped: a mapped file that shrinks under the reader kills it (SIGBUS).
    assert not isinstance(vol.data, np.memmap) and not isinstance(vol.data.base, np.memmap)
    assert not vol.data.flags.writeable
    raw = np.fromfile(path, np.uint8)
    assert np.array_equal(vol.data.ravel(), raw)
    assert vol.value_range == (float(raw.min()), float(raw.max()))


def test_a_raw_file_that_shrinks_while_read_is_refused(tmp_path, monkeypatch):
    path = tmp_path / "cut_8x8x8_uint8.raw"
    path.write_bytes(bytes(300))                 # shorter than it was when its size was taken
    monkeypatch.setattr(io.os.path, "getsize", lambda p: 512)
    with pytest.raises(VolumeError, match="changed while it was read: 300 of 512 bytes"):
        io.load(path)


@pytest.mark.parametrize("dtype", list(DTYPES))
def test_raw_types_are_little_endian_x_fastest(tmp_path, dtype):
    nx, ny, nz = 5, 3, 4
    rng = np.random.default_rng(1)
    arr = (rng.random((nz, ny, nx)) * 100).astype(DTYPES[dtype])
    path = tmp_path / f"blob_{nx}x{ny}x{nz}_{dtype}.raw"
    arr.astype(np.dtype(DTYPES[dtype]).newbyteorder("<")).tofile(path)
    vol = io.load(path)
    assert vol.dims == (nx, ny, nz) and vol.dtype == dtype and vol.name == "blob"
    assert np.array_equal(vol.data, arr)
    # voxel (i, j, k) is data[k, j, i]: x varies fastest in the file
    i, j, k = 4, 1, 2
    raw = np.fromfile(path, np.dtype(DTYPES[dtype]).newbyteorder("<"))
    assert vol.data[k, j, i] == raw[(k * ny + j) * nx + i]


def test_explicit_dims_and_type_win_over_the_name(tmp_path):
    arr = np.arange(2 * 4 * 8, dtype="<u2").reshape(8, 4, 2)
    path = tmp_path / "thing_9x9x9_uint8.raw"
    arr.tofile(path)
    vol = io.load(path, dims=(2, 4, 8), dtype="uint16", spacing=(0.5, 1, 2))
    assert vol.dims == (2, 4, 8) and vol.dtype == "uint16" and vol.spacing == (0.5, 1.0, 2.0)
    assert np.array_equal(vol.data, arr)
    plain = tmp_path / "plain.raw"
    arr.tofile(plain)
    assert np.array_equal(io.load(plain, dims=(2, 4, 8), dtype="uint16").data, arr)
    with pytest.raises(VolumeError, match="cannot tell the dims and type"):
        io.load(plain)


def test_raw_cli_flags(tmp_path):
    arr = np.arange(2 * 4 * 8, dtype="<u2").reshape(8, 4, 2)
    path = tmp_path / "plain.raw"
    arr.tofile(path)
    rc, out, err = run_cli("info", path, "--dims", "2,4,8", "--dtype", "uint16", "--spacing", "1,1,3")
    assert rc == 0, err
    assert "2 x 4 x 8" in out and "uint16" in out and "1 x 1 x 3" in out and f"[0, {arr.max()}]" in out


# ----- npy ------------------------------------------------------------------------------------
def test_npy_is_read_once_and_read_only(tmp_path):
    arr = np.random.default_rng(2).random((6, 5, 4)).astype(np.float32)
    np.save(tmp_path / "cloud.npy", arr)
    vol = io.load(tmp_path / "cloud.npy")
    assert vol.dims == (4, 5, 6) and vol.dtype == "float32" and vol.name == "cloud"
    assert not isinstance(vol.data, np.memmap) and not vol.data.flags.writeable
    assert np.array_equal(vol.data, arr)


def test_npy_in_another_byte_order_is_stored_native(tmp_path):
    arr = np.arange(60, dtype=">f4").reshape(3, 4, 5)
    np.save(tmp_path / "big.npy", arr)
    vol = io.load(tmp_path / "big.npy")
    assert vol.data.dtype.isnative and vol.dtype == "float32" and np.array_equal(vol.data, arr)


def test_npy_in_fortran_order_keeps_its_values(tmp_path):
    arr = np.asfortranarray(np.arange(60, dtype=np.int16).reshape(3, 4, 5))
    np.save(tmp_path / "f.npy", arr)
    vol = io.load(tmp_path / "f.npy")
    assert vol.data.flags.c_contiguous and np.array_equal(vol.data, arr)


# ----- VDB ------------------------------------------------------------------------------------
def test_smoke_vdb_against_openvdb(data_dir, ov):
    path = data_dir / "smoke.vdb"
    from hyvol import vdb
    assert ("density", "float") in vdb.grids(path)
    vol = io.load(path)
    assert vol.dims == (111, 222, 112) and vol.dtype == "float32"
    grid = ov.read(str(path), "density")
    assert np.count_nonzero(vol.data != grid.background) == grid.activeVoxelCount() == 1049275
    lo, hi = grid.evalActiveVoxelBoundingBox()
    acc = grid.getConstAccessor()
    rng = np.random.default_rng(0)
    nz_idx = np.argwhere(vol.data != 0)
    picks = list(nz_idx[rng.choice(len(nz_idx), 20, replace=False)]) + [np.array([0, 0, 0]), np.array([111, 221, 110])]
    for k, j, i in picks:
        ijk = (int(i) + lo[0], int(j) + lo[1], int(k) + lo[2])
        assert vol.data[k, j, i] == np.float32(acc.getValue(ijk))
    vs = grid.transform.voxelSize()
    assert vol.spacing == pytest.approx(tuple(vs))
    # OpenVDB's values sit at index points: voxel i is the cell [i - 0.5, i + 0.5], its
    # centre (where hyvol puts the value) index i.
    assert vol.origin == pytest.approx(tuple(grid.transform.indexToWorld(tuple(a - 0.5 for a in lo))))
    far = np.array(vol.origin) + np.array(vol.extent)
    assert far == pytest.approx(np.array(grid.transform.indexToWorld(tuple(h + 0.5 for h in hi))))
    centre = np.array(vol.origin) + 0.5 * np.array(vol.spacing)
    assert centre == pytest.approx(np.array(grid.transform.indexToWorld(lo)))
    assert vol.rotation is None and vol.grid_class == "fog"


def _write_vdb(ov, path, grids):
    ov.write(str(path), grids=grids)


def test_vdb_grid_choice_and_values(tmp_path, ov):
    vel = ov.Vec3SGrid()
    vel.name = "a_velocity"
    vel.getAccessor().setValueOn((0, 0, 0), (1.0, 2.0, 3.0))
    dens = ov.FloatGrid()
    dens.name = "b_density"
    cells = {(3, 4, 5): 1.5, (6, 4, 5): 2.0, (3, 9, 7): 0.25}
    for ijk, v in cells.items():
        dens.getAccessor().setValueOn(ijk, v)
    dens.transform = ov.createLinearTransform(voxelSize=0.5)
    temp = ov.DoubleGrid()
    temp.name = "c_temperature"
    temp.getAccessor().setValueOn((-2, 0, 1), 300.0)
    path = tmp_path / "multi.vdb"
    _write_vdb(ov, path, [vel, dens, temp])
    del vel, dens, temp

    vol = io.load(path)  # default: the first float grid
    assert vol.name == "multi:b_density" and vol.dtype == "float32"
    assert vol.dims == (4, 6, 3)  # bbox (3,4,5)-(6,9,7)
    assert vol.spacing == (0.5, 0.5, 0.5) and vol.origin == pytest.approx((1.25, 1.75, 2.25))
    for (i, j, k), v in cells.items():
        assert vol.data[k - 5, j - 4, i - 3] == v
    assert np.count_nonzero(vol.data) == len(cells)

    t = io.load(path, grid="c_temperature")
    assert t.dtype == "float64" and t.dims == (1, 1, 1) and t.data[0, 0, 0] == 300.0
    assert t.origin == pytest.approx((-2.5, -0.5, 0.5))
    assert io.load(path, spacing=(2, 2, 2)).spacing == (2.0, 2.0, 2.0)


def test_vdb_cli_info_and_grid_flag(data_dir):
    rc, out, err = run_cli("info", data_dir / "smoke.vdb", "--grid", "density")
    assert rc == 0, err
    assert "111 x 222 x 112" in out and "float32" in out


def test_missing_openvdb_module_is_a_clear_error(monkeypatch, tmp_path):
    for name in ("openvdb", "pyopenvdb", "bpy"):
        monkeypatch.setitem(sys.modules, name, None)
    (tmp_path / "x.vdb").write_bytes(b"not really")
    with pytest.raises(VolumeError, match="needs OpenVDB's Python module"):
        io.load(tmp_path / "x.vdb")


# ----- generated ------------------------------------------------------------------------------
def test_gen_names_load_generated_volumes():
    vol = io.load("gen:nbody:64:3")
    assert vol.data.tobytes() == generate.nbody(64, 3).data.tobytes()
    assert vol.name == "nbody-64-s3" and vol.source == "gen:nbody:64:3"
    assert io.load("gen:box").dims == (256, 256, 256)
    assert io.parse_gen("gen:holes:32") == ("holes", 32, 0)
    assert io.load("gen:sphere-shell:32", spacing=(1, 2, 3)).spacing == (1.0, 2.0, 3.0)


def test_info_on_generated_nbody():
    rc, out, err = run_cli("info", "gen:nbody:256")
    assert rc == 0, err
    vol = generate.nbody(256)
    frac = tf.default_for(vol).nonempty_fraction(vol.data)
    assert "nbody-256" in out and "256 x 256 x 256" in out and "sparse-simulation" in out
    assert f"{100 * frac:.4f} %" in out and 0.1 <= 100 * frac <= 0.2


def test_engine_does_not_import_bpy(data_dir):
    code = ("import sys, hyvol, hyvol.io, hyvol.generate, hyvol.vdb, hyvol.cli\n"
            f"v = hyvol.io.load({str(data_dir / 'bonsai_256x256x256_uint8.raw')!r}); v.value_range\n"
            "hyvol.io.load('gen:nbody:64')\n"
            "assert 'bpy' not in sys.modules and 'openvdb' not in sys.modules, 'imported'\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
