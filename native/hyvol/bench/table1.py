"""The paper's Table 1: per dataset, size, occupancy under its TF, shallow and deep k-d tree
height, nodes, leaves and index bytes (and the build time, for the record).

Occupancy is the fraction of voxel cells the index calls non-empty (the exact trilinear
classification of docs/ARCHITECTURE.md), which is a little above the per-voxel fraction.
"""
from __future__ import annotations

from . import _plots, _scenes
from ._common import machine_fields

TREES = ("kd-shallow", "kd-deep")


def add_arguments(p):
    _scenes.add_common(p, "aneurism,bonsai,smoke,nbody-256,nbody-512", repeat=1)


def rows_for(vol, tf) -> list[dict]:
    from ..index import build
    rows = []
    for method in TREES:
        ix = build(vol, tf, method)
        s = ix.stats
        rows.append({**_scenes.describe(vol), "tf": tf.name, "method": method,
                     "occupancy": s["occupancy"], "height_tree": s["height_tree"], "nodes": s["nodes"],
                     "leaves": s["leaves"], "index_bytes": s["index_bytes"],
                     "index_over_volume": s["index_bytes"] / vol.nbytes, "leaf_fraction": s["leaf_fraction"],
                     "build_ms": s["build_ms"], "threads": s["threads"]})
        print(f"  {vol.name:22s} {method:10s} occ {100 * s['occupancy']:7.3f} %  height {s['height_tree']:3d}  "
              f"nodes {s['nodes']:7d}  {s['index_bytes'] / 1024:9.1f} KiB  {s['build_ms']:8.1f} ms", flush=True)
    return rows


def run(args) -> int:
    fields = machine_fields()
    rows = []
    for name in _scenes.names(args.datasets):
        vol = _scenes.load(name, args.data)
        rows += rows_for(vol, _scenes.tf_for(vol))
        del vol
    _scenes.write(args, "table1", rows, fields)
    if not args.no_plot:
        _plot(rows, _scenes.png_path(args, "table1", fields), fields)
    return 0


def _plot(rows, path, fields):
    plt = _plots.pyplot()
    if plt is None:
        return
    sets = list(dict.fromkeys(r["dataset"] for r in rows))
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
    for ax, key, label in zip(axes, ("height_tree", "nodes", "index_bytes"), ("tree height", "nodes", "index bytes")):
        series = {m: [next((r[key] for r in rows if r["dataset"] == d and r["method"] == m), None) for d in sets]
                  for m in TREES}
        _plots.grouped_bars(ax, sets, series, log=key != "height_tree", ylabel=label)
    _plots.save(fig, path, fields, "Table 1: k-d trees per dataset")
