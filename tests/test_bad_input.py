"""Bad volumes: each gives one VolumeError line from the API and, through `hyvol info`,
exit 2 with one stderr line and no traceback, leaving the input file untouched."""
import os
import re
import subprocess
import sys

import numpy as np
import pytest

from conftest import openvdb_or_skip, run_cli
from hyvol import io
from hyvol.errors import VolumeError


# Each maker writes its bad input into a folder and returns (path, extra CLI args, API kwargs).
def raw_short(d):
    p = d / "short_4x4x4_uint8.raw"
    p.write_bytes(bytes(63))
    return p, [], {}


def raw_long_for_type(d):
    p = d / "wide_4x4x4_uint16.raw"
    p.write_bytes(bytes(64))
    return p, [], {}


def raw_unknown_type(d):
    p = d / "odd_4x4x4_uint32.raw"
    p.write_bytes(bytes(256))
    return p, [], {}


def raw_unknown_type_flag(d):
    p = d / "plain.raw"
    p.write_bytes(bytes(64))
    return p, ["--dims", "4,4,4", "--dtype", "complex64"], {"dims": (4, 4, 4), "dtype": "complex64"}


def raw_zero_dims(d):
    p = d / "flat_0x4x4_uint8.raw"
    p.write_bytes(b"")
    return p, [], {}


def raw_negative_dims(d):
    p = d / "plain.raw"
    p.write_bytes(bytes(64))
    return p, ["--dims=-4,4,4", "--dtype", "uint8"], {"dims": (-4, 4, 4), "dtype": "uint8"}


def raw_nan(d):
    a = np.ones((4, 4, 4), "<f4")
    a[1, 2, 3] = np.nan
    a[0, 0, 0] = np.inf
    p = d / "wet_4x4x4_float32.raw"
    a.tofile(p)
    return p, [], {}


def npy_inf(d):
    a = np.zeros((3, 3, 3))
    a[2, 2, 2] = -np.inf
    p = d / "hot.npy"
    np.save(p, a)
    return p, [], {}


def npy_not_3d(d):
    p = d / "flat.npy"
    np.save(p, np.zeros((4, 4), np.uint8))
    return p, [], {}


def npy_bad_type(d):
    p = d / "ints.npy"
    np.save(p, np.zeros((2, 2, 2), np.int32))
    return p, [], {}


def npy_garbage(d):
    p = d / "junk.npy"
    p.write_bytes(b"this is not an npy file at all")
    return p, [], {}


def missing_file(d):
    return d / "nowhere_8x8x8_uint8.raw", [], {}


def directory(d):
    p = d / "folder_8x8x8_uint8.raw"
    p.mkdir()
    return p, [], {}


def unknown_suffix(d):
    p = d / "volume.nrrd"
    p.write_bytes(bytes(16))
    return p, [], {}


def vdb_no_float_grid(d):
    ov = openvdb_or_skip()
    pts = ov.PointDataGrid()        # points, not values on voxels: nothing hyvol reads or converts
    pts.name = "points"
    p = d / "points.vdb"
    ov.write(str(p), grids=[pts])
    return p, [], {}


def vdb_unknown_grid(d):
    ov = openvdb_or_skip()
    grids = []
    for name in ("density", "heat"):
        g = ov.FloatGrid()
        g.name = name
        g.getAccessor().setValueOn((0, 0, 0), 1.0)
        grids.append(g)
    p = d / "two.vdb"
    ov.write(str(p), grids=grids)
    return p, ["--grid", "smoke"], {"grid": "smoke"}


def vdb_empty(d):
    ov = openvdb_or_skip()
    g = ov.FloatGrid()
    g.name = "density"
    p = d / "empty.vdb"
    ov.write(str(p), grids=[g])
    return p, [], {}


def vdb_garbage(d):
    p = d / "broken.vdb"
    p.write_bytes(b"\x00" * 64)
    return p, [], {}


def raw_with_grid_flag(d):
    p = d / "cube_2x2x2_uint8.raw"
    p.write_bytes(bytes(8))
    return p, ["--grid", "density"], {"grid": "density"}


CASES = {
    raw_short: r"has 63 bytes but 4x4x4 uint8 needs 64 bytes",
    raw_long_for_type: r"has 64 bytes but 4x4x4 uint16 needs 128 bytes",
    raw_unknown_type: r"unknown voxel type 'uint32'",
    raw_unknown_type_flag: r"unknown voxel type 'complex64'",
    raw_zero_dims: r"must be positive, got 0x4x4",
    raw_negative_dims: r"must be positive, got -4x4x4",
    raw_nan: r"2 NaN or infinite values",
    npy_inf: r"1 NaN or infinite values",
    npy_not_3d: r"must hold a 3-D array.*\(4, 4\)",
    npy_bad_type: r"holds int32 voxels",
    npy_garbage: r"is not a readable \.npy array",
    missing_file: r"volume file not found",
    directory: r"is a directory, not a volume file",
    unknown_suffix: r"unknown volume file type '\.nrrd'",
    vdb_no_float_grid: r"has no grid hyvol can render \(it holds points \(ptdataidx32\); hyvol reads float, ",
    vdb_unknown_grid: r"grid 'smoke' does not exist .*\(grids it can: density \(float\), heat \(float\)\)",
    vdb_empty: r"grid 'density' .* has no active voxels",
    vdb_garbage: r"cannot read VDB file",
    raw_with_grid_flag: r"--grid do not apply to raw files",
}


def _snapshot(path):
    if path.is_file():
        return path.read_bytes(), path.stat().st_mtime_ns
    return None, path.exists()


@pytest.mark.parametrize("make", list(CASES), ids=lambda f: f.__name__)
def test_bad_volume_api_and_cli(tmp_path, make):
    path, cli_args, kwargs = make(tmp_path)
    before = _snapshot(path)
    with pytest.raises(VolumeError, match=CASES[make]) as err:
        io.load(path, **kwargs)
    assert "\n" not in str(err.value)
    rc, out, stderr = run_cli("info", path, *cli_args)
    assert rc == 2, (out, stderr)
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in stderr, stderr
    assert lines[0].startswith("hyvol: error: ")
    assert re.search(CASES[make], lines[0]), lines[0]
    assert _snapshot(path) == before


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root reads any file")
def test_unreadable_file(tmp_path):
    p = tmp_path / "locked_2x2x2_uint8.raw"
    p.write_bytes(bytes(8))
    p.chmod(0)
    try:
        with pytest.raises(VolumeError, match="cannot read"):
            io.load(p)
        rc, _, stderr = run_cli("info", p)
        assert rc == 2 and len(stderr.strip().splitlines()) == 1
    finally:
        p.chmod(0o644)


@pytest.mark.parametrize("name, pattern", [
    ("gen:galaxy:64", r"unknown generated volume 'galaxy'"),
    ("gen:nbody:0", r"size of 'gen:nbody:0' must be positive"),
    ("gen:nbody:-8", r"size of 'gen:nbody:-8' must be positive"),
    ("gen:nbody:big", r"must be integers"),
    ("gen:nbody:64:-1", r"seed .* must be 0 or more"),
    ("gen:nbody:9999", r"must be 8 to 4096 voxels per axis"),
    ("gen:", r"gen:KIND\[:N\[:SEED\]\]"),
])
def test_bad_generated_names(name, pattern):
    with pytest.raises(VolumeError, match=pattern):
        io.load(name)
    rc, _, stderr = run_cli("info", name)
    assert rc == 2 and len(stderr.strip().splitlines()) == 1 and "Traceback" not in stderr
    assert re.search(pattern, stderr), stderr


def test_vdb_without_openvdb_module_through_cli(tmp_path, data_dir):
    # A host without bpy (the GPU machine) still answers with one line.
    code = ("import sys; sys.modules.update(openvdb=None, pyopenvdb=None, bpy=None)\n"
            "from hyvol.cli import main; sys.exit(main(sys.argv[1:]))")
    p = subprocess.run([sys.executable, "-c", code, "info", str(data_dir / "smoke.vdb")],
                       capture_output=True, text=True)
    assert p.returncode == 2
    assert p.stderr.strip().splitlines() == [
        "hyvol: error: reading .vdb files needs OpenVDB's Python module: install the bpy wheel "
        "(pip install bpy) or run inside Blender"]
