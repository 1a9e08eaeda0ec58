"""The CPU backend against the float64 ray marcher of DESIGN.md §5 (hyvol.reference, the one
oracle of the tests and the benchmarks), and that marcher against closed forms."""
import numpy as np
import pytest

import hyvol
from hyvol.camera import Camera
from hyvol.reference import march as reference
from hyvol.volume import Volume


def test_cpu_naive_matches_float64_reference_on_a_real_crop(data_dir):
    vol = hyvol.load(data_dir / "bonsai_256x256x256_uint8.raw")
    tf = hyvol.tf.default_for(vol)
    cam = Camera.orbit(vol, width=256, height=256).to_dict()
    cam["crop"] = [104, 96, 136, 128]   # a 32x32 window through the tree's crown
    cam = Camera.from_dict(cam)
    for ert in (0.99, 1.0):
        ref, lattice, _ = reference(vol, tf, cam, ert=ert)
        img, st, counts = hyvol.render(vol, tf, cam, method="naive", backend="cpu", ert=ert, counters=True)
        assert img.shape == (32, 32, 4) and img.dtype == np.float32
        assert ref[..., 3].max() > 0.5          # the window really holds the volume
        assert np.abs(img - ref).max() <= 1e-4
        if ert == 1.0:
            assert np.array_equal(counts["samples"], lattice)


def test_reference_of_a_constant_volume_is_closed_form():
    # A constant volume with constant alpha: A = 1 - (1 - a)^(n) along a ray of n samples.
    vol = Volume(np.full((8, 8, 8), 10, np.uint8))
    tf = hyvol.TransferFunction(np.tile([[0.5, 0.25, 1.0, 0.1]], (4, 1)), (0.0, 255.0))
    cam = Camera.orthographic((4, 4, -5), (4, 4, 4), (0, 1, 0), 4, 4, ortho_height=4.0)
    ref, lattice, oracle = reference(vol, tf, cam, ert=1.0)
    assert np.all(lattice == 8) and np.all(oracle == 8)
    assert np.allclose(ref[..., 3], 1 - 0.9 ** 8)
    img, _, _ = hyvol.render(vol, tf, cam, method="naive", backend="cpu", ert=1.0)
    assert np.allclose(img, ref, atol=1e-6)
    assert np.allclose(img[..., 0], 0.5 * img[..., 3], atol=1e-6)   # premultiplied


@pytest.mark.parametrize("step", [0.5, 2.0])
def test_opacity_correction_keeps_the_integral(step):
    vol = Volume(np.full((8, 8, 8), 10, np.uint8))
    tf = hyvol.TransferFunction(np.tile([[1.0, 1.0, 1.0, 0.2]], (4, 1)), (0.0, 255.0))
    cam = Camera.orthographic((4, 4, -5), (4, 4, 4), (0, 1, 0), 2, 2, ortho_height=2.0)
    img, _, _ = hyvol.render(vol, tf, cam, method="naive", backend="cpu", ert=1.0, step=step)
    assert np.allclose(img[..., 3], 1 - 0.8 ** 8, atol=1e-5)
