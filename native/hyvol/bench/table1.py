"""The paper's Table 1: per dataset, size, occupancy under its TF, shallow and deep k-d tree
height, nodes, leaves and tree bytes (and the build time, for the record). The rows are
``hyvol bench build``'s; this suite adds smoke.vdb and runs them on the datasets named.

Occupancy is the fraction of voxel cells the index calls non-empty (the exact trilinear
classification of docs/ARCHITECTURE.md), which is a little above the per-voxel fraction.
"""
from __future__ import annotations

from . import _plots, _scenes



def add_arguments(p):
    _scenes.add_common(p, "aneurism,bonsai,smoke,nbody-256,nbody-512", repeat=1)
    p.add_argument("--shallow", default="children,paper",
                   help="shallow-tree halting rules, comma-separated: children (hyvol's), paper (the authors' code)")


def rows_for(name, vol, tf, shallow=("children", "paper")) -> list[dict]:
    """``hyvol bench build``'s Table 1 rows for one volume, plus the whole index's bytes."""
    from ..index import native_threads
    from .build import _table1
    rows = _table1({"threads": native_threads()}, name, vol, tf, shallow)
    for r in rows:
        r["bytes"] = int(vol.nbytes)
        r["node_bytes_over_volume"] = r["kb"] * 1024 / vol.nbytes
        print(f"  {name:22s} {r['tree']:10s} occ {100 * r['occupancy']:7.3f} %  height {r['height']:3d}  "
              f"nodes {r['nodes']:7d}  {r['kb']:9.1f} KiB  {r['build_ms']:8.1f} ms", flush=True)
    return rows


def run(args) -> int:
    rules = tuple(r.strip() for r in args.shallow.split(",") if r.strip())
    return _scenes.run_per_dataset(args, "table1", lambda n, v, t: rows_for(n, v, t, rules), _plot)


def _plot(rows, path, fields):
    plt = _plots.pyplot()
    if plt is None:
        return
    sets = list(dict.fromkeys(r["dataset"] for r in rows))
    key_of = {"height_tree": "height", "nodes": "nodes", "index_bytes": "kb"}
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
    for ax, key, label in zip(axes, ("height_tree", "nodes", "index_bytes"), ("tree height", "nodes", "tree KiB")):
        series = {m: [next((r[key_of[key]] for r in rows if r["dataset"] == d and r["tree"] == m), None)
                      for d in sets]
                  for m in dict.fromkeys(r["tree"] for r in rows)}
        _plots.grouped_bars(ax, sets, series, log=key != "height_tree", ylabel=label)
    _plots.save(fig, path, fields, "Table 1: k-d trees per dataset")
