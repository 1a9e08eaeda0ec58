"""Viewport pixels end to end: the march, the image's copy to the host and the conversion the
Blender viewport makes before its upload (contiguous float32; none when the image is so).

Per scene, filter and method: the kernel alone (``kernel_ms``: the engine's ``render_ms``),
the whole render call with the copy (``call_ms``: ``frame_ms``), the conversion
(``convert_ms``) and their sum (``end_to_end_ms``, and the frames per second it allows).
Target (the GPU host): a 1920x1080 frame of nbody 1024^3 at 60 FPS or more end to end.
"""
from __future__ import annotations

import statistics
import time

import numpy as np

from . import _scenes
from ._common import machine_fields, results_dir, write_csv


def add_arguments(p):
    _scenes.add_common(p, "nbody-1024", repeat=20)
    p.add_argument("--width", type=int, default=1920)
    p.add_argument("--height", type=int, default=1080)
    p.add_argument("--backend", default="auto", choices=("auto", "cuda", "cpu"))
    p.add_argument("--filters", default="hw,sw", help="comma-separated filters (the CPU has sw only)")
    p.add_argument("--methods", default="hybrid-pc", help="comma-separated methods")


def display_rows(rgba: np.ndarray) -> np.ndarray:
    """What the add-on's viewport hands to the texture (engine.view_pixels does the same)."""
    return np.ascontiguousarray(rgba, dtype=np.float32)


def run(args) -> int:
    import hyvol
    fields = machine_fields()
    rows = []
    for name in _scenes.names(args.datasets):
        vol = _scenes.load(name, args.data)
        tf = _scenes.figure_tf(vol)
        cam = hyvol.Camera.orbit(vol, width=args.width, height=args.height)
        for method in _scenes.names(args.methods):
            index = hyvol.build(vol, tf, method) if method != "naive" else vol
            for filt in _scenes.names(args.filters):
                try:
                    r = hyvol.Renderer(index, tf, method, backend=args.backend, filter=filt)
                except hyvol.errors.MethodError as e:      # e.g. hw on the CPU
                    print(f"  {name} {method} {filt}: skipped ({e})", flush=True)
                    continue
                r.render(cam)                 # warm: uploads, first launch, leaf order
                kernel, call, conv = [], [], []
                for _ in range(args.repeat):
                    rgba, st, _ = r.render(cam)
                    t = time.perf_counter()
                    display_rows(rgba)
                    conv.append((time.perf_counter() - t) * 1e3)
                    kernel.append(st["render_ms"])
                    call.append(st["frame_ms"])
                end = [a + b for a, b in zip(call, conv)]
                row = {**fields, "scene": name, "backend": st["backend"], "filter": filt, "method": method,
                       "image": f"{args.width}x{args.height}", "kernel_ms": statistics.median(kernel),
                       "call_ms": statistics.median(call), "copy_ms": statistics.median(call) - statistics.median(kernel),
                       "convert_ms": statistics.median(conv), "end_to_end_ms": statistics.median(end),
                       "fps": 1e3 / statistics.median(end), "image_bytes": int(rgba.nbytes)}
                rows.append(row)
                print(f"  {name} {method} {filt} ({row['backend']}): kernel {row['kernel_ms']:.3f} ms, call "
                      f"{row['call_ms']:.3f} ms, convert {row['convert_ms']:.3f} ms -> {row['end_to_end_ms']:.3f} ms "
                      f"({row['fps']:.0f} FPS)", flush=True)
                del r
    t = _scenes.tag(args, fields)
    out = write_csv(results_dir(args.results, t) / f"pixels_{t}.csv", rows)
    print(f"-> {out}")
    return 0
