"""Benchmark of the Blender path as a farm worker meets it: the first F12 of a fresh process.

The extension zip (``make extension``) is installed, the way a user installs it, into a
Blender user folder of its own for each Blender line. Each repeat is then a fresh bpy
process with an empty HOME and an empty extension user folder (no kernel cache): it
enables the extension, imports bonsai with ``bpy.ops.hyvol.import_raw``, points a camera
at it and renders a 512x512 F12 frame on the chosen device (the first F12: index build,
Warp start-up, kernel load, upload and march), then renders the same frame again (warm).
A second fresh process then runs with the same user folder and HOME, so with whatever
kernel cache the first left behind ("warm cache"). Target: the first F12 with an empty HOME
within 1.5x of a warm render. VARIANTS below say what each variant's user folder holds.

Usage: python tools/bench_addon.py [--zip dist/hyvol-0.1.0.zip] [--lines 4.5] [--repeats 3]
                                   [--methods hybrid-pc,naive] [--device CPU] [--res 512]
                                   [--variants shipped,compiled]
Writes bench/results/<device>-<cores>c/addon_first_f12_<device>-<cores>c.csv (machine, card and date in every row).
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
BONSAI = ROOT.parent / "shared" / "data" / "bonsai_256x256x256_uint8.raw"
ADDON = "bl_ext.user_default.hyvol"
LINES = {"4.2": ROOT / ".venv-blender-4.2", "4.5": ROOT / ".venv", "5.2": ROOT / ".venv-blender-5.2"}


def child_install(zip_path: str) -> dict:
    import bpy
    r = bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
    return {"installed": sorted(r) == ["FINISHED"]}


def child_render(method: str, device: str, res: int, out: pathlib.Path) -> dict:
    t_start = time.perf_counter()
    import importlib
    import bpy
    import addon_utils
    addon_utils.enable(ADDON, default_set=True)
    hv = importlib.import_module(ADDON)
    t_enabled = time.perf_counter()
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
    hv.api.look_at(cam, vol, direction=(1.0, -0.8, 0.35), distance=560.0)
    t_import = time.perf_counter()
    from hyvol.rendering import warp_backend
    bpy.ops.render.render(write_still=True)
    t_first = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    t_warm = time.perf_counter()
    stats = hv.frame.LAST_STATS.get(vol.name, {})
    return {"start_s": t_enabled - t_start, "import_s": t_import - t0, "first_f12_s": t_first - t_import,
            "warm_f12_s": t_warm - t_first, "kernel_origin": warp_backend.kernel_origin,

            "method_used": stats.get("method"), "backend": stats.get("backend"), "samples": stats.get("samples")}


def run_child(line: str, user: pathlib.Path, home: pathlib.Path, options: list, child: list) -> dict:
    """A fresh bpy process of Blender ``line``: the user folder and HOME given, nothing else."""
    py = LINES[line] / "bin" / "python"
    base = subprocess.run([py, "-c", "import sys; print(sys._base_executable)"], capture_output=True,
                          text=True, check=True).stdout.strip()
    site = subprocess.run([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    # The engine and Warp come from the extension's wheels, not from this environment.
    shadow = user.parent / "site"
    if not shadow.exists():
        shadow.mkdir()
        for entry in pathlib.Path(site).iterdir():
            if not entry.name.lower().startswith(("hyvol", "warp", "_hyvol", "__pycache__")) and entry.suffix != ".pth":
                (shadow / entry.name).symlink_to(entry)
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "BLENDER_", "WARP_"))}
    env.update(HOME=str(home), BLENDER_USER_RESOURCES=str(user), PYTHONPATH=str(shadow), PYTHONWARNINGS="ignore")
    t0 = time.perf_counter()
    p = subprocess.run([base, "-S", "-s", __file__, *map(str, options), "--child", *map(str, child)],
                       capture_output=True, text=True,
                       timeout=1800, env=env)
    wall = time.perf_counter() - t0
    line_out = [ln for ln in p.stdout.splitlines() if ln.startswith("RESULT ")]
    if p.returncode != 0 or not line_out:
        raise SystemExit(f"bench_addon: Blender {line} child failed ({p.returncode}):\n{p.stdout[-2000:]}\n{p.stderr[-2000:]}")
    return {**json.loads(line_out[0][7:]), "process_s": wall}


VARIANTS = {
    "shipped": "the CPU kernels the wheel ships; the installed packages' bytecode already written "
               "(every job on a worker after its first)",
    "first-job": "the CPU kernels the wheel ships; the first process after the install, which also writes "
                 "Python's bytecode of the installed packages",
    "compiled": "no shipped kernels: the first F12 compiles them into the empty cache, as every fresh worker "
                "did before they shipped",
}


def fresh_copy(template: pathlib.Path, run: pathlib.Path, variant: str) -> pathlib.Path:
    """A worker's user folder made from ``template``, and an empty HOME beside it."""
    shutil.copytree(template, run / "user", symlinks=True)
    (run / "home").mkdir()
    if variant == "compiled":
        for shipped in (run / "user").rglob("hyvol/rendering/warp_aot"):
            shutil.rmtree(shipped)
    return run / "user"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--zip", default=str(ROOT / "dist" / "hyvol-0.1.0.zip"))
    ap.add_argument("--lines", default="4.5", help="Blender lines, comma separated (4.2, 4.5, 5.2)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--methods", default="hybrid-pc,naive")
    ap.add_argument("--device", default="CPU", choices=["CPU", "CUDA", "AUTO"])
    ap.add_argument("--res", type=int, default=512)
    ap.add_argument("--variants", default=",".join(VARIANTS), help=", ".join(VARIANTS))
    ap.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        kind, *rest = args.child
        res = child_install(*rest) if kind == "install" else child_render(rest[0], args.device, args.res,
                                                                           pathlib.Path(rest[1]))
        print("RESULT " + json.dumps(res), flush=True)
        return 0

    zip_path = pathlib.Path(args.zip)
    if not zip_path.is_file():
        print(f"bench_addon: {zip_path} is missing (make extension builds it)", file=sys.stderr)
        return 2
    from hyvol.bench import machine_fields, results_dir, write_csv
    rows = []
    opts = ["--device", args.device, "--res", args.res]
    for line in args.lines.split(","):
        if not (LINES[line] / "bin" / "python").exists():
            print(f"bench_addon: Blender {line}: {LINES[line].name} is missing (make setup-blender)", file=sys.stderr)
            return 2
        with tempfile.TemporaryDirectory() as tmp:
            tmp = pathlib.Path(tmp)
            # The install, as a user or `blender --command extension install-file` makes it ...
            installed = tmp / "installed"
            (installed / "home").mkdir(parents=True)
            if not run_child(line, installed / "user", installed / "home", [], ["install", zip_path])["installed"]:
                raise SystemExit(f"bench_addon: the zip did not install into Blender {line}")
            # ... and after one job, which wrote the bytecode; its kernel cache is emptied.
            primed = fresh_copy(installed / "user", tmp / "primed", "shipped")
            run_child(line, primed, tmp / "primed" / "home", opts, ["render", "hybrid-pc", tmp / "primed" / "f12.png"])
            for cache in primed.rglob("warp-kernels"):
                shutil.rmtree(cache)
            for method, variant, rep in ((m, v, r) for m in args.methods.split(",") for v in args.variants.split(",")
                                         for r in range(args.repeats)):
                run = tmp / f"{method}-{variant}-{rep}"
                user = fresh_copy(installed / "user" if variant == "first-job" else primed, run, variant)
                cold = run_child(line, user, run / "home", opts, ["render", method, run / "f12.png"])
                warp_in_home = sum(1 for x in (run / "home").rglob("*") if "warp" in x.name.lower())
                # A second process with the same folders: whatever cache the first left.
                warm = run_child(line, user, run / "home", opts, ["render", method, run / "f12.png"])
                row = {**machine_fields(), "load_1min": round(os.getloadavg()[0], 2), "blender": line,
                       "dataset": BONSAI.name, "width": args.res, "height": args.res, "device": args.device,
                       "method": method, "variant": variant, "repeat": rep, **cold,
                       "warm_cache_first_f12_s": warm["first_f12_s"], "warm_cache_kernel_origin": warm["kernel_origin"],
                       "first_over_warm_cache": cold["first_f12_s"] / warm["first_f12_s"],
                       "first_over_rerender": cold["first_f12_s"] / cold["warm_f12_s"],
                       "warp_files_in_home": warp_in_home}
                rows.append(row)
                print(f"Blender {line} {method:10s} {variant:9s} #{rep}: first F12 {cold['first_f12_s']:.3f} s "
                      f"(kernels {cold['kernel_origin']}); warm cache {warm['first_f12_s']:.3f} s "
                      f"({row['first_over_warm_cache']:.2f}x); re-render {cold['warm_f12_s']:.3f} s "
                      f"({row['first_over_rerender']:.2f}x)", flush=True)
    machine = f"{args.device.lower()}-{os.cpu_count()}c"
    path = write_csv(results_dir(ROOT / "bench" / "results" / machine) / f"addon_first_f12_{machine}.csv",
                     rows)
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
