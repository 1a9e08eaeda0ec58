"""examples/nbody_scene.py renders headless with the bpy wheel, from the checkout and from
the installed extension, to the same image."""
import os
import pathlib
import subprocess
import sys

import numpy as np
from matplotlib.image import imread

ROOT = pathlib.Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "nbody_scene.py"
ARGS = ["--size", "48", "--res", "64", "--device", "CPU"]


def test_example_renders_the_same_from_checkout_and_extension(blender, tmp_path):
    here = tmp_path / "checkout.png"
    p = subprocess.run([sys.executable, str(EXAMPLE), "--", "--out", str(here), *ARGS], capture_output=True,
                       text=True, timeout=300, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    assert p.returncode == 0, p.stderr[-3000:]
    res = blender.run(EXAMPLE, "--", "--out", "installed.png", *ARGS, timeout=300)
    assert "HyVol add-on: bl_ext.user_default.hyvol" in res["_log"]
    assert "HyVol add-on: addon " in p.stdout
    there = res["_work"] / "installed.png"
    a, b = imread(here), imread(there)
    assert a.shape == (64, 64, 4)
    assert np.array_equal(a, b)
    # The volume shows: pixels well above the dark background.
    background = np.median(a[..., :3])
    assert (a[..., :3].max(axis=-1) > background + 0.2).sum() > 20
    assert (here.with_suffix(".exr")).stat().st_size > 0
