"""hybrid-pc with and without its 4³ sub-cell walk, each with and without the walk over
blocks of 4³ cells first (``-blocks``) and with and without leaving the cube of empty cells
around an empty cell in one step (``-noskip``: cell by cell), frame about frame in turn on one
index, against kd-deep, naive and the oracle: median kernel ms, samples, steps and non-empty
samples per scene and filter.
Writes sub_cells_<machine>.csv under RESULTS (default bench/results).

Usage: python3 bench/probes/sub_cells.py [SCENES] [RES] [BACKEND] [REPEAT] [RESULTS]
       (aneurism,bonsai,smoke,nbody-1024,nbody-2048 2160 cuda 7 bench/results)
"""
import re
import statistics
import sys

import numpy as np

import hyvol
from hyvol.bench import load_scene, machine_fields, names, results_dir, scene_tf, write_csv

scenes = names(sys.argv[1] if len(sys.argv) > 1 else "aneurism,bonsai,smoke,nbody-1024,nbody-2048")
res = int(sys.argv[2]) if len(sys.argv) > 2 else 2160
backend = sys.argv[3] if len(sys.argv) > 3 else "cuda"
repeat = int(sys.argv[4]) if len(sys.argv) > 4 else 7
results = sys.argv[5] if len(sys.argv) > 5 else None
fields = machine_fields()
filters = ("hw", "sw") if backend == "cuda" else ("sw",)
rows = []
for scene in scenes:
    vol = load_scene(scene, None)
    tf = scene_tf(vol)
    cam = hyvol.Camera.orbit(vol, width=res, height=res)
    pc, deep = hyvol.build(vol, tf, "hybrid-pc"), hyvol.build(vol, tf, "kd-deep")
    for filt in filters:
        runs = {}
        for name, index, sub, blocks, skip in (
                ("hybrid-pc-cells", pc, False, False, True), ("hybrid-pc-cells-noskip", pc, False, False, False),
                ("hybrid-pc-cells-blocks", pc, False, True, True), ("hybrid-pc", pc, True, False, True),
                ("hybrid-pc-noskip", pc, True, False, False), ("hybrid-pc-blocks", pc, True, True, True),
                ("kd-deep", deep, True, False, True), ("naive", vol, True, False, True)):
            r = hyvol.Renderer(index, tf, "naive" if index is vol else index.method, backend=backend, filter=filt)
            r.sub_cells, r.cell_blocks, r.cell_skip = sub, blocks, skip
            img, st, c = r.render(cam, counters=True)
            runs[name] = (r, [], img, {k: int(v.sum()) for k, v in c.items()})
        for _ in range(repeat):
            for r, ms, _, _ in runs.values():
                ms.append(r.render(cam)[1]["render_ms"])
        base = runs["hybrid-pc-cells"]
        for name, (r, ms, img, c) in runs.items():
            row = {**fields, "scene": scene, "renderer": name, "filter": filt, "image": f"{res}x{res}",
                   "ms_median": round(statistics.median(ms), 4), "ms_min": round(min(ms), 4),
                   "occupied_cells": round(1.0 - pc.stats["empty_cell_fraction"], 4),
                   "occupied_blocks": round(1.0 - pc.stats["empty_block_fraction"], 4),
                   "samples": c["samples"], "steps": c["steps"], "oracle": c["nonempty"],
                   "samples_per_oracle": round(c["samples"] / max(1, c["nonempty"]), 3),
                   "max_abs_diff_vs_cells": float(np.abs(img - base[2]).max())}
            rows.append(row)
            print(f"{scene} {filt} {name}: {row['ms_median']} ms, {c['samples'] / 1e6:.2f} M samples "
                  f"({row['samples_per_oracle']}x oracle), {c['steps'] / 1e6:.2f} M steps, "
                  f"|img - cells| {row['max_abs_diff_vs_cells']:.3g}", flush=True)
card = re.search(r"[hab]\d00", fields["card"].lower()) if fields["card"] != "none" else None
tag = f"{card.group(0) if card else 'cpu'}-{fields['cores']}c"
out = write_csv(results_dir(results, tag) / f"sub_cells_{tag}.csv", rows)
print(f"-> {out}")
