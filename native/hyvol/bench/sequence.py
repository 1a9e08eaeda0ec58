"""Volume sequences: per-frame time of an N-frame sequence against one file's frame time.

A sequence is made from one volume (``smoke.vdb`` where OpenVDB is there, else a generated
one as .npy): frame k holds its voxels scaled by a slowly changing factor and, for VDB,
moved k voxels along x, so every frame is read, indexed and placed anew, as a simulation
cache's frames are. Timed, in one process:

- ``single``: one file's frame from nothing — read, index, render (the median of a few files);
- ``render``: a frame of a volume already read and indexed (a re-render);
- ``sequence``: ``hyvol.sequence.render_frames`` over all N files, wall time per frame, with
  the next file read and indexed while this one renders.

The target: ``sequence / single`` at most 1.3 (``sequence / render`` is printed too: what the
read-ahead cannot hide).
"""
from __future__ import annotations

import os
import statistics
import tempfile
import time

import numpy as np

from ._common import machine_fields, results_dir, write_csv
from .io import _data_dir, _tag


def add_arguments(p):
    p.add_argument("--frames", type=int, default=100, help="frames in the sequence (default 100)")
    p.add_argument("--format", choices=("auto", "vdb", "npy"), default="auto",
                   help="file format of the frames (auto: vdb where OpenVDB is there)")
    p.add_argument("--source", default=None,
                   help="the volume the frames are made from (default: smoke.vdb of the data folder, else "
                        "gen:nbody:192)")
    p.add_argument("--size", type=int, default=512, help="image side in pixels (default 512)")
    p.add_argument("--method", default="hybrid-pc")
    p.add_argument("--backend", default="auto", choices=("auto", "cuda", "cpu"))
    p.add_argument("--data", default=None, help="folder with the shared volumes (default: HYVOL_DATA or ../shared/data)")
    p.add_argument("--work", default=None, help="folder for the frames (default: a temporary one)")
    p.add_argument("--tag", default=None, help="host kind in the file names (default: from the machine)")
    p.add_argument("--results", default=None, help="results folder (default: bench/results)")
    p.add_argument("--no-plot", action="store_true", help="skip the PNG")


def _has_openvdb() -> bool:
    from ..errors import VolumeError
    from ..vdb import openvdb_module
    try:
        openvdb_module()
        return True
    except VolumeError:
        return False


def _source(args):
    from .. import io
    if args.source:
        return io.load(args.source)
    data = _data_dir(args.data)
    if data is not None and (data / "smoke.vdb").exists() and _has_openvdb():
        return io.load(data / "smoke.vdb")
    return io.load("gen:nbody:192")


def write_frames(vol, folder, n: int, fmt: str) -> list[str]:
    """``n`` numbered files made from ``vol``; returns their paths."""
    os.makedirs(folder, exist_ok=True)
    paths = []
    data = np.asarray(vol.data, dtype=np.float32)
    if fmt == "vdb":
        from ..vdb import openvdb_module
        ov = openvdb_module()
        arr = np.ascontiguousarray(data.transpose(2, 1, 0))
    for k in range(1, n + 1):
        scale = np.float32(0.75 + 0.25 * np.sin(k / 7.0))
        path = os.path.join(folder, f"frame_{k:04d}.{fmt}")
        if fmt == "vdb":
            g = ov.FloatGrid()
            g.name = "density"
            g.copyFromArray(arr * scale, ijk=(k, 0, 0))
            g.transform = ov.createLinearTransform(voxelSize=float(vol.spacing[0]))
            ov.write(path, grids=[g])
            del g
        else:
            np.save(path, data * scale)
        paths.append(path)
    return paths


def run(args) -> int:
    import hyvol
    from .. import sequence
    from ..camera import Camera
    fmt = args.format if args.format != "auto" else ("vdb" if _has_openvdb() else "npy")
    base = _source(args)
    tmp = None if args.work else tempfile.TemporaryDirectory(prefix="hyvol-seq-")
    work = args.work or tmp.name
    t0 = time.perf_counter()
    paths = write_frames(base, work, args.frames, fmt)
    print(f"wrote {len(paths)} {fmt} frames of {base.name} ({'x'.join(map(str, base.dims))}) in "
          f"{time.perf_counter() - t0:.1f} s", flush=True)
    first = hyvol.load(paths[0])
    tf = hyvol.tf.default_for(first)
    camera = Camera.orbit(first, width=args.size, height=args.size)

    # warm up: kernels compiled / the card's context made, before anything is timed
    warm = hyvol.Renderer(hyvol.build(first, tf, args.method), tf, args.method, backend=args.backend)
    warm.render(camera)
    backend = warm.backend.name
    renders = []
    for _ in range(5):
        t = time.perf_counter()
        warm.render(camera)
        renders.append((time.perf_counter() - t) * 1e3)
    singles = []
    for path in paths[1:6]:
        t = time.perf_counter()
        vol = hyvol.load(path)
        r = hyvol.Renderer(hyvol.build(vol, tf, args.method), tf, args.method, backend=backend)
        r.render(sequence.camera_between(camera, first, vol))
        singles.append((time.perf_counter() - t) * 1e3)
    del r, warm

    t = time.perf_counter()
    rows_frames = []
    for path, rgba, st, _ in sequence.render_frames(paths, camera, tf, args.method, backend):
        rows_frames.append(st)
    seq_ms = (time.perf_counter() - t) * 1e3 / len(paths)
    single_ms, render_ms = statistics.median(singles), statistics.median(renders)
    fields = machine_fields()
    row = {**fields, "source": base.name, "dims": "x".join(map(str, base.dims)), "format": fmt,
           "frames": len(paths), "image": f"{args.size}x{args.size}", "method": args.method, "backend": backend,
           "single_ms": round(single_ms, 2), "render_ms": round(render_ms, 2), "sequence_ms": round(seq_ms, 2),
           "load_ms": round(statistics.median(s["load_ms"] for s in rows_frames), 2),
           "build_ms": round(statistics.median(s["build_ms"] for s in rows_frames), 2),
           "sequence_over_single": round(seq_ms / single_ms, 3), "sequence_over_render": round(seq_ms / render_ms, 3)}
    tag = args.tag or _tag(fields)
    out = write_csv(results_dir(args.results, tag) / f"sequence_{tag}.csv", [row])
    print(f"{backend}: {len(paths)} {fmt} frames of {row['dims']} at {row['image']}: sequence {seq_ms:.1f} ms per frame, "
          f"single file {single_ms:.1f} ms (read {row['load_ms']:.1f} + index {row['build_ms']:.1f} + render "
          f"{render_ms:.1f}): {row['sequence_over_single']:.2f}x a single file's frame, "
          f"{row['sequence_over_render']:.2f}x a re-render -> {out}")
    if not args.no_plot:
        plot(out, fields)
    if tmp is not None:
        tmp.cleanup()
    return 0


def plot(csv_path, fields):
    """Bars per run recorded in the CSV: one file's frame, a sequence's frame, a re-render."""
    import csv
    from ._plots import grouped_bars, pyplot, save
    plt = pyplot()
    if plt is None:
        return None
    with open(csv_path) as f:
        rows = list(csv.DictReader(f))
    groups = [f"{r['source'].split(':')[0]} {r['dims']} {r['format']}\n{r['backend']} {r['image']}" for r in rows]
    fig, ax = plt.subplots(figsize=(max(4.0, 1.6 * len(rows)), 3.2))
    grouped_bars(ax, groups, {"single file (read + index + render)": [r["single_ms"] for r in rows],
                              "sequence, per frame": [r["sequence_ms"] for r in rows],
                              "re-render": [r["render_ms"] for r in rows]}, ylabel="ms per frame")
    return save(fig, str(csv_path).replace(".csv", ".png"), fields, f"{rows[-1]['frames']}-frame sequences")
