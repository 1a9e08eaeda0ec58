"""`hyvol bench SUITE ...`: benchmark suites, one module each under hyvol/bench/.

A suite module defines ``add_arguments(parser)`` and ``run(args) -> int`` and writes CSV
(and plots) under ``bench/results/`` with the machine, card and date in every row.
"""
from __future__ import annotations

import importlib
import importlib.util
import pkgutil


def _suites():
    from .. import bench
    names = sorted(m.name for m in pkgutil.iter_modules(bench.__path__) if not m.name.startswith("_"))
    return {n: importlib.import_module(f"..bench.{n}", __package__) for n in names}


def add_parser(sub):
    p = sub.add_parser("bench", help="run a benchmark suite (CSV + plots under bench/results/)")
    suites = p.add_subparsers(dest="suite", required=True, metavar="SUITE")
    for name, mod in _suites().items():
        sp = suites.add_parser(name, help=(mod.__doc__ or "").strip().splitlines()[0] if mod.__doc__ else None)
        mod.add_arguments(sp)
        sp.set_defaults(suite_module=mod)


def run(args) -> int:
    if hasattr(args, "no_plot") and not args.no_plot and importlib.util.find_spec("matplotlib") is None:
        # The GPU machine has no matplotlib: write the CSVs, draw later with `hyvol bench replot`.
        print("matplotlib is missing: no plots (draw them later with `hyvol bench replot`)", flush=True)
        args.no_plot = True
    return args.suite_module.run(args)
