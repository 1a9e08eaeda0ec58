"""`make demo`: the main job on an embedded default, a generated sparse volume.

It describes the volume, then renders it with the default method on the best backend here
(CUDA, else the CPU with a warning) and prints the frame's stats.
"""
from __future__ import annotations

import json
import os
import sys

from .cli import main as cli_main

VOLUME = "gen:nbody:256"   # needs no data files: a user's fresh checkout has none
OUT_DIR = os.path.join("build", "demo")


def main(argv=None) -> int:
    print(f"== hyvol info {VOLUME}", flush=True)
    rc = cli_main(["info", VOLUME])
    if rc:
        return rc
    from . import io
    from .camera import Camera
    os.makedirs(OUT_DIR, exist_ok=True)
    cam_path = os.path.join(OUT_DIR, "camera.json")
    Camera.orbit(io.load(VOLUME), width=512, height=512).save(cam_path)
    out = os.path.join(OUT_DIR, "nbody.png")
    stats = os.path.join(OUT_DIR, "nbody_stats.json")
    print(f"== hyvol render {VOLUME} --camera {cam_path} --out {out}", flush=True)
    rc = cli_main(["render", VOLUME, "--camera", cam_path, "--out", out, "--stats", stats,
                   "--background", "0.02,0.02,0.03"])
    if rc:
        return rc
    with open(stats) as f:
        print(json.dumps(json.load(f), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
