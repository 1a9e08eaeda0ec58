"""The viewport's UI-thread side against a backend, without Blender: how long each draw holds
the UI thread while the worker marches on the CPU or the card.

``tools/bench_viewport.py`` times the engine's callbacks inside Blender; a host without Blender
(the GPU host) cannot run it. Everything ``view_draw`` does there besides reading Blender's data
and uploading the texture is plain Python in ``addon/viewport.py``: build the view's request,
take its fingerprint, hand it to the worker, take the newest picture. This drives exactly that
at 60 Hz along an orbit of a generated nbody volume (a TF edit half-way), with the worker
rendering through ``addon/viewport.view_pixels`` on the chosen backend. Each UI frame records
the draw's own time and how late the UI thread woke for it: a worker that held the
interpreter lock (a native call that does not release it) shows up as lateness.

Usage (any environment with hyvol installed; the add-on is imported from this checkout):
    python3 tools/bench_viewport_worker.py [--size 1024] [--backend cuda] [--filter hw]
        [--regions 1920x1080] [--scales 0.5,1] [--frames 120] [--results DIR] [--tag h100-16c]
Writes viewport_worker_<tag>.csv (one row per UI frame) and prints the distribution.
"""
from __future__ import annotations

import argparse
import csv
import datetime
import importlib
import math
import pathlib
import sys
import time
import types

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
UI_FRAME_S = 1.0 / 60.0


def addon_modules():
    """The add-on's bpy-free modules (viewport, job, cache), without running its __init__."""
    pkg = types.ModuleType("hyvol_addon")
    pkg.__path__ = [str(ROOT / "addon")]
    sys.modules["hyvol_addon"] = pkg
    return (importlib.import_module("hyvol_addon.viewport"), importlib.import_module("hyvol_addon.job"),
            importlib.import_module("hyvol_addon.cache"))


def look_at(eye, target, width: int, height: int, lens_deg: float = 40.0, near: float = 1.0, far: float = 1e5):
    """Blender's view matrix (world -> view, looking down -Z, +Y up) and perspective window matrix."""
    eye, target = np.asarray(eye, np.float64), np.asarray(target, np.float64)
    f = target - eye
    f /= np.linalg.norm(f)
    r = np.cross(f, (0.0, 0.0, 1.0))
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    cam = np.eye(4)
    cam[:3, 0], cam[:3, 1], cam[:3, 2], cam[:3, 3] = r, u, -f, eye
    g = 1.0 / math.tan(math.radians(lens_deg) / 2)
    win = np.array([[g * height / width, 0, 0, 0], [0, g, 0, 0],
                    [0, 0, (far + near) / (near - far), 2 * far * near / (near - far)], [0, 0, -1, 0]])
    return np.linalg.inv(cam), win


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--size", type=int, default=256, help="side of the generated nbody volume")
    p.add_argument("--backend", default="cpu", choices=("cpu", "cuda"))
    p.add_argument("--filter", default="sw", choices=("sw", "hw"))
    p.add_argument("--regions", default="1920x1080")
    p.add_argument("--scales", default="0.5,1", help="viewport scales (render size / region size)")
    p.add_argument("--frames", type=int, default=120, help="UI frames of orbiting per region and scale")
    p.add_argument("--results", default=None, help="folder of the CSV (default: bench/results/<tag>)")
    p.add_argument("--tag", default="cpu-2c")
    args = p.parse_args(argv)
    import hyvol
    viewport, hjob, cache = addon_modules()
    vol = hyvol.generate.nbody(args.size, seed=1)
    ext = np.asarray(vol.extent, np.float64)
    centre, radius = 0.5 * ext, 1.6 * float(np.linalg.norm(ext))
    base = hyvol.tf.default_for(vol)
    edited = hyvol.TransferFunction(base.rgba * np.array([1.0, 0.6, 0.3, 1.0]), base.range)
    key = (f"gen:nbody:{args.size}:1",)

    def job(tf):
        return hjob.VolumeJob(name="nbody", key=key, path=f"gen:nbody:{args.size}:1", settings={},
                              kind="GENERATED", placed=np.zeros((4, 4)), matrix_world=np.eye(4),
                              method="hybrid-pc", filter=args.filter, backend=args.backend, tf=tf,
                              step=1.0, ert=0.99, sequence=False)

    rows = []
    for region in args.regions.split(","):
        rw, rh = map(int, region.split("x"))
        for scale in (float(s) for s in args.scales.split(",")):
            w, h = max(1, int(rw * scale)), max(1, int(rh * scale))
            cache.CACHE.clear()
            cache.CACHE.volume(key, lambda: vol)        # read once; the index and kernels start cold
            worker = viewport.ViewportWorker(viewport.view_pixels)
            jobs = [job(base)]
            shown = None
            t_start = time.perf_counter()
            wake = t_start
            for i in range(args.frames + 1):
                if i == args.frames // 2:
                    jobs = [job(edited)]
                a = 2 * math.pi * i / args.frames
                eye = centre + radius * np.array([math.cos(a), math.sin(a), 0.4])
                vm, wm = look_at(eye, centre, rw, rh)
                late = (time.perf_counter() - wake) * 1e3
                t0 = time.perf_counter()
                req = viewport.ViewRequest(jobs, vm, wm, True, w, h, None)
                shows = req.fingerprint()
                if shows != shown:
                    shown = shows
                    worker.submit((vm.tobytes(), w, h), req)
                err = worker.take_error()
                pic = worker.picture()
                draw_ms = (time.perf_counter() - t0) * 1e3
                if err is not None:
                    raise SystemExit(f"the worker failed: {err}")
                rows.append(dict(region=region, scale=scale, image=f"{w}x{h}", frame=i,
                                 phase="cold" if i == 0 else ("tf-edit" if i == args.frames // 2 else "orbit"),
                                 draw_ms=round(draw_ms, 3), late_ms=round(max(0.0, late), 3),
                                 drawn_factor=pic.factor if pic else "", drawn_ms=round(pic.ms, 2) if pic else ""))
                wake = t0 + UI_FRAME_S
                time.sleep(max(0.0, wake - time.perf_counter()))
            while worker.busy:
                time.sleep(UI_FRAME_S)
            final = worker.picture()
            frames = dict(worker.frames)
            worker.close()
            ms = np.array([r["draw_ms"] for r in rows if r["region"] == region and r["scale"] == scale])
            late = np.array([r["late_ms"] for r in rows if r["region"] == region and r["scale"] == scale])
            ages = [r["drawn_ms"] for r in rows if r["region"] == region and r["scale"] == scale
                    and r["drawn_factor"] not in ("", 1)]
            print(f"{region} at scale {scale:g} ({w}x{h}, {args.backend} {args.filter}): draw p50 {np.median(ms):.2f} "
                  f"p95 {np.percentile(ms, 95):.2f} max {ms.max():.2f} ms; woke late p50 {np.median(late):.2f} "
                  f"max {late.max():.2f} ms; frames over 30 ms {int(((ms + late) > 30).sum())} of {len(ms)}; "
                  f"coarse pictures {len(ages)} (median age {np.median(ages) if ages else float('nan'):.0f} ms); "
                  f"worker {frames}; final factor {final.factor if final else None}", flush=True)
    stamp = datetime.date.today().isoformat()
    out = pathlib.Path(args.results or ROOT / "bench" / "results" / args.tag) / f"viewport_worker_{args.tag}.csv"
    out.parent.mkdir(parents=True, exist_ok=True)
    card = ""
    if args.backend == "cuda":
        import subprocess
        card = subprocess.run(["nvidia-smi", "--query-gpu=name", "--format=csv,noheader"], capture_output=True,
                              text=True).stdout.strip().splitlines()[0]
    with open(out, "w", newline="") as f:
        wr = csv.DictWriter(f, fieldnames=["date", "host", "card", "size", "backend", "filter", *rows[0].keys()])
        wr.writeheader()
        for r in rows:
            wr.writerow(dict(date=stamp, host=args.tag, card=card, size=args.size, backend=args.backend,
                             filter=args.filter, **r))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
