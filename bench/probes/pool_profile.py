"""Two frames of one scene from the dense volume and from its brick pool, per filter, for a
kernel profiler to compare (``ncu -k regex:march_kernel python3 pool_profile.py``): the
launches go dense hw, pool hw, dense sw, pool sw, two of each, in that order.

Usage: python3 bench/probes/pool_profile.py [SCENE] [RES] [METHOD]  (nbody-1024 2160 hybrid-pc)
"""
import sys

import hyvol
from hyvol import io
from hyvol.bench import load_scene, scene_tf

scene = sys.argv[1] if len(sys.argv) > 1 else "nbody-1024"
res = int(sys.argv[2]) if len(sys.argv) > 2 else 2160
method = sys.argv[3] if len(sys.argv) > 3 else "hybrid-pc"
vol = load_scene(scene, None)
sp = io.sparse(vol)
tf = scene_tf(vol)
cam = hyvol.Camera.orbit(vol, width=res, height=res)
index = {"dense": hyvol.build(vol, tf, method), "pool": hyvol.build(sp, tf, method)}
for filt in ("hw", "sw"):
    for name in ("dense", "pool"):
        r = hyvol.Renderer(index[name], tf, method, backend="cuda", filter=filt)
        for _ in range(2):
            _, st, _ = r.render(cam)
        print(f"{scene} {method} {filt} {name}: {st['render_ms']:.3f} ms", flush=True)
