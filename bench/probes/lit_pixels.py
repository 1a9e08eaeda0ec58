"""Which pixels of a frame set up their rays: all of them, those whose rays can meet the volume box,
or (the engine's default for the leaf methods) those whose rays can meet the leaves' common box;
the rest are cleared. Frame about frame in turn on one renderer per scene and filter, each timed
frame after an untimed one of the same camera and pixels (a still or a benchmark's), with the
scene's TF and with an all-transparent one (the empty-frame floor): median kernel ms, the lit share of the frame, and the image against the whole frame's.
Writes lit_pixels_<machine>.csv under RESULTS (default bench/results).

Usage: python3 bench/probes/lit_pixels.py [SCENES] [RES] [REPEAT] [RESULTS] [BACKEND]
       (bonsai,aneurism,smoke,nbody-1024,nbody-2048 2160 9 bench/results cuda; on the CPU
       the sw filter only)
"""
import re
import statistics
import sys

import numpy as np

import hyvol
from hyvol.bench import load_scene, machine_fields, names, results_dir, scene_tf, write_csv
from hyvol.rendering.frame import frame_params, pixel_bounds

scenes = names(sys.argv[1] if len(sys.argv) > 1 else "bonsai,aneurism,smoke,nbody-1024,nbody-2048")
res = int(sys.argv[2]) if len(sys.argv) > 2 else 2160
repeat = int(sys.argv[3]) if len(sys.argv) > 3 else 9
results = sys.argv[4] if len(sys.argv) > 4 and sys.argv[4] != "-" else None
backend = sys.argv[5] if len(sys.argv) > 5 else "cuda"
filters = ("hw", "sw") if backend == "cuda" else ("sw",)
fields = machine_fields()
MODES = {
    "all": lambda be, fp, method: (0, 0, fp.shape[1], fp.shape[0]),
    "volume-box": lambda be, fp, method: pixel_bounds(fp) or (0, 0, 0, 0),
    "leaf-box": None,   # the engine's own choice
}


def use(backend, lit):
    """Point the backend's choice of lit pixels at `lit`, or back at its own (None)."""
    if lit is None:
        backend.__dict__.pop("_lit", None)
    else:
        backend._lit = lambda fp, method: lit(backend, fp, method)


rows = []
for scene in scenes:
    vol = load_scene(scene, None)
    real = scene_tf(vol)
    clear = hyvol.TransferFunction(np.zeros_like(real.rgba), real.range, name="clear")
    cam = hyvol.Camera.orbit(vol, width=res, height=res)
    fp = frame_params(cam, vol, 1.0, 0.99)
    for tf in (real, clear):
        pc = hyvol.build(vol, tf, "hybrid-pc")
        for method, index in (("hybrid-pc", pc), ("naive", vol)):
            for filt in filters:
                if method == "naive" and ((filt == "sw" and backend == "cuda") or tf is clear):
                    continue
                r = hyvol.Renderer(index, tf, method, backend=backend, filter=filt)
                runs = {}
                for mode, lit in MODES.items():
                    use(r.backend, lit)
                    img, _, c = r.render(cam, counters=True)
                    x0, y0, x1, y1 = r.backend._lit(fp, method)
                    share = (x1 - x0) * (y1 - y0) / (res * res)
                    runs[mode] = (lit, [], img, {k: int(v.sum()) for k, v in c.items()}, share)
                for _ in range(repeat):
                    for mode, (lit, ms, _, _, _) in runs.items():
                        use(r.backend, lit)
                        r.render(cam)   # the frame before the timed one lights the same pixels
                        ms.append(r.render(cam)[1]["render_ms"])
                whole = runs["all"][2]
                for mode, (lit, ms, img, c, share) in runs.items():
                    row = {**fields, "scene": scene, "tf": tf.name, "renderer": f"hyvol-{method}", "backend": backend, "filter": filt,
                           "lit": mode, "lit_share": round(share, 4), "image": f"{res}x{res}",
                           "ms_median": round(statistics.median(ms), 4), "ms_min": round(min(ms), 4), "samples": c["samples"], "steps": c["steps"],
                           "oracle": c["nonempty"], "max_abs_diff_vs_all": float(np.abs(img - whole).max())}
                    rows.append(row)
                    print(f"{scene} {tf.name} {method} {filt} {mode}: {row['ms_median']} ms (min {row['ms_min']}), "
                          f"{share:.3f} of the frame lit, "
                          f"{c['samples'] / 1e6:.2f} M samples, {c['steps'] / 1e6:.2f} M steps, "
                          f"|img - all| {row['max_abs_diff_vs_all']:.3g}", flush=True)
                del r
card = re.search(r"[hab]\d00", fields["card"].lower()) if fields["card"] != "none" else None
tag = f"{card.group(0) if card else 'cpu'}-{fields['cores']}c"
out = write_csv(results_dir(results, tag) / f"lit_pixels_{tag}.csv", rows)
print(f"-> {out}")
