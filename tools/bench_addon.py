"""Benchmark of the Blender path: wall time from ``import_raw`` of bonsai to a saved F12 image.

Each repeat is a fresh bpy process (as a user opening Blender would be): it registers the
add-on, runs ``bpy.ops.hyvol.import_raw`` on bonsai, points a camera at it and renders a
512x512 F12 image with the HyVol engine on the chosen device, saved as PNG. Times: the
import, the first render (it builds the index and uploads the volume), the whole span
from import to saved file, and a second (warm) render of the same frame. Warp's compiled
kernels are cached on disk between processes, as they are for a user.

Usage: python tools/bench_addon.py [--repeats 3] [--methods hybrid-pc,naive] [--device CPU]
Writes bench/results/addon_f12_<device>.csv (machine, card and date in every row).
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
BONSAI = ROOT.parent / "shared" / "data" / "bonsai_256x256x256_uint8.raw"


def child(method: str, device: str, res: int, out: pathlib.Path) -> dict:
    import bpy
    sys.path.insert(0, str(ROOT))
    import addon
    addon.register()
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = "HYVOL"
    scene.hyvol.device = device
    scene.render.resolution_x = scene.render.resolution_y = res
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = "PNG"
    scene.render.filepath = str(out)
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    scene.camera = cam

    t0 = time.perf_counter()
    bpy.ops.hyvol.import_raw(filepath=str(BONSAI))
    vol = bpy.context.active_object
    vol.hyvol.method = method
    vol.rotation_euler = (1.5708, 0.0, 0.0)      # the scan's up axis is +y: stand it upright
    bpy.context.view_layer.update()
    t_import = time.perf_counter()
    addon.api.look_at(cam, vol, direction=(1.0, -0.8, 0.35), distance=560.0)
    bpy.ops.render.render(write_still=True)
    t_saved = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    t_warm = time.perf_counter()
    stats = addon.frame.LAST_STATS.get(vol.name, {})
    return {"import_s": t_import - t0, "first_render_s": t_saved - t_import, "total_s": t_saved - t0,
            "warm_render_s": t_warm - t_saved, "method_used": stats.get("method"),
            "backend": stats.get("backend"), "samples": stats.get("samples"),
            "image_bytes": out.stat().st_size}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--methods", default="hybrid-pc,naive")
    ap.add_argument("--device", default="CPU", choices=["CPU", "CUDA", "AUTO"])
    ap.add_argument("--res", type=int, default=512)
    ap.add_argument("--child", nargs=2, metavar=("METHOD", "OUT"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        res = child(args.child[0], args.device, args.res, pathlib.Path(args.child[1]))
        print("RESULT " + json.dumps(res), flush=True)
        return 0

    from hyvol.bench._common import machine_fields, results_dir, write_csv
    rows = []
    for method in args.methods.split(","):
        for rep in range(args.repeats):
            with tempfile.TemporaryDirectory() as tmp:
                out = pathlib.Path(tmp) / "f12.png"
                t0 = time.perf_counter()
                p = subprocess.run([sys.executable, __file__, "--device", args.device, "--res", str(args.res),
                                    "--child", method, str(out)], capture_output=True, text=True, timeout=1800,
                                   env={**os.environ, "PYTHONWARNINGS": "ignore"})
                process_s = time.perf_counter() - t0
            line = [ln for ln in p.stdout.splitlines() if ln.startswith("RESULT ")]
            if p.returncode != 0 or not line:
                print(p.stdout[-2000:], p.stderr[-2000:], file=sys.stderr)
                return 1
            res = json.loads(line[0][7:])
            # The dev host is shared: the load says how much else ran beside this.
            row = {**machine_fields(), "load_1min": round(os.getloadavg()[0], 2), "dataset": BONSAI.name, "width": args.res, "height": args.res,
                   "device": args.device, "method": method, "repeat": rep, **res, "process_s": process_s}
            rows.append(row)
            print(f"{method:10s} #{rep}: import {res['import_s']:.2f} s, first F12 {res['first_render_s']:.2f} s, "
                  f"import->saved {res['total_s']:.2f} s, warm F12 {res['warm_render_s']:.2f} s", flush=True)
    path = write_csv(results_dir(ROOT / "bench" / "results") / f"addon_f12_{args.device.lower()}.csv", rows)
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
