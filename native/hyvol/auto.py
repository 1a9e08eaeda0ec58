"""``method="auto"``: a cost model that picks the structure a scene needs and no more.

The cost of a method for a workload is its time per frame plus, when the TF changes, the
time of ``update_tf`` times the TF changes per frame::

    cost(m) = naive_ms * c_m * x_m ** p_m  +  edits_per_frame * u_m * voxels * cells / threads

- ``naive_ms`` is the frame time of plain ray marching: the lattice samples of the frame
  (pixels that see the volume times the mean chord in voxels / step) times a cost per
  sample that grows with the volume's size (caches): ``s0 * (voxels / 256^3) ** s1`` ns.
- ``x_m`` is the fraction of naive's samples the structure leaves to take: the non-empty
  16^3 cells for ``grid`` and ``hybrid-mm``, for ``hybrid-pc`` the volume of its cells' boxes
  (or their non-empty 4^3 sub-cells, or whole cells: the walk its constants were fitted on,
  ``PARAMS[backend]["walk"]``), the volume inside the shallow tree's leaves for
  ``kd-shallow``, and for ``kd-deep`` the geometric mean of the occupancy and the non-empty
  cell fraction (bounded by the shallow leaves). ``c_m`` is the structure's cost when it can
  skip nothing (x = 1; at least naive's), ``p_m`` how its frame time follows x: below 1
  because traversal and cell stepping do not shrink with the samples.
- ``u_m`` is ``update_tf``'s cost per voxel per thread, over the voxels of the non-empty
  cells (``cells``, the fraction of 16^3 cells occupied): the index re-reads only bricks
  that are not empty; the range tree alone for ``grid``.

Every feature comes from one probe build of ``hybrid-pc`` (classification, SVTs, shallow
tree, occupancy bits), which is kept when it is the pick; where ``kd-deep`` is predicted within
``DEEP_CONTENDER`` of the cheapest and the constants were fitted that way, its tree is built
too and priced on its own leaves (kept when it is the pick); for an edited workload the probe
also times one forced ``update_tf``, which replaces the per-voxel update model. The constants were fitted by
``hyvol bench auto --fit`` on this project's benchmark scenes (bench/results/auto_*.csv):
``cpu`` on the Warp backend, ``cuda`` on an H100 (its frame costs; updates keep the CPU's).
Ties within ``SIMPLER_WITHIN`` go to the simpler structure.
"""
from __future__ import annotations

import math

import numpy as np

from .errors import MethodError

#: From simplest to most involved; a pick must beat every simpler method by SIMPLER_WITHIN.
ORDER = ("naive", "grid", "kd-shallow", "hybrid-pc", "hybrid-mm", "kd-deep")
SIMPLER_WITHIN = 0.05

PARAMS = {
    # Fitted by `hyvol bench auto --fit` on the 2-core CPU host (AMD EPYC, Warp backend, hybrid-pc
    # marching whole cells clipped to their boxes, block by block, interior samples unclamped, the
    # TF's empty floor; kd-deep on its own leaves), 20 scenes
    # (bench/results/cpu-2c/auto_fit_cpu-2c.json).
    "cpu": {
        "ns_per_sample": (19.4524, 0.1753),
        "frame": {"naive": (1.0, 0.0), "grid": (1.2768, 0.4936), "kd-shallow": (1.0, 0.6478),
                  "kd-deep": (1.0, 0.3932), "hybrid-mm": (1.2366, 0.6234), "hybrid-pc": (1.0546, 0.4246)},
        "update_ns_per_voxel_thread": {"naive": 0.0, "grid": 0.532, "kd-shallow": 5.625,
                                       "kd-deep": 9.961, "hybrid-mm": 6.483,
                                       "hybrid-pc": 7.289},
        # the walk the fit's frames took (the renderer's default, frame.walks_sub_cells)
        "walk": "boxes",
        # kd-deep priced on its own tree's leaves where it contends (deep_contends)
        "deep": "leaves",
    },
}
# Fitted by `hyvol bench auto --fit` on one H100 with 16 host cores (CUDA backend, hw filter,
# 2160^2), 20 scenes (bench/results/h100-16c/auto_fit_h100-16c.json): the frame costs.
PARAMS["cuda"] = {
    "ns_per_sample": (0.0062, 0.0268),
    # fitted before the sub-cell walk and the clip: its hybrid-pc constants price whole cells
    "walk": "cells",
    "frame": {"naive": (1.0, 0.0), "grid": (1.0074, 0.6095), "kd-shallow": (1.0, 0.8222),
              "kd-deep": (1.0, 0.4942), "hybrid-mm": (1.0048, 0.6872), "hybrid-pc": (1.0, 0.7358)},
    # A TF update runs on the host for either backend (the GPU adds only the upload), so it
    # keeps a CPU fit's ratios: the GPU run's 128^3 scenes are too small to separate them. These
    # are the CPU fit's of 2026-12-22 (Intel Xeon), with which the CUDA picks were checked.
    "update_ns_per_voxel_thread": {"naive": 0.0, "grid": 0.694, "kd-shallow": 13.631, "kd-deep": 27.954,
                                   "hybrid-mm": 13.6, "hybrid-pc": 15.234},
}


def features(index) -> dict:
    """What the model reads from a built ``hybrid-pc`` (or any tree + grid) index."""
    s = index.stats
    occ = float(s["occupancy"] or 0.0)
    return {"voxels": int(math.prod(index.volume.dims)), "threads": int(s["threads"]), "occupancy": occ,
            "leaf_fraction": float(s["leaf_fraction"] if s["leaf_fraction"] is not None else 1.0),
            "cell_fraction": 1.0 - float(s["empty_cell_fraction"] if s["empty_cell_fraction"] is not None else 0.0),
            "sub_cell_fraction": float(s["sub_cell_fraction"] if s.get("sub_cell_fraction") is not None else 1.0),
            "box_fraction": float(s["cell_box_fraction"] if s.get("cell_box_fraction") is not None else 1.0)}


#: How hybrid-pc marches an occupied cell, as the model prices it: its occupied 4³ sub-cells,
#: the cell whole clipped to its box (Index.cell_box), or the cell whole.
WALKS = ("sub_cells", "boxes", "cells")


def remaining_fraction(method: str, f: dict, walk: str = "boxes") -> float:
    """The fraction of naive's samples ``method`` is predicted to take (``walk``: how hybrid-pc
    marches an occupied cell, one of WALKS). For ``kd-deep``, the deep tree's own leaf volume
    where ``f`` has it (``deep_leaf_fraction``), else an estimate from the probe."""
    if walk not in WALKS:
        raise MethodError(f"unknown walk {walk!r} (choose from {', '.join(WALKS)})")
    if method == "naive":
        return 1.0
    if method == "kd-shallow":
        return f["leaf_fraction"]
    if method == "kd-deep":
        deep = f.get("deep_leaf_fraction")
        if deep not in (None, ""):
            return min(float(deep), f["leaf_fraction"])
        # Deep leaves hug the non-empty cells more tightly than 16^3 cells do: on the
        # benchmark scenes their volume is near the geometric mean of the two fractions.
        return min(math.sqrt(f["occupancy"] * f["cell_fraction"]), f["leaf_fraction"])
    if method == "hybrid-pc" and walk == "sub_cells":   # only the occupied 4³ sub-cells of its cells
        return min(f.get("sub_cell_fraction", f["cell_fraction"]), f["cell_fraction"], f["leaf_fraction"])
    if method == "hybrid-pc" and walk == "boxes":       # its cells' boxes
        return min(f.get("box_fraction", f["cell_fraction"]), f["cell_fraction"], f["leaf_fraction"])
    return min(f["cell_fraction"], f["leaf_fraction"]) if method.startswith("hybrid") else f["cell_fraction"]


def frame_samples(volume, camera=None, step: float = 1.0) -> float:
    """Lattice samples of a naive frame: pixels that meet the volume times their chord / dt.

    Counted on every 8th pixel of the camera (default: the 512^2 orbit view).
    """
    from .camera import Camera
    cam = camera if camera is not None else Camera.orbit(volume, width=512, height=512)
    o, d = cam.rays(np.float64)
    o, d = o[::8, ::8].reshape(-1, 3), d[::8, ::8].reshape(-1, 3)
    ext = np.asarray(volume.extent, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        t0, t1 = (0.0 - o) / d, (ext - o) / d
    tn = np.maximum(np.nanmax(np.minimum(t0, t1), axis=1), 0.0)
    tx = np.nanmin(np.maximum(t0, t1), axis=1)
    chord = np.clip(tx - tn, 0.0, None)
    dt = step * float(min(volume.spacing))
    return float(chord.sum() / dt) * 64.0


def costs(f: dict, samples: float, edits_per_frame: float = 0.0, backend: str = "cpu",
          probe_update_ms: float | None = None) -> dict:
    """Predicted ms per frame of every method for this workload.

    ``probe_update_ms``: the probe's own ``update_tf`` time, measured on this scene. Where it is
    given, each method's update is that time scaled by the fitted ratio of the method's update
    cost to ``hybrid-pc``'s, in place of the per-voxel model (which misses the volume's type:
    float volumes classify every voxel, 8-bit ones look up their bricks' value ranges)."""
    p = PARAMS[backend]
    if p.get("deep") != "leaves":   # constants fitted on the estimate price the estimate
        f = {k: v for k, v in f.items() if k != "deep_leaf_fraction"}
    s0, s1 = p["ns_per_sample"]
    naive_ms = s0 * (f["voxels"] / 256 ** 3) ** s1 * samples * 1e-6
    u = p["update_ns_per_voxel_thread"]
    walk = p["walk"]   # the walk the constants were fitted on
    out = {}
    for m in ORDER:
        c, q = p["frame"][m]
        frame = naive_ms * c * max(remaining_fraction(m, f, walk), 1e-6) ** q
        if probe_update_ms is not None:
            upd = probe_update_ms * u[m] / u["hybrid-pc"]
        else:
            upd = u[m] * f["voxels"] * f["cell_fraction"] / max(1, f["threads"]) * 1e-6
        out[m] = frame + edits_per_frame * upd
    return out


def pick(cost: dict) -> str:
    """The cheapest method, unless a simpler one is within SIMPLER_WITHIN of it."""
    best = min(cost.values())
    for m in ORDER:
        if cost[m] <= best * (1.0 + SIMPLER_WITHIN):
            return m
    return min(cost, key=cost.get)


def _backend(backend):
    if backend in (None, "auto"):
        from .rendering import cuda_status
        return "cuda" if cuda_status()[0] else "cpu"
    if backend not in PARAMS:
        raise MethodError(f"unknown backend {backend!r} for the cost model (choose cpu or cuda)")
    return backend


def _edits(edits_per_frame) -> float:
    try:
        e = float(edits_per_frame)
    except (TypeError, ValueError):
        raise MethodError(f"edits_per_frame must be a number, got {edits_per_frame!r}") from None
    if not math.isfinite(e) or e < 0:
        raise MethodError(f"edits_per_frame must be a finite number >= 0, got {edits_per_frame!r}")
    return e


def choose_with_probe(volume, tf, camera=None, edits_per_frame: float = 0.0, backend=None, step: float = 1.0):
    """``(method, probe index, predicted costs)``; the probe is a ``hybrid-pc`` index.

    A box whose cells do not fit the budget (a few voxels far apart) has no probe: ``kd-deep``,
    whose leaves hug the voxels, is the one structure that indexes it (costs empty)."""
    return _decide(volume, tf, camera, edits_per_frame, backend, step)[:3]


#: ``kd-deep`` predicted within this factor of the cheapest: where the backend's constants were
#: fitted on deep trees' own leaf volumes (PARAMS[backend]["deep"] == "leaves"), its tree is
#: built and the choice made again on its leaves (the estimate misses the deep walk's cost on
#: the densest scenes); a ``kd-deep`` pick then is that tree.
DEEP_CONTENDER = 1.5


def deep_contends(cost: dict, backend: str) -> bool:
    """Whether ``kd-deep``'s tree is worth building to price it on its own leaves."""
    return PARAMS[backend].get("deep") == "leaves" and cost["kd-deep"] <= DEEP_CONTENDER * min(cost.values())


def _decide(volume, tf, camera, edits_per_frame, backend, step):
    """``(method, probe, costs, deep)``: ``deep`` the ``kd-deep`` index built to decide, or None;
    no probe (and no costs) where the box's cells do not fit."""
    from .index import build, cells_fit
    e, backend = _edits(edits_per_frame), _backend(backend)
    if not cells_fit(volume):
        return "kd-deep", None, {}, None
    probe = build(volume, tf, "hybrid-pc")
    # With edits, time one on the probe itself (a few ms to a few hundred at 2048^3): the
    # update is what an edited workload pays on top of its frames.
    update_ms = probe_update_ms(probe) if e > 0 else None
    f, samples = features(probe), frame_samples(probe.volume, camera, step)
    cost = costs(f, samples, e, backend, update_ms)
    deep = None
    if deep_contends(cost, backend):
        deep = build(probe.volume, tf, "kd-deep")
        f["deep_leaf_fraction"] = float(deep.stats["leaf_fraction"])
        cost = costs(f, samples, e, backend, update_ms)
    return pick(cost), probe, cost, deep


def probe_update_ms(probe) -> float:
    """One forced ``update_tf`` of the probe with its own TF: what an edit that moves the
    occupancy costs on this scene (the probe ends as it was)."""
    return float(probe.update_tf(probe.tf, force=True).stats["update_ms"])


def choose(volume, tf, camera=None, edits_per_frame: float = 0.0, backend=None, step: float = 1.0) -> str:
    """The method name ``auto`` stands for on this scene and workload.

    ``edits_per_frame``: TF changes per rendered frame (0: a static TF, 1: edited every frame).
    """
    return choose_with_probe(volume, tf, camera, edits_per_frame, backend, step)[0]


def build_auto(volume, tf, kd=None, camera=None, edits_per_frame: float = 0.0, backend=None):
    """``hyvol.build(volume, tf, "auto")``: the chosen method's index (the probe, when it is
    ``hybrid-pc`` and no k-d options were given)."""
    from .index import build
    method, probe, _, deep = _decide(volume, tf, camera, edits_per_frame, backend, 1.0)
    if kd is None and method == "hybrid-pc":
        return probe
    if kd is None and method == "kd-deep" and deep is not None:
        return deep
    return build(probe.volume if probe is not None else volume, tf, method, kd=kd)
