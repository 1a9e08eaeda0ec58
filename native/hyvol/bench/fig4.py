"""The paper's Fig. 4: construction time per method, broken down by phase — a full build,
``update_tf`` after a TF edit that moves the empty/non-empty threshold, and after a
colour-only edit. The rows are ``hyvol bench build``'s; this suite adds smoke.vdb and plots
them per dataset as the paper's figure does."""
from __future__ import annotations

from . import _plots, _scenes
from ._common import machine_fields

from .build import PHASES


def add_arguments(p):
    _scenes.add_common(p, "aneurism,bonsai,smoke,nbody-256,nbody-512", repeat=3)


def rows_for(name, vol, tf, repeat: int) -> list[dict]:
    """``hyvol bench build``'s build / update_tf rows (median of ``repeat``) for one volume."""
    from ..index import native_threads
    from .build import _times
    rows = _times({"threads": native_threads()}, name, vol, tf, repeat)
    for r in rows:
        r["tf"] = tf.name
        print(f"  {name:22s} {r['method']:10s} {r['case']:19s} {r['ms']:10.2f} ms", flush=True)
    return rows


def run(args) -> int:
    fields = machine_fields()
    rows = []
    for name in _scenes.names(args.datasets):
        vol = _scenes.load(name, args.data)
        rows += rows_for(name, vol, _scenes.tf_for(vol), args.repeat)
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
        sel = [r for r in rows if r["case"] == case and r["method"] != "naive"]
        labels = [f"{r['dataset']} {r['method']}" for r in sel]
        _plots.stacked_bars(ax, labels, {k[:-3]: [r[k] for r in sel] for k in PHASES}, ylabel="ms")
        ax.set_yscale("symlog", linthresh=1.0)
        ax.set_title("full build" if case == "build" else "update_tf after a threshold edit", fontsize=9)
    _plots.save(fig, path, fields, "Fig. 4: construction time by phase")
