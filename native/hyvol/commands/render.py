"""`hyvol render VOLUME --camera CAM.json --out IMG`: one frame to .npy / .exr / .png (DESIGN.md §8)."""
from __future__ import annotations

import numpy as np

from ..errors import HyvolError
from .common import add_tf_arg, add_volume_args, load_tf, load_volume


def add_parser(sub):
    from ..render.frame import METHOD_IDS
    p = sub.add_parser("render", help="render one frame (premultiplied linear RGBA)")
    add_volume_args(p)
    add_tf_arg(p)
    p.add_argument("--camera", required=True, metavar="CAM.json", help="camera JSON (volume space)")
    p.add_argument("--method", default="hybrid-pc", choices=list(METHOD_IDS) + ["auto"])
    p.add_argument("--backend", default="auto", choices=("auto", "cuda", "cpu"))
    p.add_argument("--filter", default="sw", choices=("sw", "hw"))
    p.add_argument("--step", type=float, default=1.0, help="sample distance in voxels (default 1)")
    p.add_argument("--ert", type=float, default=0.99, help="early ray termination opacity (1 turns it off)")
    p.add_argument("--out", required=True, metavar="IMG", help="output image: .npy, .exr or .png")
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
    from ..camera import Camera
    from ..files import check_outputs, write_json
    from ..render import Renderer
    from ..render.image_io import OutputError, check_out, save_image, save_npy
    check_out(args.out)
    check_outputs({"--out": args.out, "--stats": args.stats, "--counts": args.counts},
                  [args.volume, args.tf, args.camera])
    if args.counts and not args.counts.lower().endswith(".npy"):
        raise OutputError(f"--counts must end in .npy, got {os.path.basename(args.counts)!r}")
    background = _colour(args.background) if args.background else None
    camera = Camera.load(args.camera)
    vol = load_volume(args)
    tf = load_tf(args, vol)
    renderer = Renderer(vol, tf, args.method, backend=args.backend, filter=args.filter)
    counters = bool(args.stats or args.counts)
    rgba, stats, counts = renderer.render(camera, step=args.step, ert=args.ert, counters=counters)
    if background is not None:
        # Premultiplied colour composites over an opaque background as C + (1 - A)·B.
        rgba = rgba.copy()
        rgba[..., :3] += (1.0 - rgba[..., 3:4]) * background
        rgba[..., 3] = 1.0
    save_image(args.out, rgba)
    if args.counts:
        save_npy(args.counts, np.stack([counts["samples"], counts["steps"]]).astype(np.int32))
    if args.stats:
        write_json(args.stats, stats)
    print(f"rendered {vol.name or vol.source} {stats['width']}x{stats['height']} with {stats['method']} "
          f"({stats['backend']}, {stats['filter']}) in {stats['render_ms']:.1f} ms "
          f"(index {stats['build_ms']:.1f} ms) -> {args.out}")
    if counters:
        print(f"samples {stats['samples']}, steps {stats['steps']}")
    return 0
