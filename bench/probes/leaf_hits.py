"""How many of a frame's leaf tests hit, for the shallow tree of one dataset: per pixel whose
ray meets the volume, the leaves its ray enters (float64 slab tests in numpy, the bench
camera's rays). With the `steps` counter of `bench render` (leaf tests + cells) this splits a
hybrid frame's walk into leaf tests and DDA cell steps.

    python bench/probes/leaf_hits.py [--dataset nbody-1024] [--res 2160] [--data DIR]
"""
import argparse

import numpy as np

import hyvol
from hyvol import bench
from hyvol.rendering.frame import sorted_leaf_boxes

p = argparse.ArgumentParser()
p.add_argument("--dataset", default="nbody-1024")
p.add_argument("--res", type=int, default=2160)
p.add_argument("--data", default=None)
args = p.parse_args()
vol = bench.load_scene(args.dataset, args.data)
index = hyvol.build(vol, bench.scene_tf(vol), "hybrid-pc")
cam = bench.scene_camera(vol, args.res)
boxes = sorted_leaf_boxes(index, cam, vol).astype(np.float64)
o, d = (x.reshape(-1, 3) for x in cam.rays(np.float64))


def enters(lo, hi):
    """Per pixel: does its ray enter the box [lo, hi] (at t >= 0)?"""
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - o) / d, (hi - o) / d
    return np.nanmin(np.maximum(t1, t2), axis=1) >= np.maximum(np.nanmax(np.minimum(t1, t2), axis=1), 0.0)


inside = enters(np.zeros(3), np.asarray(vol.extent, float))
per_pixel = np.sum([enters(bx[:3], bx[3:])[inside] for bx in boxes], axis=0)
n, in_vol = len(inside), int(inside.sum())
print(f"{args.dataset} {args.res}^2: {len(boxes)} leaves; {in_vol} of {n} pixels ({in_vol / n:.1%}) see the volume")
print(f"leaf tests {len(boxes) * in_vol}; leaf entries {int(per_pixel.sum())} "
      f"({per_pixel.mean():.2f} per pixel that sees the volume)")
print("pixels by leaves entered:", {k: int(c) for k, c in enumerate(np.bincount(per_pixel, minlength=len(boxes) + 1))})
