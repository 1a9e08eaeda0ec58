"""A float volume of halves (smoke) on the card as float16 against float32
(``cuda_backend.HALVES``), dense and as the pool's atlas, per filter: frames of one index in
turn, median kernel ms of REPEAT each, the bytes held and the largest image difference.
Writes halves_<machine>.csv under RESULTS (default bench/results).

Usage: python3 bench/probes/halves.py [SCENE] [RES] [METHOD] [REPEAT] [RESULTS]
       (smoke 2160 hybrid-pc 9 bench/results)
"""
import statistics
import sys

import hyvol
from hyvol import io
from hyvol.bench import load_scene, machine_fields, machine_tag, results_dir, scene_tf, write_csv
from hyvol.rendering import cuda_backend

scene = sys.argv[1] if len(sys.argv) > 1 else "smoke"
res = int(sys.argv[2]) if len(sys.argv) > 2 else 2160
method = sys.argv[3] if len(sys.argv) > 3 else "hybrid-pc"
repeat = int(sys.argv[4]) if len(sys.argv) > 4 else 9
results = sys.argv[5] if len(sys.argv) > 5 else None
fields = machine_fields()
vol = load_scene(scene, None)
tf = scene_tf(vol)
cam = hyvol.Camera.orbit(vol, width=res, height=res)
rows = []
for storage, v in (("dense", vol), ("sparse", io.sparse(vol))):
    index = hyvol.build(v, tf, method)
    for filt in ("hw", "sw"):
        runs = {}
        for halves in (False, True):
            cuda_backend.HALVES = halves   # read when the volume goes up
            r = hyvol.Renderer(index, tf, method, backend="cuda", filter=filt)
            img, st, _ = r.render(cam)
            runs[halves] = (r, [], img, st)
        for _ in range(repeat):
            for r, ms, *_ in runs.values():
                ms.append(r.render(cam)[1]["render_ms"])
        base = statistics.median(runs[False][1])
        for halves, (r, ms, img, st) in runs.items():
            med = statistics.median(ms)
            diff = float(abs(img - runs[False][2]).max())
            print(f"{scene} {storage} {method} {filt} {st['voxel_dtype']}: {med:.4f} ms (min {min(ms):.4f}), "
                  f"{med / base:.3f}x float32, held {st['resident_bytes'] / 2**20:.2f} MiB, |img - float32| {diff:.3g}",
                  flush=True)
            rows.append({**fields, "scene": scene, "storage": storage, "pool_layout": st["pool_layout"] or "",
                         "method": method, "res": res, "filter": filt, "voxel_dtype": st["voxel_dtype"],
                         "repeat": repeat, "ms_median": round(med, 4), "ms_min": round(min(ms), 4),
                         "vs_float32": round(med / base, 3), "resident_bytes": st["resident_bytes"],
                         "max_abs_diff_vs_float32": diff})
tag = machine_tag(fields)
out = write_csv(results_dir(results, tag) / f"halves_{tag}.csv", rows)
print(f"-> {out}")
