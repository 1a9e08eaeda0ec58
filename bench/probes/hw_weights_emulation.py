"""How far 8-bit trilinear weights (the texture unit's, CUDA Programming Guide "Linear
Filtering") move an image: the float64 reference of a 128^2 orbit view, step 1, no early
termination, with exact weights and with weights rounded or truncated to 1/256.

Usage: .venv/bin/python bench/probes/hw_weights_emulation.py [aneurism bonsai ...]  (the shared volumes)
"""
import pathlib
import sys

import numpy as np

import hyvol
from hyvol import reference as R
from hyvol.camera import Camera

DATA = pathlib.Path(__file__).resolve().parents[3] / "shared" / "data"
exact = R.trilinear


def quantised(to_grid):
    def trilinear(data, spacing, p):
        sp = np.asarray(spacing, dtype=np.float64)
        q = p / sp - 0.5
        i0 = np.floor(q)
        return exact(data, spacing, (i0 + to_grid((q - i0) * 256) / 256 + 0.5) * sp)
    return trilinear


def main(names):
    for name in names or ("aneurism", "bonsai"):
        vol = hyvol.load(DATA / f"{name}_256x256x256_uint8.raw")
        tf = hyvol.tf.default_for(vol)
        cam = Camera.orbit(vol, width=128, height=128)
        R.trilinear = exact
        ref = R.march(vol, tf, cam, 1.0, 1.0)[0]
        for label, to_grid in (("rounded", np.round), ("truncated", np.floor)):
            R.trilinear = quantised(to_grid)
            img = R.march(vol, tf, cam, 1.0, 1.0)[0]
            print(f"{name}: weights {label} to 8 bits: max |img - exact| = {255 * np.abs(img - ref).max():.2f}/255")
    R.trilinear = exact


if __name__ == "__main__":
    main(sys.argv[1:])
