"""examples/nbody_scene.py renders headless with the bpy wheel, from the checkout and from
the extension installed in every Blender line, to the same image: exactly within one line,
within 1/255 on the linear EXR across lines (the PNG's dither noise, +-1 level in each
line's file, may add up to two 8-bit levels)."""
import os
import pathlib
import subprocess
import sys

import numpy as np
import OpenEXR
import pytest
from matplotlib.image import imread

ROOT = pathlib.Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "nbody_scene.py"
ARGS = ["--size", "48", "--res", "64", "--device", "CPU"]


def exr_rgba(path):
    with OpenEXR.File(str(path), separate_channels=True) as f:
        ch = f.channels()
        return np.stack([ch[c].pixels for c in "RGBA"], axis=-1).astype(np.float32)


@pytest.fixture(scope="module")
def checkout_render(tmp_path_factory):
    here = tmp_path_factory.mktemp("example") / "checkout.png"
    p = subprocess.run([sys.executable, str(EXAMPLE), "--", "--out", str(here), *ARGS], capture_output=True,
                       text=True, timeout=300, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    assert p.returncode == 0, p.stderr[-3000:]
    assert "HyVol add-on: addon " in p.stdout
    return here


def test_example_renders_the_same_from_checkout_and_extension(blender, checkout_render):
    here = checkout_render
    res = blender.run(EXAMPLE, "--", "--out", "installed.png", *ARGS, timeout=300)
    assert "HyVol add-on: bl_ext.user_default.hyvol" in res["_log"]
    there = res["_work"] / "installed.png"
    a, b = exr_rgba(here.with_suffix(".exr")), exr_rgba(there.with_suffix(".exr"))
    assert a.shape == (64, 64, 4)
    assert np.abs(a - b).max() <= 1 / 255, f"Blender {blender.line}"
    pa, pb = imread(here), imread(there)
    if blender.line == "4.5":       # the checkout's own Blender: the very same file
        assert np.array_equal(pa, pb)
    assert np.abs(pa - pb).max() <= 2 / 255 + 1e-6
    # The volume shows: pixels well above the dark background.
    background = np.median(pa[..., :3])
    assert (pa[..., :3].max(axis=-1) > background + 0.2).sum() > 20
