"""How many of a frame's leaf tests hit, for the shallow tree of one dataset: per pixel whose
ray meets the volume, the leaves its ray enters (float64 slab tests in numpy, the bench
camera). With the `steps` counter of `bench render` (leaf tests + cells) this splits a
hybrid frame's walk into leaf tests and DDA cell steps.

    python tools/leaf_hits.py [--dataset nbody-1024] [--res 2160] [--data DIR]
"""
import argparse

import numpy as np

import hyvol
from hyvol.bench import _scenes
from hyvol.render.frame import frame_params, sorted_leaf_boxes

p = argparse.ArgumentParser()
p.add_argument("--dataset", default="nbody-1024")
p.add_argument("--res", type=int, default=2160)
p.add_argument("--data", default=None)
args = p.parse_args()
vol = _scenes.load(args.dataset, args.data)
tf = _scenes.tf_for(vol)
index = hyvol.build(vol, tf, "hybrid-pc")
cam = _scenes.camera(vol, args.res)
boxes = sorted_leaf_boxes(index, cam, vol).astype(np.float64)
fp = frame_params(cam, vol, 1.0, 0.99)
eye, u, v, w = (np.asarray(x, float) for x in (fp.eye, fp.u, fp.v, fp.w))
if fp.ortho:
    raise SystemExit("the bench camera is perspective; this script assumes it")


def hits(lo, hi, rows):
    """Per pixel of the image rows: does its ray enter the box [lo, hi]?"""
    py, px = np.meshgrid(rows + 0.5, np.arange(args.res) + 0.5, indexing="ij")
    a = px * fp.plane["sx"] + fp.plane["ox"]
    b = py * fp.plane["sy"] + fp.plane["oy"]
    d = w + u * a[..., None] + v * b[..., None]
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - eye) / d, (hi - eye) / d
    tn = np.nanmax(np.minimum(t1, t2), axis=-1)
    tx = np.nanmin(np.maximum(t1, t2), axis=-1)
    return tx >= np.maximum(tn, 0.0)


in_vol, per_pixel = 0, []
for r0 in range(0, args.res, 256):   # bands of rows keep the arrays small
    rows = np.arange(r0, min(r0 + 256, args.res), dtype=np.float64)
    inside = hits(np.zeros(3), np.asarray(vol.extent, float), rows)
    h = np.stack([hits(bx[:3], bx[3:], rows) for bx in boxes]).sum(0)
    in_vol += int(inside.sum())
    per_pixel.append(h[inside])
per_pixel = np.concatenate(per_pixel)
n = args.res * args.res
print(f"{args.dataset} {args.res}^2: {len(boxes)} leaves; {in_vol} of {n} pixels ({in_vol / n:.1%}) see the volume")
print(f"leaf tests {len(boxes) * in_vol}; leaf entries {int(per_pixel.sum())} "
      f"({per_pixel.mean():.2f} per pixel that sees the volume)")
print("pixels by leaves entered:", {k: int(c) for k, c in enumerate(np.bincount(per_pixel, minlength=len(boxes) + 1))})
