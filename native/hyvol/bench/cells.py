"""What the occupancy grid's cell size costs: per dataset and cell edge, the volume of the
cells a pre-classified grid calls occupied over the volume of the non-empty voxel cells.

This is the least samples / oracle a grid of that cell size can reach with an axis-aligned
view at step 1, before the classification's own margin (a dual cell is non-empty when its
value range can reach alpha > 0, not only where a sample does). ``hybrid-pc`` uses 16.
"""
from __future__ import annotations

import numpy as np

from . import _plots, _scenes

EDGES = (32, 16, 8, 4, 2)


def add_arguments(p):
    _scenes.add_common(p, "aneurism,bonsai,smoke,nbody-256,nbody-512", repeat=1)


def rows_for(name, vol, tf) -> list[dict]:
    from ..index import cell_occupancy
    nonempty, grids = cell_occupancy(vol, tf, EDGES)
    rows = []
    for edge in EDGES:
        occ = grids[edge]
        occupied = int(occ.sum())
        # Cells at the far faces may be cut short: count only the voxels inside the volume.
        ext = [np.minimum(edge, n - edge * np.arange(g)) for n, g in zip(vol.dims, occ.shape[::-1])]
        covered = float(np.einsum("zyx,z,y,x->", occ.astype(np.float64), ext[2], ext[1], ext[0]))
        rows.append({**_scenes.describe(vol), "tf": tf.name, "occupancy": nonempty / vol.data.size,
                     "cell": edge, "occupied_cells": occupied,
                     "cell_volume_over_nonempty": covered / nonempty if nonempty else "",
                     "grid_bytes": int(occ.nbytes)})
        print(f"  {name:22s} cell {edge:2d}: occupied {occupied:9d}  "
              f"x{rows[-1]['cell_volume_over_nonempty'] or 0:7.2f} of the non-empty volume", flush=True)
    return rows


def run(args) -> int:
    return _scenes.run_per_dataset(args, "cells", rows_for, _plot)


def _plot(rows, path, fields):
    plt = _plots.pyplot()
    if plt is None:
        return
    fig, ax = plt.subplots(figsize=(6, 4))
    for name in dict.fromkeys(r["dataset"] for r in rows):
        rs = [r for r in rows if r["dataset"] == name and r["cell_volume_over_nonempty"] != ""]
        ax.plot([r["cell"] for r in rs], [r["cell_volume_over_nonempty"] for r in rs], "o-", label=name)
    ax.axhline(1.5, color="0.5", ls="--", lw=0.8, label="samples / oracle target")
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    ax.set_xlabel("cell edge (voxels)")
    ax.set_ylabel("occupied-cell volume / non-empty volume")
    ax.legend(fontsize=7)
    _plots.save(fig, path, fields, "Occupancy grid: what the cell size leaves to sample")
