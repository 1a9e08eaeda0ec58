"""The paper's Fig. 5: the two synthetic benchmarks swept over occupancy — ``clusters-grow``
(three balls growing) and ``clusters-many`` (more and more small balls) — FPS per method.
It shows where k-d trees stop culling (many clusters leave holes inside every leaf) and
where the hybrid becomes a plain grid (one leaf, the grid does all the skipping)."""
from __future__ import annotations

from . import _plots, _scenes
from ._common import machine_fields
from .fig3 import scene_rows


def add_arguments(p):
    _scenes.add_common(p, "", res=256, repeat=3)
    p.add_argument("--n", type=int, default=128, help="volume edge (the paper: 2048)")
    p.add_argument("--grow", default="0.03,0.06,0.1,0.15,0.2", help="clusters-grow ball radii (fraction of the edge)")
    p.add_argument("--many", default="1,8,32,128,512", help="clusters-many counts")
    p.add_argument("--methods", default=",".join(_scenes.METHODS))
    p.add_argument("--no-counters", action="store_true", help="skip the counted frame (samples per frame)")


def sweep(args) -> list[str]:
    return ([f"clusters-grow-{args.n}-{s}" for s in _scenes.names(args.grow)]
            + [f"clusters-many-{args.n}-{c}" for c in _scenes.names(args.many)])


def run(args) -> int:
    from ..index import build
    fields = machine_fields()
    _scenes.resolve_backend(args)
    methods = _scenes.names(args.methods)
    rows, sink = [], _scenes.Sink(args, "fig5", fields)
    for name in _scenes.names(args.datasets) or sweep(args):
        vol = _scenes.load(name, args.data)
        tf = _scenes.tf_for(vol)
        occ = build(vol, tf, "hybrid-pc").stats
        cam = _scenes.camera(vol, args.res)
        new = [{**r, "benchmark": name.rsplit("-", 2)[0], "param": name.rsplit("-", 1)[1],
                "occupancy": occ["occupancy"], "empty_cell_fraction": occ["empty_cell_fraction"]}
               for r in scene_rows(vol, tf, cam, methods, args)]
        sink.add(new)
        rows += new
        del vol
    if not args.no_plot:
        _plot(rows, _scenes.png_path(args, "fig5", fields), fields, methods)
    return 0


def _plot(rows, path, fields, methods):
    plt = _plots.pyplot()
    if plt is None:
        return
    benches = list(dict.fromkeys(r["benchmark"] for r in rows))
    fig, axes = plt.subplots(1, len(benches), figsize=(5.5 * len(benches), 4), squeeze=False)
    for ax, b in zip(axes[0], benches):
        for m in methods:
            rs = sorted((r for r in rows if r["benchmark"] == b and r["method"] == m), key=lambda r: r["occupancy"])
            ax.plot([100 * r["occupancy"] for r in rs], [r["fps"] for r in rs], "o-", label=m,
                    color=_plots.COLORS.get(m))
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("non-empty voxel cells (%)")
        ax.set_ylabel("frames per second")
        r0 = next(r for r in rows if r["benchmark"] == b)
        ax.set_title(f"{b}, {r0['dims']}, {r0['res']}², {r0['backend']} {r0['filter']}", fontsize=9)
        ax.legend(fontsize=6)
    _plots.save(fig, path, fields, "Fig. 5: FPS against occupancy")
