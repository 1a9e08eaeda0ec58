"""What a Blender user would pick instead: Cycles CPU on the same volume (as a VDB in a Volume
object, Principled Volume driven by the same TF through a colour ramp), at the same
resolution and camera, against hyvol's Warp CPU backend on the same machine in the same run.
Both are compared with the float64 reference (step 0.125, every ``--stride``-th pixel).

Cycles is stochastic: it renders twice with different seeds; the noise column is the
per-pixel standard deviation of one image, estimated from the two (std of the difference
over sqrt 2).
"""
from __future__ import annotations

import json
import pathlib
import subprocess
import sys
import tempfile

import numpy as np

from . import _plots, _reference, _scenes
from ._common import machine_fields

MAX_STOPS = 32          # Blender's colour ramp holds at most 32 elements


def add_arguments(p):
    _scenes.add_common(p, "bonsai", res=512, repeat=3)
    p.add_argument("--samples", type=int, default=16, help="Cycles samples per pixel")
    p.add_argument("--methods", default="hybrid-pc,naive", help="hyvol methods to time")
    p.add_argument("--stride", type=int, default=4, help="reference pixel lattice stride")
    p.add_argument("--timeout", type=float, default=900, help="seconds the Blender process may take")


def ramp_stops(tf) -> list[list[float]]:
    """The TF as colour-ramp stops ``[u, r, g, b, a]``: its entries where the piecewise-linear
    curve bends (exact when there are at most 32), else 32 evenly spaced entries."""
    rgba = tf.rgba.astype(np.float64)
    n = tf.n
    bend = np.flatnonzero(np.abs(rgba[2:] - 2 * rgba[1:-1] + rgba[:-2]).max(axis=1) > 1e-6) + 1
    keep = np.unique(np.concatenate([[0, n - 1], bend]))
    if keep.size > MAX_STOPS:
        keep = np.unique(np.round(np.linspace(0, n - 1, MAX_STOPS)).astype(int))
    return [[(i + 0.5) / n, *map(float, rgba[i])] for i in keep]


def cycles_render(vol, tf, cam, samples: int, seeds, timeout: float):
    """Render with Cycles in a child process: ``(images by seed, info dict)``."""
    with tempfile.TemporaryDirectory(prefix="hyvol-cycles-") as work:
        np.save(f"{work}/voxels.npy", np.asarray(vol.data, dtype=np.float32))
        spec = {"work": work, "voxels": f"{work}/voxels.npy", "spacing": list(vol.spacing),
                "tf_range": list(tf.range), "stops": ramp_stops(tf), "camera": cam.to_dict(),
                "res": cam.width, "samples": samples, "seeds": list(seeds)}
        pathlib.Path(f"{work}/spec.json").write_text(json.dumps(spec))
        script = pathlib.Path(__file__).with_name("_cycles_scene.py")
        p = subprocess.run([sys.executable, str(script), f"{work}/spec.json"], capture_output=True,
                           text=True, timeout=timeout)
        if p.returncode != 0:
            tail = (p.stderr.strip().splitlines() or ["no output"])[-1]
            raise RuntimeError(f"Cycles process failed: {tail}")
        info = json.loads(p.stdout.strip().splitlines()[-1])
        images = {s: np.load(f"{work}/cycles_{s}.npy") for s in seeds}
    return images, info


def run(args) -> int:
    import hyvol
    fields = machine_fields()
    rows, shown = [], []
    for name in _scenes.names(args.datasets):
        vol = _scenes.load(name, args.data)
        tf = _scenes.tf_for(vol)
        cam = _scenes.camera(vol, args.res)
        print(f"  {vol.name}: float64 reference (step 0.125, stride {args.stride})", flush=True)
        ref = _reference.reference(vol, tf, cam, 0.125, args.stride)
        base = {**_scenes.describe(vol), "tf": tf.name, "camera": _scenes.cam_text(cam), "res": args.res}
        try:
            imgs, info = cycles_render(vol, tf, cam, args.samples, (1, 2), args.timeout)
        except (RuntimeError, subprocess.TimeoutExpired, OSError) as e:
            print(f"  Cycles: {e}", flush=True)
            rows.append({**base, "renderer": "cycles", "method": "", "note": str(e)[:200]})
            imgs, info = None, None
        if imgs:
            a, b = imgs[1], imgs[2]
            noise = float(np.std(a.astype(np.float64) - b) / np.sqrt(2))
            lat = _reference.on_lattice(a, args.stride)
            ms = min(f["ms"] for f in info["frames"])
            rows.append({**base, "renderer": "cycles", "method": f"cycles {info['blender']}", "backend": "cpu",
                         "samples_per_pixel": args.samples, "frame_ms": ms,
                         "first_frame_ms": info["frames"][0]["ms"], "setup_ms": info["setup_ms"],
                         "psnr_db": _reference.psnr(lat, ref), "max_abs": _reference.max_abs(lat, ref),
                         "ssim": _reference.ssim(lat, ref), "noise_std": noise, "threads": info["threads"],
                         "note": "min of 2 seeds; noise = std(seed1 - seed2)/sqrt2"})
            shown.append(("Cycles", a))
            print(f"  Cycles {args.samples} spp: {ms / 1e3:.2f} s, PSNR {rows[-1]['psnr_db']:.1f} dB, "
                  f"noise {noise:.4f}", flush=True)
        for method in _scenes.names(args.methods):
            r = hyvol.Renderer(vol, tf, method, backend="cpu")
            ms, st, (rgba, _) = _scenes.frame_ms(r, cam, args.repeat)
            lat = _reference.on_lattice(rgba, args.stride)
            rows.append({**base, "renderer": "hyvol", "method": method, "backend": st["backend"], "step": st["step"],
                         "frame_ms": ms, "build_ms": r.build_ms, "psnr_db": _reference.psnr(lat, ref),
                         "max_abs": _reference.max_abs(lat, ref), "ssim": _reference.ssim(lat, ref),
                         "noise_std": 0.0, "note": f"median of {args.repeat} after a warm-up frame"})
            shown.append((f"hyvol {method}", rgba))
            print(f"  hyvol {method}: {ms:.1f} ms, PSNR {rows[-1]['psnr_db']:.1f} dB", flush=True)
        cyc = next((x["frame_ms"] for x in rows if x["dataset"] == vol.name and x["renderer"] == "cycles"
                    and x.get("frame_ms")), None)
        for x in rows:
            if x["dataset"] == vol.name and x["renderer"] == "hyvol" and cyc:
                x["speedup_vs_cycles"] = cyc / x["frame_ms"]
        if not args.no_plot and shown:
            _plot(shown, _scenes.png_path(args, "cycles", fields, stem=f"cycles_{name}"), fields, vol.name, args)
        shown = []
    _scenes.write(args, "cycles", rows, fields)
    return 0


def _plot(shown, path, fields, name, args):
    plt = _plots.pyplot()
    if plt is None:
        return
    fig, axes = plt.subplots(1, len(shown), figsize=(3.2 * len(shown), 3.4))
    for ax, (label, img) in zip(np.atleast_1d(axes), shown):
        ax.imshow(_plots.tone(img))
        ax.set_title(label, fontsize=8)
        ax.axis("off")
    _plots.save(fig, path, fields, f"{name} at {args.res}², Cycles {args.samples} spp vs hyvol Warp CPU")
