"""VDB grid classes, value types and transforms as hyvol reads them (hyvol.vdb)."""
import math

import numpy as np
import pytest

import hyvol
from hyvol.errors import VolumeError

from conftest import one_line, run_cli


def _write(ov, path, *grids):
    ov.write(str(path), grids=list(grids))


def test_a_level_set_reads_as_a_density_that_is_half_on_its_surface(tmp_path, ov):
    ls = ov.createLevelSetSphere(radius=10.0, center=(0.0, 0.0, 0.0), voxelSize=1.0, halfWidth=3.0)
    ls.name = "surface"
    _write(ov, tmp_path / "sphere.vdb", ls)
    vol = hyvol.load(tmp_path / "sphere.vdb")
    assert vol.grid_class == "level set" and vol.dtype == "float32"
    assert vol.data.min() == 0.0 and vol.data.max() == 1.0
    # every voxel's density follows its distance to the sphere: 0.5 - d / (2 * half width)
    # OpenVDB samples voxel i's distance at index point i, the centre of hyvol's voxel
    nz, ny, nx = vol.data.shape
    z, y, x = np.meshgrid(*(np.arange(n) + 0.5 + o for n, o in zip((nz, ny, nx), vol.origin[::-1])), indexing="ij")
    d = np.sqrt(x ** 2 + y ** 2 + z ** 2) - 10.0
    band = np.abs(d) < 2.0
    expect = np.clip(0.5 - d / 6.0, 0.0, 1.0)
    assert np.abs(vol.data[band] - expect[band]).max() < 0.06
    assert vol.data[d < -4].min() == 1.0 and vol.data[d > 4].max() == 0.0   # inside full, outside empty


def test_vector_grids_read_as_their_length_and_integer_grids_as_float32(tmp_path, ov):
    vel = ov.Vec3SGrid()
    vel.name = "velocity"
    vel.getAccessor().setValueOn((1, 2, 3), (3.0, 4.0, 12.0))
    vel.getAccessor().setValueOn((2, 2, 3), (0.0, -1.0, 0.0))
    ids = ov.Int32Grid()
    ids.name = "label"
    ids.getAccessor().setValueOn((0, 0, 0), 7)
    ids.getAccessor().setValueOn((0, 0, 4), -2)
    _write(ov, tmp_path / "mixed.vdb", vel, ids)
    _write(ov, tmp_path / "vel.vdb", vel)
    assert hyvol.load(tmp_path / "vel.vdb").name == "vel:velocity"     # no float grid: one that converts
    v = hyvol.load(tmp_path / "mixed.vdb", grid="velocity")
    assert v.dtype == "float32" and v.dims == (2, 1, 1)
    assert v.data[0, 0, 0] == 13.0 and v.data[0, 0, 1] == 1.0
    i = hyvol.load(tmp_path / "mixed.vdb", grid="label")
    assert i.dtype == "float32" and i.dims == (1, 1, 5)
    assert i.data[0, 0, 0] == 7.0 and i.data[4, 0, 0] == -2.0 and np.count_nonzero(i.data) == 2


def test_a_grid_hyvol_cannot_render_is_named_in_one_line(tmp_path, ov):
    g = ov.FloatGrid()
    g.name = "density"
    g.getAccessor().setValueOn((0, 0, 0), 1.0)
    _write(ov, tmp_path / "one.vdb", g)
    rc, _, err = run_cli("info", tmp_path / "one.vdb", "--grid", "temperature")
    assert rc == 2 and "VDB grid 'temperature' does not exist" in one_line(err) and "density (float)" in err


def test_a_rotated_transform_becomes_the_volumes_rotation(tmp_path, ov):
    g = ov.FloatGrid()
    g.name = "density"
    acc = g.getAccessor()
    for ijk in ((0, 0, 0), (3, 0, 0), (0, 1, 0), (0, 0, 2)):
        acc.setValueOn(ijk, 1.0)
    xf = ov.createLinearTransform(voxelSize=0.5)
    xf.postRotate(math.radians(30.0), ov.Axis.Z)
    xf.postTranslate((1.0, 2.0, 3.0))
    g.transform = xf
    _write(ov, tmp_path / "turned.vdb", g)
    vol = hyvol.load(tmp_path / "turned.vdb")
    r = np.asarray(vol.rotation)
    assert vol.spacing == pytest.approx((0.5, 0.5, 0.5))
    # every corner of the box lands where OpenVDB puts that index point
    back = ov.read(str(tmp_path / "turned.vdb"), "density").transform
    for corner in ((0, 0, 0), (4, 0, 0), (0, 2, 0), (0, 0, 3), (4, 2, 3)):
        world = np.asarray(vol.origin) + r @ (np.asarray(corner, float) * np.asarray(vol.spacing))
        assert world == pytest.approx(np.asarray(back.indexToWorld(tuple(c - 0.5 for c in corner))), abs=1e-9)
    assert r[0, 0] == pytest.approx(math.cos(math.radians(30.0)))


def test_a_shearing_transform_is_refused_in_one_line(tmp_path, ov):
    g = ov.FloatGrid()
    g.name = "density"
    g.getAccessor().setValueOn((0, 0, 0), 1.0)
    xf = ov.createLinearTransform(voxelSize=1.0)
    xf.postShear(0.5, ov.Axis.X, ov.Axis.Y)
    g.transform = xf
    _write(ov, tmp_path / "sheared.vdb", g)
    rc, _, err = run_cli("info", tmp_path / "sheared.vdb")
    assert rc == 2 and "shears its voxels" in one_line(err)


def test_non_uniform_voxel_sizes_become_the_spacing(tmp_path, ov):
    g = ov.FloatGrid()
    g.name = "density"
    g.getAccessor().setValueOn((2, 3, 4), 1.0)
    g.getAccessor().setValueOn((3, 3, 4), 2.0)
    xf = ov.createLinearTransform(voxelSize=1.0)
    xf.postScale((0.5, 2.0, 3.0))
    g.transform = xf
    _write(ov, tmp_path / "aniso.vdb", g)
    vol = hyvol.load(tmp_path / "aniso.vdb")
    assert vol.spacing == pytest.approx((0.5, 2.0, 3.0)) and vol.rotation is None
    assert vol.origin == pytest.approx((0.75, 5.0, 10.5))


def test_a_rotation_that_is_not_orthonormal_is_refused():
    with pytest.raises(VolumeError, match="orthonormal"):
        hyvol.Volume(np.zeros((2, 2, 2), np.float32), rotation=((1, 0, 0), (0, 2, 0), (0, 0, 1)))
