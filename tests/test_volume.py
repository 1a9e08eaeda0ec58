import subprocess
import sys

import numpy as np
import pytest

from hyvol.errors import VolumeError
from hyvol.volume import Volume


def test_dims_extent_and_range():
    data = np.zeros((3, 4, 5), np.uint16)
    data[1, 2, 3] = 700
    v = Volume(data, spacing=(1, 2, 0.5))
    assert v.dims == (5, 4, 3)
    assert v.extent == (5.0, 8.0, 1.5)
    assert v.value_range == (0.0, 700.0)
    assert v.nbytes == data.nbytes


def test_non_contiguous_input_is_made_contiguous_once():
    data = np.zeros((8, 8, 8), np.float32)[:, :, ::2]
    v = Volume(data)
    assert v.data.flags.c_contiguous and v.dims == (4, 8, 8)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_values_are_rejected(bad):
    data = np.zeros((4, 4, 4), np.float32)
    data[2, 1, 0] = bad
    with pytest.raises(VolumeError, match="NaN or infinite"):
        Volume(data)


@pytest.mark.parametrize("data, words", [
    (np.zeros((4, 4), np.uint8), "3-D"),
    (np.zeros((0, 4, 4), np.uint8), "positive"),
    (np.zeros((2, 2, 2), np.int64), "unsupported voxel type"),
])
def test_bad_arrays(data, words):
    with pytest.raises(VolumeError, match=words):
        Volume(data)


@pytest.mark.parametrize("spacing", [(1, 0, 1), (1, -2, 1), (1, 1), (1, float("nan"), 1)])
def test_bad_spacing(spacing):
    with pytest.raises(VolumeError, match="spacing"):
        Volume(np.zeros((2, 2, 2), np.uint8), spacing=spacing)


def test_engine_import_does_not_import_bpy():
    code = "import sys, hyvol, hyvol.tf, hyvol.volume, hyvol.cli; print('bpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"
