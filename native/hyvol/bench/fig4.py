"""The paper's Fig. 4: construction time per method, broken down by phase — a full build
and ``update_tf`` after a TF edit that moves the empty/non-empty threshold."""
from __future__ import annotations

from . import _plots, _scenes
from ._common import machine_fields

PHASES = ("classify_ms", "svt_ms", "sweep_ms", "grid_ms", "range_tree_ms")


def add_arguments(p):
    _scenes.add_common(p, "aneurism,bonsai,smoke,nbody-256,nbody-512", repeat=3)


def rows_for(vol, tf, repeat: int) -> list[dict]:
    from ..index import build
    rows = []
    for method in _scenes.SKIPPING:
        best = None
        for _ in range(max(1, repeat)):
            ix = build(vol, tf, method)
            if best is None or ix.stats["build_ms"] < best["build_ms"]:
                best = dict(ix.stats)
        rows.append(_row(vol, tf, method, "build", best, best["build_ms"]))
        upd = None
        for k in range(1, 2 * max(1, repeat) + 1):
            ix.update_tf(_scenes.tf_edit(tf, k))
            if upd is None or ix.stats["update_ms"] < upd["update_ms"]:
                upd = dict(ix.stats)
        rows.append(_row(vol, tf, method, "update_tf", upd, upd["update_ms"]))
        print(f"  {vol.name:22s} {method:10s} build {best['build_ms']:9.1f} ms   update_tf {upd['update_ms']:9.2f} ms",
              flush=True)
    return rows


def _row(vol, tf, method, case, s, total):
    return {**_scenes.describe(vol), "tf": tf.name, "method": method, "case": case, "total_ms": total,
            **{k: s[k] for k in PHASES}, "leaves": s["leaves"], "occupancy": s["occupancy"],
            "threads": s["threads"], "note": "min over repeats"}


def run(args) -> int:
    fields = machine_fields()
    rows = []
    for name in _scenes.names(args.datasets):
        vol = _scenes.load(name, args.data)
        rows += rows_for(vol, _scenes.tf_for(vol), args.repeat)
        del vol
    _scenes.write(args, "fig4", rows, fields)
    if not args.no_plot:
        _plot(rows, _scenes.png_path(args, "fig4", fields), fields)
    return 0


def _plot(rows, path, fields):
    plt = _plots.pyplot()
    if plt is None:
        return
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.4))
    for ax, case in zip(axes, ("build", "update_tf")):
        sel = [r for r in rows if r["case"] == case]
        labels = [f"{r['dataset']} {r['method']}" for r in sel]
        _plots.stacked_bars(ax, labels, {k[:-3]: [r[k] for r in sel] for k in PHASES}, ylabel="ms")
        ax.set_yscale("symlog", linthresh=1.0)
        ax.set_title("full build" if case == "build" else "update_tf after a threshold edit", fontsize=9)
    _plots.save(fig, path, fields, "Fig. 4: construction time by phase")
