"""Warp's frames saved for the GPU machine (which has no Warp): tests/gpu compares CUDA's `sw`
images with them, and this test checks that Warp still renders exactly these frames.

Regenerate after a deliberate change of the integral: HYVOL_WRITE_FRAMES=1 pytest tests/test_render_frames.py
"""
import os
import pathlib

import numpy as np
import pytest

import hyvol
from hyvol.camera import Camera

FRAMES = pathlib.Path(__file__).resolve().parent / "gpu" / "warp_frames.npz"
SCENES = ("bonsai-crop-hybrid-pc", "aneurism-ortho-kd-deep", "nbody-inside-grid")


def _tf(name):
    # The TFs the frames were saved with, named so that a change of the defaults keeps them.
    return hyvol.tf.preset(name, value_range=(0.0, 255.0))


def scene(name, vols):
    """(volume, tf, camera, method, step, ert) of a saved frame; vols maps names to volumes."""
    if name == "bonsai-crop-hybrid-pc":
        vol = vols["bonsai"]
        d = Camera.orbit(vol, width=200, height=200, azimuth_deg=60).to_dict()
        d["crop"] = [70, 60, 118, 108]
        return vol, _tf("ct-soft-tissue"), Camera.from_dict(d), "hybrid-pc", 1.0, 0.99
    if name == "aneurism-ortho-kd-deep":
        vol = vols["aneurism"]
        ext = np.asarray(vol.extent)
        cam = Camera.orthographic(ext * [0.5, -1.5, 0.8], ext / 2, (0, 0, 1), 48, 40, ortho_height=float(ext[2]))
        return vol, _tf("angiography"), cam, "kd-deep", 0.5, 1.0
    if name == "nbody-inside-grid":
        vol = vols["nbody"]
        ext = np.asarray(vol.extent)
        cam = Camera.look_at(ext * 0.45, ext * [0.9, 0.7, 0.6], (0, 0, 1), 40, 40, fovy_deg=75)
        return vol, _tf("sparse-simulation"), cam, "grid", 2.0, 0.99
    raise KeyError(name)


def test_warp_renders_the_saved_frames(data_dir):
    vols = {"bonsai": hyvol.load(data_dir / "bonsai_256x256x256_uint8.raw"),
            "aneurism": hyvol.load(data_dir / "aneurism_256x256x256_uint8.raw"),
            "nbody": hyvol.generate.nbody(128)}
    frames = {}
    for name in SCENES:
        vol, tf, cam, method, step, ert = scene(name, vols)
        img, _, _ = hyvol.render(vol, tf, cam, method=method, backend="cpu", step=step, ert=ert)
        assert img[..., 3].max() > 0.05, name
        frames[name] = img
    if os.environ.get("HYVOL_WRITE_FRAMES") == "1":
        np.savez_compressed(FRAMES, **frames)
    if not FRAMES.is_file():
        pytest.fail(f"{FRAMES} is missing: run with HYVOL_WRITE_FRAMES=1 once")
    saved = np.load(FRAMES)
    for name in SCENES:
        assert np.abs(frames[name] - saved[name]).max() <= 1e-6, name
