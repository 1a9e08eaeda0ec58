"""hyvol against a peer renderer on the same machine, scenes and image size, one row per
renderer and filter: NanoVDB's hierarchical DDA on the card (``--peers nanovdb``: ``nvdb_dvr``,
a separate program written to DESIGN.md's contract; ``--nvdb``), or VTK's CPU ray caster
(``--peers vtk``: ``vtkFixedPointVolumeRayCastMapper`` in this process, timed frame by frame
in turn with hyvol's renderers, and with each picture's PSNR against a fine float64 reference).

Both renderers read the same bytes (bonsai and aneurism from --data, every other scene dumped
by hyvol into --work as an .npy), the TF and camera hyvol writes as JSON, step and ERT alike.
Times: hyvol's ``render_ms`` and nvdb_dvr's ``ms_median`` are both CUDA events around the
kernel (median of --repeat frames after warm-up). ``samples`` are the volume reconstructions
of one counted frame, ``oracle`` the samples that are not empty (hyvol's oracle count; the
peer's own count of non-empty samples for its rows). ``max_abs_diff_vs_naive``: each hyvol
row against hyvol ``naive`` of its filter, each peer row against hyvol ``naive sw`` (the peer
samples in software; VTK's 8-bit RGB against naive sw's premultiplied RGB). ``psnr_db`` (with
``--peers vtk``): RGB against ``hyvol.reference`` at step --reference-step, ERT off, on every
--reference-stride-th pixel. ``vs_best_peer``: the best peer variant's time over the row's.
"""
from __future__ import annotations

import json
import os
import pathlib
import shutil
import statistics
import subprocess
import tempfile
import time

import numpy as np

from . import _plots, _scenes
from ._common import machine_fields

SCENES = "bonsai,aneurism,smoke,nbody-1024,nbody-2048"
FIG5_N = 1024


def add_arguments(p):
    _scenes.add_common(p, SCENES, res=2160, repeat=10)
    p.add_argument("--fig5", action="store_true",
                   help=f"add the paper's Fig. 5 sweeps at {FIG5_N}^3 (clusters-grow, clusters-many)")
    p.add_argument("--methods", default="naive,hybrid-pc", help="hyvol methods (naive is the reference)")
    p.add_argument("--filters", default="hw,sw", help="hyvol filters (sw is the peer's reference)")
    p.add_argument("--peers", default="nanovdb", help="comma-separated: nanovdb (CUDA), vtk (CPU)")
    p.add_argument("--reference-step", type=float, default=0.25, help="the PSNR reference's step (--peers vtk)")
    p.add_argument("--reference-stride", type=int, default=4, help="every n-th pixel in the PSNR reference")
    p.add_argument("--nvdb", default=os.environ.get("HYVOL_NVDB_DVR") or shutil.which("nvdb_dvr"),
                   help="the nvdb_dvr program (default: HYVOL_NVDB_DVR, else nvdb_dvr on PATH)")
    p.add_argument("--nvdb-methods", default="hdda,hdda-lb4,hdda-1acc", help="nvdb_dvr variants (one grid build)")
    p.add_argument("--nvdb-device", default="cuda", choices=("cuda", "cpu"))
    p.add_argument("--nvdb-timeout", type=float, default=300.0, help="seconds one nvdb_dvr run may take")
    p.add_argument("--step", type=float, default=1.0)
    p.add_argument("--ert", type=float, default=0.99)
    p.add_argument("--work", default=None, help="folder for the dumped volumes, TFs, cameras and peer images")


def scene_names(args) -> list[str]:
    import argparse
    from . import fig5
    names = _scenes.names(args.datasets)
    if args.fig5:
        defaults = argparse.ArgumentParser()
        fig5.add_arguments(defaults)
        names += fig5.sweep(defaults.parse_args(["--n", str(FIG5_N)]))
    return names


def run(args) -> int:
    from ..errors import HyvolError
    from . import _vtk_peer
    args.peer_list = _scenes.names(args.peers)
    unknown = set(args.peer_list) - {"nanovdb", "vtk"}
    if unknown or not args.peer_list:
        raise HyvolError(f"bench peers: --peers takes nanovdb and/or vtk, not {args.peers!r}")
    if "nanovdb" in args.peer_list and (args.nvdb is None or not pathlib.Path(args.nvdb).is_file()):
        raise HyvolError("bench peers needs the nvdb_dvr program: pass --nvdb PATH or set HYVOL_NVDB_DVR "
                         "(built from the NanoVDB peer's Makefile)")
    if "vtk" in args.peer_list and not _vtk_peer.available():
        raise HyvolError("bench peers --peers vtk needs VTK (pip install vtk)")
    _scenes.resolve_backend(args)
    if "naive" not in _scenes.names(args.methods):
        raise HyvolError("bench peers: --methods must include naive (every row is compared against it)")
    if "sw" not in _scenes.names(args.filters):
        raise HyvolError("bench peers: --filters must include sw (the peer's rows are compared against naive sw)")
    filters = [f for f in _scenes.names(args.filters) if args.backend == "cuda" or f == "sw"]
    fields = machine_fields()
    sink = _scenes.Sink(args, "peers", fields)
    work = pathlib.Path(args.work or tempfile.mkdtemp(prefix="hyvol-peers-"))
    work.mkdir(parents=True, exist_ok=True)
    rows = []
    for name in scene_names(args):
        new = scene_rows(name, args, filters, work)
        sink.add(new)
        rows += new
    if not args.no_plot:
        _plot(rows, _scenes.png_path(args, "peers", fields), fields)
    return 0


def scene_rows(name: str, args, filters: list[str], work: pathlib.Path) -> list[dict]:
    import hyvol
    t0 = time.perf_counter()
    vol = _scenes.load(name, args.data)
    tf, cam = _scenes.tf_for(vol), _scenes.camera(vol, args.res)
    base = dict(scene=name, dims="x".join(map(str, vol.dims)), res=args.res)
    print(f"{name}: {vol!r}, {args.res}x{args.res}, ready in {time.perf_counter() - t0:.1f} s", flush=True)

    hy, images, vtk = [], {}, None
    if "vtk" in args.peer_list:
        from ._vtk_peer import VtkPeer
        vtk = dict(peer=VtkPeer(vol, tf, cam, args.step), times=[])
        vtk["peer"].frame_ms()                       # warm: VTK's tables and threads
    for method in _scenes.names(args.methods):
        t = time.perf_counter()
        index = hyvol.build(vol, tf, method) if method != "naive" else vol
        build_ms = (time.perf_counter() - t) * 1e3 if method != "naive" else 0.0
        mine = [(filt, hyvol.Renderer(index, tf, method, backend=args.backend, filter=filt)) for filt in filters]
        times = {filt: [] for filt, _ in mine}
        for filt, r in mine:
            r.render(cam, step=args.step, ert=args.ert)   # warm: uploads, kernels, leaf order
        # Frame by frame in turn, so a busy spell of the host falls on every renderer alike.
        for _ in range(max(1, args.repeat)):
            for filt, r in mine:
                times[filt].append(r.render(cam, step=args.step, ert=args.ert)[1]["render_ms"])
            if vtk is not None:
                vtk["times"].append(vtk["peer"].frame_ms())
        for filt, r in mine:
            rgba, st, _ = r.render(cam, step=args.step, ert=args.ert)
            _, counted, _ = r.render(cam, step=args.step, ert=args.ert, counters=True)
            images[(method, filt)] = rgba
            ms = statistics.median(times[filt])
            hy.append(dict(renderer=f"hyvol-{method}", filter=filt, ms_median=ms, ms_min=min(times[filt]),
                           samples=counted["samples"], oracle=counted["oracle"], build_ms=build_ms,
                           device=st["backend"], grid_bytes=""))
            print(f"  hyvol-{method} {filt}: {ms:.3f} ms, {counted['samples'] / 1e6:.2f} M samples", flush=True)
        del mine, r, index
    for h in hy:
        h["max_abs_diff_vs_naive"] = _diff(images[(h["renderer"][6:], h["filter"])], images[("naive", h["filter"])])

    peer = []
    if "nanovdb" in args.peer_list:
        peer += nanovdb_rows(name, vol, tf, cam, args, work, images[("naive", "sw")])
    if vtk is not None:
        peer += vtk_rows(vtk, vol, tf, cam, args, images, hy)
    oracle = hy[0]["oracle"]
    best = min((p["ms_median"] for p in peer if p["renderer"] != "nanovdb-naive"), default=None)
    del vol, images
    out = []
    for e in peer + hy:
        out.append({**base, "psnr_db": "", **e,
                    "samples_per_oracle": e["samples"] / oracle if oracle and e["samples"] != "" else "",
                    "vs_best_peer": best / e["ms_median"] if best and e["ms_median"] else ""})
    return out


def nanovdb_rows(name, vol, tf, cam, args, work: pathlib.Path, naive_sw: np.ndarray) -> list[dict]:
    """Run nvdb_dvr once for every variant on the scene's bytes; its rows, with each image's
    difference to hyvol ``naive sw``. A peer that fails or runs out of time gives no rows and
    says why (the scene's hyvol rows stand)."""
    dumped = None
    if name in _scenes.RAW and _scenes.data_dir(args.data) is not None:
        volume_path = _scenes.data_dir(args.data) / _scenes.RAW[name]
    else:
        dumped = volume_path = work / f"{name}.npy"
        np.save(volume_path, np.ascontiguousarray(vol.data))
    tf_path, cam_path = work / f"{name}_tf.json", work / f"{name}_camera.json"
    tf.save(tf_path)
    cam.save(cam_path)
    methods = _scenes.names(args.nvdb_methods)
    pattern = work / f"{name}_nvdb_{{method}}.npy"
    cmd = [str(args.nvdb), str(volume_path), "--tf", str(tf_path), "--camera", str(cam_path),
           "--spacing", ",".join(repr(float(s)) for s in vol.spacing), "--method", ",".join(methods),
           "--device", args.nvdb_device, "--step", repr(args.step), "--ert", repr(args.ert),
           "--repeat", str(args.repeat), "--warmup", "3", "--out", str(pattern)]
    t = time.perf_counter()
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=args.nvdb_timeout)
    except subprocess.TimeoutExpired:
        print(f"  nanovdb: no rows ({name} ran past --nvdb-timeout {args.nvdb_timeout:g} s)", flush=True)
        return []
    finally:
        if dumped is not None:
            dumped.unlink(missing_ok=True)
    stats = [json.loads(line) for line in p.stdout.splitlines() if line.startswith("{")]
    if p.returncode != 0 or len(stats) != len(methods):
        why = (p.stderr.strip().splitlines() or [f"exit {p.returncode}"])[-1]
        print(f"  nanovdb: no rows ({why})", flush=True)
        return []
    rows = []
    for s in stats:
        img_path = pathlib.Path(str(pattern).replace("{method}", s["renderer"].split("-", 1)[1]))
        img = np.load(img_path)
        img_path.unlink()
        rows.append(dict(renderer=s["renderer"], filter="sw", ms_median=s["ms_median"], ms_min=s["ms_min"],
                         samples=s["samples"], oracle=s["nonempty"], build_ms=s["host_build_ms"],
                         device=s["device"], grid_bytes=s["grid_bytes"], max_abs_diff_vs_naive=_diff(img, naive_sw)))
        print(f"  {s['renderer']}: {s['ms_median']:.3f} ms, {s['samples'] / 1e6:.2f} M samples", flush=True)
    print(f"  nanovdb: {len(rows)} variants in {time.perf_counter() - t:.1f} s "
          f"({stats[0]['leaves']} leaves, {stats[0]['grid_bytes'] / 2**20:.1f} MiB)", flush=True)
    return rows


def vtk_rows(vtk, vol, tf, cam, args, images, hy) -> list[dict]:
    """VTK's row, and every row's PSNR against the float64 reference (hyvol's rows get theirs
    written in place)."""
    from ..reference import march
    t = time.perf_counter()
    ref, _, _ = march(vol, tf, cam, step=args.reference_step, ert=1.0, stride=args.reference_stride)
    ref = ref[..., :3]
    k = args.reference_stride

    def psnr(rgb):
        mse = float(np.mean((np.asarray(rgb[::k, ::k, :3], np.float64) - ref) ** 2))
        return 10.0 * np.log10(1.0 / mse) if mse > 0 else float("inf")

    for h in hy:
        h["psnr_db"] = psnr(images[(h["renderer"][6:], h["filter"])])
    p = vtk["peer"]
    picture = p.picture()
    ms = statistics.median(vtk["times"])
    print(f"  vtk-fixedpoint: {ms:.3f} ms on {p.threads} threads, PSNR {psnr(picture):.1f} dB "
          f"(reference in {time.perf_counter() - t:.1f} s)", flush=True)
    return [dict(renderer="vtk-fixedpoint", filter="sw", ms_median=ms, ms_min=min(vtk["times"]), samples="",
                 oracle="", build_ms="", device=f"cpu ({p.threads} threads)", grid_bytes="",
                 max_abs_diff_vs_naive=_diff(picture, images[("naive", "sw")][..., :3]), psnr_db=psnr(picture))]


def _diff(img: np.ndarray, ref: np.ndarray) -> float:
    return float(np.abs(np.asarray(img, np.float32) - ref).max())


def _plot(rows, path, fields):
    plt = _plots.pyplot()
    if plt is None or not rows:
        return
    scenes = list(dict.fromkeys(r["scene"] for r in rows))
    names = list(dict.fromkeys(f"{r['renderer']} {r['filter']}" if r["renderer"].startswith("hyvol") else r["renderer"]
                               for r in rows))

    def ms(scene, label):
        return next((r["ms_median"] for r in rows if r["scene"] == scene and
                     (f"{r['renderer']} {r['filter']}" if r["renderer"].startswith("hyvol") else r["renderer"]) == label),
                    None)

    fig, ax = plt.subplots(figsize=(max(6.0, 1.3 * len(scenes) + 3), 4))
    _plots.grouped_bars(ax, scenes, {n: [ms(s, n) for s in scenes] for n in names}, log=True,
                        ylabel="frame time (ms, kernel)")
    ax.set_title(f"{rows[0]['res']}², step 1, ERT 0.99: hyvol against NanoVDB's HDDA", fontsize=9)
    _plots.save(fig, path, fields, "Peers")
