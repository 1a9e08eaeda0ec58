"""The fixed cost of a frame on the card: ray set-up and the image write, with nothing to march.

An all-transparent TF leaves no leaf, so every method's kernel sets up its rays and writes
zeros; the time is the floor under any skipping method at that resolution. Also times the
real TF's frame per method, so the floor reads as a share of it.

    python bench/probes/gpu_floor_probe.py --data DIR [--datasets nbody-1024] [--res 2160]
"""
import argparse
import numpy as np

import hyvol
from hyvol import bench
from hyvol.rendering import Renderer

p = argparse.ArgumentParser()
p.add_argument("--data", default=None)
p.add_argument("--datasets", default="nbody-1024")
p.add_argument("--res", type=int, default=2160)
p.add_argument("--repeat", type=int, default=10)
p.add_argument("--methods", default="naive,kd-shallow,hybrid-pc")
args = p.parse_args()
for name in bench.names(args.datasets):
    vol = bench.load_scene(name, args.data)
    cam = bench.scene_camera(vol, args.res)
    real = bench.scene_tf(vol)
    clear = hyvol.TransferFunction(np.zeros_like(real.rgba), real.range, name="clear")
    for method in bench.names(args.methods):
        for tf in (clear, real):
            index = hyvol.build(vol, tf, method) if method != "naive" else vol
            r = Renderer(index, tf, method, backend="cuda", filter="hw")
            ms, st, _ = bench.frame_ms(r, cam, args.repeat)
            print(f"floor {name:11s} {method:10s} tf={tf.name:24s} {ms:8.3f} ms (min {st['ms_min']:.3f})", flush=True)
            del r, index
