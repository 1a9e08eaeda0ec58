"""`hyvol render VOLUME --camera CAM.json --out IMG`: one frame to .npy / .exr / .png (DESIGN.md §8).

A numbered VOLUME (``smoke_####.vdb``, or ``smoke_0001.vdb`` with ``--frames 1-100``) renders
one image per file to ``--out out_####.png``; the next file is read and indexed while the
current one renders (``hyvol.sequence.frames``). The camera and the default TF are those of
the first frame: a frame whose box moved (a VDB's bounding box grows with a simulation) is
seen from the same place in the source's world.
"""
from __future__ import annotations

import os
import time

import numpy as np

from .. import progress
from ..errors import HyvolError
from .common import add_tf_arg, add_volume_args, bar, load_tf, load_volume, progress_bar


def add_parser(sub):
    from .. import METHODS   # the public names: building the parser loads no native module
    p = sub.add_parser("render", help="render one frame (premultiplied linear RGBA)")
    add_volume_args(p)
    add_tf_arg(p)
    p.add_argument("--camera", required=True, metavar="CAM.json", help="camera JSON (volume space)")
    p.add_argument("--method", default="hybrid-pc", choices=list(METHODS))
    p.add_argument("--backend", default="auto", choices=("auto", "cuda", "cpu"))
    p.add_argument("--filter", default="sw", choices=("sw", "hw"))
    p.add_argument("--step", type=float, default=1.0, help="sample distance in voxels (default 1)")
    p.add_argument("--ert", type=float, default=0.99, help="early ray termination opacity (1 turns it off)")
    p.add_argument("--out", required=True, metavar="IMG",
                   help="output image: .npy, .exr or .png (for several frames a name with #### for the number)")
    p.add_argument("--frames", metavar="A-B",
                   help="render frames A to B of a numbered volume sequence, e.g. 1-100, 1-100:2 or 1,5,9 "
                        "(default for a VOLUME with ####: every file found)")
    p.add_argument("--background", metavar="R,G,B",
                   help="composite over this opaque linear colour (default: transparent black)")
    p.add_argument("--stats", metavar="S.json", help="write the stats JSON here")
    p.add_argument("--counts", metavar="C.npy",
                   help="write per-pixel counters here: int32 (2, H, W), [samples, steps]")
    p.add_argument("--max-samples", type=float, metavar="N",
                   help="refuse a frame that may take more samples than this (default 2^36; hyvol.limits)")
    p.add_argument("--max-device-memory", metavar="SIZE",
                   help="refuse an upload that takes the CUDA engine past this much card memory, e.g. 8G "
                        "(default: what the card has free)")
    p.set_defaults(command="render")


def _colour(text):
    try:
        c = np.array([float(x) for x in text.split(",")], dtype=np.float64)
    except ValueError:
        c = np.zeros(0)
    if c.shape != (3,) or not np.all((c >= 0) & (c <= 1)):
        raise HyvolError(f"--background must be three numbers in [0, 1] like 0.02,0.02,0.03, got {text!r}")
    return c.astype(np.float32)


def run(args) -> int:
    if args.frames is not None or "#" in os.path.basename(args.volume):
        return _run_frames(args)
    from ..camera import Camera
    from ..files import check_outputs, write_json
    from ..rendering import Renderer
    from ..rendering.image_io import OutputError, check_out, save_image, save_npy
    check_out(args.out)
    check_outputs({"--out": args.out, "--stats": args.stats, "--counts": args.counts},
                  [args.volume, args.tf, args.camera])
    if args.counts and not args.counts.lower().endswith(".npy"):
        raise OutputError(f"--counts must end in .npy, got {os.path.basename(args.counts)!r}")
    background = _colour(args.background) if args.background else None
    camera = Camera.load(args.camera)
    counters = bool(args.stats or args.counts)
    with progress_bar(os.path.basename(args.volume)):
        task = progress.current()
        with task.span(0.0, 0.3, "reading"):
            vol = load_volume(args)
            tf = load_tf(args, vol)
        with task.span(0.3, 0.6, "index"):
            renderer = Renderer(vol, tf, args.method, backend=args.backend, filter=args.filter)
        with task.span(0.6, 1.0, "rendering"):
            rgba, stats, counts = renderer.render(camera, step=args.step, ert=args.ert, counters=counters)
    _write(args, args.out, args.stats, args.counts, rgba, stats, counts, background)
    print(f"rendered {vol.name or vol.source} {stats['width']}x{stats['height']} with {stats['method']} "
          f"({stats['backend']}, {stats['filter']}) in {stats['render_ms']:.1f} ms "
          f"(index {stats['build_ms']:.1f} ms) -> {args.out}")
    if counters:
        print(f"samples {stats['samples']}, steps {stats['steps']}")
    return 0


def _write(args, out, stats_path, counts_path, rgba, stats, counts, background):
    from ..files import write_json
    from ..rendering.image_io import save_image, save_npy
    if background is not None:
        # Premultiplied colour composites over an opaque background as C + (1 - A)·B.
        rgba = rgba.copy()
        rgba[..., :3] += (1.0 - rgba[..., 3:4]) * background
        rgba[..., 3] = 1.0
    save_image(out, rgba)
    if counts_path:
        save_npy(counts_path, np.stack([counts["samples"], counts["steps"]]).astype(np.int32))
    if stats_path:
        write_json(stats_path, stats)


def _numbered(option, text):
    """The Sequence an output option names (``out_####.png``), or a one-line error."""
    from ..rendering.image_io import OutputError
    from ..sequence import Sequence
    if text is None:
        return None
    if "#" not in os.path.basename(text):
        raise OutputError(f"with several frames, {option} names each frame's file with #### for its number "
                          f"(e.g. out_####.png), got {os.path.basename(text)!r}")
    return Sequence.parse(text)


def _run_frames(args) -> int:
    from .. import io, sequence
    from ..camera import Camera
    from ..errors import VolumeError
    from ..files import check_outputs
    from ..rendering.image_io import OutputError, check_out
    from .common import load_settings
    seq = sequence.Sequence.parse(args.volume)
    if seq is None:
        raise VolumeError(f"--frames needs a numbered volume file (smoke_0001.vdb or smoke_####.vdb), got "
                          f"{os.path.basename(args.volume)!r}")
    numbers = sequence.parse_frames(args.frames) if args.frames is not None else seq.numbers()
    if not numbers:
        raise VolumeError(f"no file of the sequence {seq.pattern} exists")
    paths = seq.check(numbers)
    outs = {opt: _numbered(opt, val) for opt, val in (("--out", args.out), ("--stats", args.stats),
                                                       ("--counts", args.counts))}
    if args.counts and not args.counts.lower().endswith(".npy"):
        raise OutputError(f"--counts must end in .npy, got {os.path.basename(args.counts)!r}")
    check_out(outs["--out"].path(numbers[0]))
    for n, path in zip(numbers, paths):
        check_outputs({opt: s.path(n) for opt, s in outs.items() if s is not None}, [path, args.tf, args.camera])
    background = _colour(args.background) if args.background else None
    camera = Camera.load(args.camera)
    settings = load_settings(args)
    first = io.load(paths[0], **settings)
    tf = load_tf(args, first)
    load = lambda p: first if p is paths[0] else io.load(p, **settings)
    counters = bool(args.stats or args.counts)
    t_all = time.perf_counter()
    done = sequence.render_frames(paths, camera, tf, args.method, args.backend, args.filter, args.step, args.ert,
                                  counters, load)
    frames_bar = bar(total=len(numbers), unit="frame", desc=seq.pattern)
    for n, (path, rgba, stats, counts) in zip(numbers, done):
        if frames_bar is not None:
            frames_bar.update(1)
        stats["frame"] = n
        out = outs["--out"].path(n)
        _write(args, out, outs["--stats"] and outs["--stats"].path(n), outs["--counts"] and outs["--counts"].path(n),
               rgba, stats, counts, background)
        print(f"frame {n}: {os.path.basename(path)} {stats['width']}x{stats['height']} with {stats['method']} "
              f"({stats['backend']}) in {stats['render_ms']:.1f} ms (read {stats['load_ms']:.0f} ms, index "
              f"{stats['build_ms']:.0f} ms, ahead) -> {out}", flush=True)
    if frames_bar is not None:
        frames_bar.close()
    total = time.perf_counter() - t_all
    print(f"rendered {len(numbers)} frames of {seq.pattern} in {total:.2f} s ({total / len(numbers) * 1e3:.1f} ms "
          "per frame)")
    return 0
