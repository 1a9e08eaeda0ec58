"""The native classification of the spatial index against the numpy oracle (tf.max_alpha)."""
import numpy as np
import pytest

from hyvol import generate, index
from hyvol import tf as tfmod
from hyvol.tf import TransferFunction, from_points
from hyvol.volume import Volume
from test_index_oracle import blobs, brute_mask, spike_tf

STEP_TF = [(0, 0, 0, 0, 0), (0.25, 1, 1, 1, 0), (0.26, 1, 1, 1, 0.4), (0.6, 1, 1, 1, 0.4), (0.61, 1, 1, 1, 0),
           (0.8, 1, 1, 1, 0), (0.81, 1, 1, 1, 1.0), (1, 1, 1, 1, 1)]


def load(data_dir, name):
    d = np.fromfile(data_dir / f"{name}_256x256x256_uint8.raw", np.uint8).reshape(256, 256, 256)
    return Volume(d, name=name)


@pytest.mark.parametrize("name", ["bonsai", "aneurism"])
def test_mask_equals_brute_force_on_real_data(data_dir, name):
    vol = load(data_dir, name)
    tf = tfmod.default_for(vol)
    got = index.voxel_cell_mask(vol, tf)
    want = brute_mask(vol.data, tf)
    assert want.any() and not want.all()
    assert np.array_equal(got, want)


@pytest.mark.parametrize("dtype,offset", [(np.uint8, 0), (np.uint16, 1000), (np.int16, -120)])
def test_mask_equals_brute_force_on_integer_types(dtype, offset):
    # dims that are no multiple of 16 or 32, blobs cut by the border
    data = blobs((37, 45, 70), dtype=dtype, seed=4, offset=offset)
    lo, hi = float(data.min()), float(data.max())
    tf = from_points(STEP_TF, (lo, hi), n=300)
    got = index.voxel_cell_mask(Volume(data), tf)
    want = brute_mask(data, tf)
    assert want.any() and not want.all()
    assert np.array_equal(got, want)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_float_mask_is_conservative_and_close(dtype):
    data = blobs((33, 40, 35), dtype=dtype, seed=5, scale=3.7, offset=-1.2)
    tf = from_points(STEP_TF, (-1.0, 2.0), n=512)
    got = index.voxel_cell_mask(Volume(data), tf)
    want = brute_mask(data, tf)
    assert want.any()
    assert not np.any(want & ~got)                  # never misses a non-empty cell
    assert np.count_nonzero(got & ~want) <= 0.01 * np.count_nonzero(want)


def test_narrow_spike_is_seen_natively():
    data = np.full((40, 33, 35), 127, np.uint8)
    data[5, 6, 7] = 128
    data[39, 32, 34] = 128                           # a corner voxel: border clamping
    got = index.voxel_cell_mask(Volume(data), spike_tf())
    want = brute_mask(data, spike_tf())
    assert np.count_nonzero(want) == 27 + 8
    assert np.array_equal(got, want)


def test_spike_on_16_bit_data_with_large_range():
    data = np.full((20, 20, 20), 30000, np.uint16)
    data[10, 10, 10] = 30001
    tf = spike_tf(n=8192, value_range=(30000.0, 30001.0))
    # the spike entry's centre sits strictly between 30000 and 30001
    centre = tf.range[0] + (8192 // 2 + 0.5) / 8192 * (tf.range[1] - tf.range[0])
    assert 30000 < centre < 30001
    got = index.voxel_cell_mask(Volume(data), tf)
    assert np.array_equal(got, brute_mask(data, tf))
    assert np.count_nonzero(got) == 27


def test_range_test_equals_max_alpha_on_random_ranges():
    rng = np.random.default_rng(7)
    a = np.zeros(700)
    a[rng.integers(0, 700, 12)] = rng.random(12)
    tf = TransferFunction(np.c_[np.ones((700, 3)), a], (-100.0, 3000.0))
    c = index.classifier(Volume(np.zeros((1, 1, 1), np.uint16)), tf)
    lo = rng.integers(0, 3200, 5000).astype(np.float64)
    hi = lo + rng.integers(0, 40, 5000)
    got = c.range_nonempty(lo, hi).astype(bool)
    want = tf.max_alpha(lo, hi) > 0
    assert want.any() and not want.all()
    assert np.array_equal(got, want)
    for l, h in zip(lo[:200], hi[:200]):
        assert c.max_alpha(l, h) == pytest.approx(tf.max_alpha(l, h), abs=1e-12)


def test_all_empty_and_all_dense_tfs():
    data = blobs((20, 21, 22), seed=8)
    empty = TransferFunction(np.c_[np.ones((16, 3)), np.zeros(16)], (0, 255))
    dense = TransferFunction(np.c_[np.ones((16, 3)), np.full(16, 0.2)], (0, 255))
    assert not index.voxel_cell_mask(Volume(data), empty).any()
    assert index.voxel_cell_mask(Volume(data), dense).all()


def test_one_voxel_volume():
    tf = from_points(STEP_TF, (0, 255))
    for v, want in ((230, True), (10, False)):
        data = np.full((1, 1, 1), v, np.uint8)
        assert index.voxel_cell_mask(Volume(data), tf).tolist() == [[[want]]]


@pytest.mark.parametrize("kind,n", [("nbody", 128), ("holes", 64), ("clusters-grow", 96), ("sphere-shell", 50)])
def test_mask_equals_brute_force_on_generated_volumes(kind, n):
    vol = generate.by_name(kind, n)
    tf = tfmod.default_for(vol)
    want = brute_mask(vol.data, tf)
    assert want.any() and not want.all()
    assert np.array_equal(index.voxel_cell_mask(vol, tf), want)
