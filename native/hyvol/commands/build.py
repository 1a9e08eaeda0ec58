"""`hyvol build VOLUME --tf TF.json --method M [--stats S.json] [--leaves L.json] [--eye x,y,z]`."""
from __future__ import annotations

import json

from ..errors import CameraError, VolumeError
from .common import _triple, add_tf_arg, add_volume_args, load_tf, load_volume


def add_parser(sub):
    from ..index import METHODS
    p = sub.add_parser("build", help="build a spatial index and report its size and build times")
    add_volume_args(p)
    add_tf_arg(p)
    p.add_argument("--method", required=True, metavar="M", help="one of " + ", ".join(METHODS) + ", auto")
    p.add_argument("--stats", metavar="S.json", help="write the index statistics as JSON")
    p.add_argument("--leaves", metavar="L.json",
                   help="write the leaves front to back as [[x0,y0,z0,x1,y1,z1], ...] (half-open voxel boxes)")
    p.add_argument("--eye", metavar="x,y,z",
                   help="eye point in volume space that --leaves sorts for (default: in front, looking along +y)")
    p.set_defaults(command="build")


def run(args) -> int:
    from .. import index
    from ..files import check_outputs, write_bytes, write_json
    check_outputs({"--stats": args.stats, "--leaves": args.leaves}, [args.volume, args.tf])
    if args.method != "auto":          # fail before loading the volume
        index.check_method(args.method)
    eye = None
    if args.eye:
        try:
            eye = _triple(args.eye, "--eye", float)
        except VolumeError as e:
            raise CameraError(str(e)) from None
    vol = load_volume(args)
    tf = load_tf(args, vol)
    ix = index.build(vol, tf, args.method)
    s = ix.stats
    print(f"index       {s['method']} on {vol.name or vol.source}")
    print(f"tree        {s['leaves']} leaves, {s['nodes']} nodes, height {s['height_tree']}")
    print(f"size        {s['index_bytes']} bytes ({100 * s['index_bytes'] / s['volume_bytes']:.3f} % of the volume)")
    if s["occupancy"] is not None:
        print(f"occupancy   {100 * s['occupancy']:.4f} % of voxel cells non-empty")
    if s["leaf_fraction"] is not None:
        print(f"leaves hold {100 * s['leaf_fraction']:.3f} % of the volume")
    if s["empty_cell_fraction"] is not None:
        print(f"grid        {100 * s['empty_cell_fraction']:.2f} % of 16^3 cells empty")
    print(f"timing      build {s['build_ms']:.1f} ms (classify {s['classify_ms']:.1f}, svt {s['svt_ms']:.1f}, "
          f"sweep {s['sweep_ms']:.1f}, grid {s['grid_ms']:.1f}, range tree {s['range_tree_ms']:.3f})")
    if args.stats:
        write_json(args.stats, s)
    if args.leaves:
        leaves = ix.sorted_leaves(eye if eye is not None else index.default_eye(vol))
        # one leaf per line: readable, and still plain JSON
        write_bytes(args.leaves, ("[" + ",\n ".join(json.dumps(leaf) for leaf in leaves.tolist()) + "]\n").encode())
    return 0
