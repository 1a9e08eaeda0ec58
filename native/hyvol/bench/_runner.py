"""Run a list of suites, each in its own process with what is left of a time budget, so one
slow or failing suite costs only itself: the ``cpu`` and ``gpu`` sets are lists of steps."""
from __future__ import annotations

import os
import subprocess
import sys
import time


def add_arguments(p, budget_s: float):
    p.add_argument("--budget", type=float, default=budget_s, help="seconds for the whole set")
    p.add_argument("--data", default=None, help="folder with the shared volumes")
    p.add_argument("--results", default=None, help="results folder (default: bench/results)")
    p.add_argument("--only", default=None, help="comma-separated step names to run (default: all)")
    p.add_argument("--dry-run", action="store_true", help="print the steps and exit")


def run_steps(steps: list[tuple], args) -> int:
    """``steps``: (name, argv after ``hyvol bench``, the least seconds worth starting it with
    [, the most seconds it may take]): a step past its cap is stopped so later ones still run."""
    only = set(s.strip() for s in args.only.split(",")) if args.only else None
    extra = (["--data", args.data] if args.data else []) + (["--results", args.results] if args.results else [])
    t0 = time.monotonic()
    failed, skipped = [], []
    for name, argv, least, *cap in steps:
        if only is not None and name not in only:
            continue
        cmd = [sys.executable, "-m", "hyvol", "bench", *argv, *extra]
        left = args.budget - (time.monotonic() - t0)
        limit = min(left, cap[0]) if cap else left
        if args.dry_run:
            print(" ".join(cmd[2:]), flush=True)
            continue
        if left < least:
            skipped.append(name)
            print(f"== {name}: skipped ({left:.0f} s left, needs about {least:.0f} s)", flush=True)
            continue
        print(f"== {name}: {' '.join(cmd[3:])} (limit {limit:.0f} s)", flush=True)
        t = time.monotonic()
        try:
            rc = subprocess.run(cmd, timeout=limit, env=dict(os.environ, PYTHONUNBUFFERED="1")).returncode
        except subprocess.TimeoutExpired:
            rc = "timeout"
        print(f"== {name}: {'ok' if rc == 0 else f'FAILED ({rc})'} in {time.monotonic() - t:.1f} s", flush=True)
        if rc != 0:
            failed.append(name)
    print(f"== done in {time.monotonic() - t0:.1f} s; failed: {', '.join(failed) or 'none'}; "
          f"skipped: {', '.join(skipped) or 'none'}", flush=True)
    return 1 if failed else 0
