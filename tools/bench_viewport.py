"""How long the HYVOL engine's viewport callbacks hold Blender's UI thread, orbit after orbit.

Background Blender never draws, so this drives the engine's own ``view_update`` and
``view_draw`` the way the 3D viewport calls them: a region of the given size, a view matrix
that orbits the volume one step per UI frame (60 Hz), a TF edit half-way, then idle frames
until the picture is final. Only the texture upload and the draw itself are left out (they
need a GPU context); every other line of both callbacks runs and is timed.

Usage (a bpy environment with the extension installed, or the checkout's add-on):
    .venv/bin/python tools/bench_viewport.py [--size 256] [--regions 800x600,1920x1080]
        [--scale 0.5] [--frames 90] [--device CPU] [--results DIR] [--tag cpu-2c]
Writes viewport_<tag>.csv: one row per callback call (region, phase, callback, ms, what was
drawn), and prints the distribution.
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

ROOT = pathlib.Path(__file__).resolve().parent.parent
UI_FRAME_S = 1.0 / 60.0


class Driver:
    """The engine's viewport callbacks on a stand-in for ``self`` and ``context``: a region,
    its view, the scene; ``_draw`` records the picture instead of uploading it."""

    def __init__(self, addon, scene, width: int, height: int):
        import mathutils
        self._mathutils = mathutils
        cls = addon.engine.HyvolRenderEngine
        self.engine = types.SimpleNamespace(_view_key=None, _view_print=None, _worker=None, _texture=None,
                                             _texture_of=None)
        self.drawn = []          # the pictures drawn, in order
        self.reports = []        # (level, message) the engine reported
        self.redraws = 0
        e = self.engine
        e.tag_redraw = self._tag_redraw
        e.report = lambda level, msg: self.reports.append((sorted(level)[0], msg))
        e._draw = lambda context, pic: self.drawn.append(pic)
        self._update, self._draw_cb = cls.view_update, cls.view_draw
        self.scene = scene
        self.region = types.SimpleNamespace(width=width, height=height)
        self.rv3d = types.SimpleNamespace(view_matrix=mathutils.Matrix(), window_matrix=mathutils.Matrix(),
                                          is_perspective=True)
        self.context = types.SimpleNamespace(region=self.region, region_data=self.rv3d, scene=scene)

    def _tag_redraw(self):
        self.redraws += 1

    @property
    def worker(self):
        return self.engine._worker

    def look(self, eye, target, lens_deg: float = 40.0, near: float = 0.01, far: float = 1000.0):
        """Point the view from ``eye`` at ``target`` with a perspective projection."""
        M, V = self._mathutils.Matrix, self._mathutils.Vector
        eye, target = V(eye), V(target)
        rot = (target - eye).to_track_quat("-Z", "Y").to_matrix().to_4x4()
        self.rv3d.view_matrix = (M.Translation(eye) @ rot).inverted()
        aspect = self.region.width / self.region.height
        f = 1.0 / math.tan(math.radians(lens_deg) / 2)
        self.rv3d.window_matrix = M(((f / aspect, 0, 0, 0), (0, f, 0, 0),
                                     (0, 0, (far + near) / (near - far), 2 * far * near / (near - far)),
                                     (0, 0, -1, 0)))

    def update(self):
        import bpy
        t0 = time.perf_counter()
        self._update(self.engine, self.context, bpy.context.evaluated_depsgraph_get())
        return (time.perf_counter() - t0) * 1e3

    def draw(self):
        import bpy
        t0 = time.perf_counter()
        self._draw_cb(self.engine, self.context, bpy.context.evaluated_depsgraph_get())
        return (time.perf_counter() - t0) * 1e3

    def settle(self, timeout: float = 120.0):
        """Draw at the UI's rate until the worker is idle and its last picture drawn."""
        end = time.perf_counter() + timeout
        while time.perf_counter() < end:
            self.draw()
            if self.worker is not None and not self.worker.busy:
                self.draw()
                return True
            time.sleep(UI_FRAME_S)
        return False

    def close(self):
        if self.worker is not None:
            self.worker.close()


def load_addon():
    """The installed extension if there is one, else the checkout's add-on."""
    import addon_utils
    for mod in addon_utils.modules():
        if mod.__name__.endswith(".hyvol"):
            addon_utils.enable(mod.__name__, default_set=True)
            return importlib.import_module(mod.__name__)
    sys.path.insert(0, str(ROOT))
    addon = importlib.import_module("addon")
    addon.register()
    return addon


def orbit(driver: Driver, centre, radius: float, frames: int, rows: list, region: str, tf_edit=None):
    """``frames`` UI frames of orbiting (one view step each), ``tf_edit()`` half-way."""
    for i in range(frames):
        t0 = time.perf_counter()
        a = 2 * math.pi * i / frames
        driver.look((centre[0] + radius * math.cos(a), centre[1] + radius * math.sin(a), centre[2] + 0.4 * radius),
                    centre)
        phase = "orbit"
        if tf_edit is not None and i == frames // 2:
            tf_edit()
            rows.append(dict(region=region, phase="tf-edit", callback="view_update", ms=driver.update(),
                             drawn_factor="", drawn_ms=""))
            phase = "tf-edit"
        n = len(driver.drawn)
        ms = driver.draw()
        pic = driver.drawn[-1] if len(driver.drawn) > n else None
        rows.append(dict(region=region, phase=phase, callback="view_draw", ms=ms,
                         drawn_factor=pic.factor if pic else "", drawn_ms=round(pic.ms, 2) if pic else ""))
        time.sleep(max(0.0, UI_FRAME_S - (time.perf_counter() - t0)))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--size", type=int, default=256, help="side of the generated nbody volume")
    p.add_argument("--regions", default="800x600,1920x1080")
    p.add_argument("--scale", type=float, default=0.5, help="the scene's viewport scale")
    p.add_argument("--frames", type=int, default=90, help="UI frames of orbiting per region")
    p.add_argument("--device", default="CPU")
    p.add_argument("--results", default=None, help="folder of the CSV (default: bench/results/<tag>)")
    p.add_argument("--tag", default="cpu-2c")
    args = p.parse_args([a for a in (argv or sys.argv[1:]) if a != "--"])
    import bpy
    import numpy as np
    addon = load_addon()
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = "HYVOL"
    scene.hyvol.device = args.device
    scene.hyvol.viewport_scale = args.scale
    bpy.ops.hyvol.add_generated(kind="nbody", size=args.size, seed=1)
    vol = bpy.context.active_object
    vol.hyvol.tf_range = (0.0, 60.0)
    bpy.context.view_layer.update()
    ext = np.asarray(addon.scene.volume(vol).extent)
    centre, radius = tuple(0.5 * ext), 1.6 * float(np.linalg.norm(ext))
    ramp = vol.hyvol.tf_texture.color_ramp

    def tf_edit():
        el = ramp.elements.new(0.4)
        el.color = (1.0, 0.3, 0.1, 0.5)

    rows = []
    for region in args.regions.split(","):
        w, h = map(int, region.split("x"))
        addon.cache.CACHE.clear()              # every region starts cold: read, index, kernels
        d = Driver(addon, scene, w, h)
        d.look((centre[0] + radius, centre[1], centre[2] + 0.4 * radius), centre)
        t0 = time.perf_counter()
        rows.append(dict(region=region, phase="cold", callback="view_draw", ms=d.draw(), drawn_factor="", drawn_ms=""))
        d.settle()
        cold_s = time.perf_counter() - t0
        orbit(d, centre, radius, args.frames, rows, region, tf_edit)
        t1 = time.perf_counter()
        d.settle()
        rows.append(dict(region=region, phase="settle", callback="view_draw", ms=0.0, drawn_factor=d.drawn[-1].factor,
                         drawn_ms=round((time.perf_counter() - t1) * 1e3, 2)))
        print(f"{region}: cold picture after {cold_s:.2f} s; worker frames {d.worker.frames}; reports {d.reports}")
        d.close()
    stamp = datetime.date.today().isoformat()
    out = pathlib.Path(args.results or ROOT / "bench" / "results" / args.tag) / f"viewport_{args.tag}.csv"
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out, "w", newline="") as f:
        wr = csv.DictWriter(f, fieldnames=["date", "host", "blender", "size", "scale", *rows[0].keys()])
        wr.writeheader()
        for r in rows:
            wr.writerow(dict(date=stamp, host=args.tag, blender=bpy.app.version_string, size=args.size,
                             scale=args.scale, **{k: (round(v, 3) if isinstance(v, float) else v) for k, v in r.items()}))
    for region in args.regions.split(","):
        ms = np.array([r["ms"] for r in rows if r["region"] == region and r["callback"] == "view_draw"
                       and r["phase"] != "settle"])
        up = [r["ms"] for r in rows if r["region"] == region and r["callback"] == "view_update"]
        first = [r["drawn_ms"] for r in rows if r["region"] == region and r["drawn_factor"] not in ("", 1)]
        full = [r["drawn_ms"] for r in rows if r["region"] == region and r["drawn_factor"] == 1 and r["phase"] != "settle"]
        print(f"{region}: view_draw ms p50 {np.median(ms):.2f} p95 {np.percentile(ms, 95):.2f} max {ms.max():.2f} "
              f"({len(ms)} calls); view_update max {max(up, default=0):.2f}; coarse pictures {len(first)} "
              f"(median age {np.median(first) if first else float('nan'):.0f} ms), full {len(full)}")
    print(f"wrote {out}")
    addon.unregister()


if __name__ == "__main__":
    main()
