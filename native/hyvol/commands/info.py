"""`hyvol info VOLUME [--tf TF.json]`: what a volume holds and how much of it a TF keeps."""
from __future__ import annotations

import time

from .common import add_tf_arg, add_volume_args, load_tf, load_volume


def add_parser(sub):
    p = sub.add_parser("info", help="print a volume's dims, type, spacing, range and occupancy")
    add_volume_args(p)
    add_tf_arg(p)
    p.set_defaults(command="info")


def run(args) -> int:
    t0 = time.perf_counter()
    vol = load_volume(args)
    load_ms = (time.perf_counter() - t0) * 1e3
    tf = load_tf(args, vol)
    t1 = time.perf_counter()
    frac = tf.nonempty_fraction(vol.sample(1 << 24))
    classify_ms = (time.perf_counter() - t1) * 1e3
    lo, hi = vol.value_range
    nx, ny, nz = vol.dims
    print(f"volume      {vol.name or vol.source}")
    print(f"source      {vol.source}")
    print(f"dims        {nx} x {ny} x {nz}")
    print(f"type        {vol.dtype}")
    print(f"spacing     {vol.spacing[0]:g} x {vol.spacing[1]:g} x {vol.spacing[2]:g}")
    print(f"origin      {vol.origin[0]:g}, {vol.origin[1]:g}, {vol.origin[2]:g}")
    print(f"range       [{lo:g}, {hi:g}]")
    print(f"storage     {vol.storage}")
    print(f"bytes       {vol.nbytes} ({vol.nbytes / 2**20:.1f} MiB)")
    print(f"tf          {tf.name or args.tf} ({tf.n} entries over [{tf.range[0]:g}, {tf.range[1]:g}])")
    print(f"non-empty   {100 * frac:.4f} % of voxels (alpha > 0)")
    print(f"timing      load {load_ms:.1f} ms, classify {classify_ms:.1f} ms")
    return 0
