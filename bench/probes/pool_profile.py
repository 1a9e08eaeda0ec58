"""Frames of one scene from the dense volume and from its brick pool, per filter, timed in
turn (median kernel ms of REPEAT frames each): for hw the atlas in the tiles it picks and in
tiles of 2^3 bricks (``cuda_backend.ATLAS_TILE``), for sw the atlas and the compact payload
(``cuda_backend.SW_LAYOUT``). Under a kernel profiler
(``ncu -k regex:march_kernel ...``) give REPEAT=1: the launches then go, per filter, in the
order printed.

Usage: python3 bench/probes/pool_profile.py [SCENE] [RES] [METHOD] [REPEAT]
       (nbody-1024 2160 hybrid-pc 10)
With POOL_CSV=path the rows are also appended there, with the machine's columns and
POOL_KERNELS (which build: a variant's name; default "committed").
"""
import os
import statistics
import sys

import hyvol
from hyvol import io
from hyvol.bench import load_scene, machine_fields, scene_tf, write_csv
from hyvol.rendering import cuda_backend

scene = sys.argv[1] if len(sys.argv) > 1 else "nbody-1024"
res = int(sys.argv[2]) if len(sys.argv) > 2 else 2160
method = sys.argv[3] if len(sys.argv) > 3 else "hybrid-pc"
repeat = int(sys.argv[4]) if len(sys.argv) > 4 else 10
vol = load_scene(scene, None)
sp = io.sparse(vol)
tf = scene_tf(vol)
cam = hyvol.Camera.orbit(vol, width=res, height=res)
index = {"dense": hyvol.build(vol, tf, method), "pool": hyvol.build(sp, tf, method)}
for filt in ("hw", "sw"):
    runs = {}
    last = ("pool-t2", 2, "auto") if filt == "hw" else ("pool-compact", 0, "compact")
    for name, tile, layout in (("dense", 0, "auto"), ("pool", 0, "auto"), last):
        cuda_backend.ATLAS_TILE = tile        # both read when the pool goes up
        cuda_backend.SW_LAYOUT = layout
        r = hyvol.Renderer(index[name.split("-")[0]], tf, method, backend="cuda", filter=filt)
        img, st, _ = r.render(cam)
        tile = r.backend.atlas_stats["tile"] if st["pool_layout"] == "atlas" else ""
        runs[name] = (r, [], img, st["resident_bytes"], st["pool_layout"], tile)
    for _ in range(repeat):
        for name, (r, ms, *_) in runs.items():
            ms.append(r.render(cam)[1]["render_ms"])
    dense = statistics.median(runs["dense"][1])
    rows = []
    for name, (r, ms, img, held, layout, tile) in runs.items():
        med = statistics.median(ms)
        same = float(abs(img - runs["dense"][2]).max())
        print(f"{scene} {method} {filt} {name}: {med:.3f} ms (min {min(ms):.3f}), {med / dense:.2f}x dense, "
              f"held {held / 2**20:.1f} MiB{f', tiles of {tile}^3' if tile else ''}, |img - dense| {same:.3g}", flush=True)
        rows.append({**machine_fields(), "scene": scene, "method": method, "res": res, "filter": filt,
                     "storage": name.split("-")[0], "pool_layout": layout or "",
                     "atlas_tile": tile,
                     "kernels": os.environ.get("POOL_KERNELS", "committed"), "repeat": repeat,
                     "ms_median": round(med, 4), "ms_min": round(min(ms), 4), "vs_dense": round(med / dense, 3),
                     "held_mib": round(held / 2**20, 2), "max_abs_diff_vs_dense": same})
    if os.environ.get("POOL_CSV"):
        write_csv(os.environ["POOL_CSV"], rows)
