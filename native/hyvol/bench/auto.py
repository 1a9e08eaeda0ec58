"""``auto`` against the best method: every method's time per frame on each benchmark scene for
two workloads — a static TF, and a TF edited every frame (``set_tf`` + frame) — with the
method ``auto`` picks for each and its time over the best's (the target: at most 1.2).

``--fit`` also fits the cost model's constants (hyvol/auto.py) to these measurements and
writes them to ``auto_fit_TAG.json``; the model in the package holds the fitted values.
"""
from __future__ import annotations

import json
import statistics
import time

import numpy as np

from . import _plots, _scenes
from ._common import machine_fields, results_dir

TARGET = 1.2
SCENES = ("aneurism,bonsai,smoke,nbody-256,nbody-512,clusters-grow-128-0.05,clusters-grow-128-0.2,"
          "clusters-many-128-8,clusters-many-128-256,holes-128")


def add_arguments(p):
    _scenes.add_common(p, SCENES, res=256, repeat=3)
    p.add_argument("--tfs", default="default,dense")
    p.add_argument("--edits", type=int, default=4, help="TF edits timed for the edited-every-frame workload")
    p.add_argument("--fit", action="store_true", help="fit the cost model to this run and write the constants")


def measure(vol, tf, cam, args) -> list[dict]:
    """Per method: static frame ms and edited-every-frame ms (set_tf + frame), with features."""
    import hyvol
    from .. import auto
    edited = _scenes.tf_edit(tf)
    probe = hyvol.build(vol, tf, "hybrid-pc")
    f = auto.features(probe)
    f["probe_update_ms"] = auto.probe_update_ms(probe)
    samples = auto.frame_samples(vol, cam)
    # One renderer per method, timed in turn frame by frame: on a shared host the load drifts
    # over a scene's seconds, and timing method after method would hand the drift to
    # whichever method ran in the quiet moment.
    rs = {m: hyvol.Renderer(vol, tf, m, backend=args.backend, filter=args.filter) for m in _scenes.METHODS}
    static = {m: [] for m in rs}
    per = {m: [] for m in rs}
    upd = {m: [] for m in rs}
    st = {m: r.render(cam)[1] for m, r in rs.items()}   # warm-up: kernels, caches
    for _ in range(max(1, args.repeat)):
        for m, r in rs.items():
            st[m] = r.render(cam)[1]
            static[m].append(st[m]["render_ms"])
    for k in range(max(1, args.edits)):
        for m, r in rs.items():
            t = time.perf_counter()
            r.set_tf(edited if k % 2 == 0 else tf)
            r.render(cam)
            per[m].append((time.perf_counter() - t) * 1e3)
            if r.index is not None and m != "naive":
                upd[m].append(r.index.stats.get("update_ms", 0.0))
    rows = []
    for m, r in rs.items():
        deep = r.index.stats.get("leaf_fraction") if m == "kd-deep" else None
        rows.append({"method": m, "static_ms": statistics.median(static[m]), "static_ms_min": min(static[m]),
                     "edited_ms": statistics.median(per[m]), "edited_ms_min": min(per[m]),
                     "update_ms": statistics.median(upd[m]) if upd[m] else 0.0,
                     "deep_leaf_fraction": deep, "samples_model": samples, **f, "backend": st[m]["backend"]})
    del rs
    return rows


def evaluate(scene_rows: list[dict], backend: str) -> list[dict]:
    """Adds auto's pick and its time over the best's, per workload, to one scene's rows."""
    from .. import auto
    f = {k: scene_rows[0][k] for k in ("voxels", "threads", "occupancy", "leaf_fraction", "cell_fraction",
                                       "sub_cell_fraction", "box_fraction")}
    # the deep tree's own leaf volume, which auto reads where kd-deep contends (auto.deep_contends)
    deep = next((r["deep_leaf_fraction"] for r in scene_rows if r["method"] == "kd-deep"), None)
    out = []
    # Minima of the repeats: this host's cores are shared, and the minimum is what a frame
    # costs when nothing else runs.
    for workload, key, edits in (("static", "static_ms_min", 0.0), ("edited", "edited_ms_min", 1.0)):
        args = (scene_rows[0]["samples_model"], edits, backend, scene_rows[0].get("probe_update_ms") if edits > 0 else None)
        cost = auto.costs(f, *args)
        if deep not in (None, "") and auto.deep_contends(cost, backend):
            cost = auto.costs({**f, "deep_leaf_fraction": float(deep)}, *args)
        pick = auto.pick(cost)
        meas = {r["method"]: r[key] for r in scene_rows}
        best = min(meas, key=meas.get)
        out.append({"workload": workload, "auto": pick, "auto_ms": meas[pick], "best": best,
                    "best_ms": meas[best], "auto_over_best": meas[pick] / meas[best],
                    "within_target": int(meas[pick] / meas[best] <= TARGET),
                    **{f"{m}_ms": meas[m] for m in _scenes.METHODS},
                    **{f"pred_{m}_ms": cost[m] for m in _scenes.METHODS}})
    return out


def fit(rows: list[dict]) -> dict:
    """Least-squares constants of hyvol/auto.py's model from measured rows."""
    from .. import auto
    from ..rendering.frame import walks_sub_cells   # here: the CLI reads this module before the core loads

    def walk_of(backend):   # the renderer's default walk, which the measured frames took
        return "sub_cells" if walks_sub_cells(backend) else "boxes"
    naive = [r for r in rows if r["method"] == "naive"]
    lv = np.log([r["voxels"] / 256 ** 3 for r in naive])
    lns = np.log([r["static_ms_min"] * 1e6 / r["samples_model"] for r in naive])
    (ls0, s1), *_ = np.linalg.lstsq(np.stack([np.ones_like(lv), lv], axis=1), lns, rcond=None)
    if not np.ptp(lv) > 0:
        ls0, s1 = float(np.median(lns)), 0.0
    frame, update = {"naive": (1.0, 0.0)}, {"naive": 0.0}
    by_scene = {(r["dataset"], r["tf"]): r["static_ms_min"] for r in naive}
    for m in _scenes.SKIPPING:
        sel = [r for r in rows if r["method"] == m]
        lx = np.log(np.maximum([auto.remaining_fraction(m, r, walk_of(r["backend"])) for r in sel], 1e-6))
        ly = np.log([r["static_ms_min"] / by_scene[(r["dataset"], r["tf"])] for r in sel])
        # ratio = c * x^p, least squares in log space (relative errors are what a pick hinges on).
        (lc, q), *_ = np.linalg.lstsq(np.stack([np.ones_like(lx), lx], axis=1), ly, rcond=None)
        if lc < 0:
            # Where nothing can be skipped (x = 1) a structure costs at least naive's frame.
            lc = 0.0
            q = float(lx @ ly / (lx @ lx)) if lx @ lx > 0 else 0.0
        frame[m] = (round(float(np.exp(lc)), 4), round(max(0.0, float(q)), 4))
        # Updates from the scenes whose edit moves the threshold: an edit that keeps a dense TF
        # dense changes no occupancy and costs next to nothing, which is not the case to plan for.
        moved = [r for r in sel if r.get("tf_kind", "default") == "default"] or sel
        upd = [r["update_ms"] * 1e6 * r["threads"] / (r["voxels"] * max(r["cell_fraction"], 1e-3)) for r in moved]
        update[m] = round(float(statistics.median(upd)), 3)
    return {"ns_per_sample": (round(float(np.exp(ls0)), 4), round(float(s1), 4)), "frame": frame,
            "update_ns_per_voxel_thread": update, "walk": walk_of(rows[0]["backend"]), "deep": "leaves"}


def run(args) -> int:
    fields = machine_fields()
    backend = _scenes.resolve_backend(args)
    rows, table = [], []
    for name in _scenes.names(args.datasets):
        vol = _scenes.load(name, args.data)
        cam = _scenes.camera(vol, args.res)
        for kind in _scenes.names(args.tfs):
            tf = _scenes.tf_for(vol, kind)
            base = {**_scenes.describe(vol), "tf": tf.name, "tf_kind": kind, "res": args.res}
            sr = [{**base, **r} for r in measure(vol, tf, cam, args)]
            rows += sr
            for e in evaluate(sr, backend):
                table.append({**base, "backend": sr[0]["backend"], **e})
                print(f"  {vol.name:24s} {kind:7s} {e['workload']:6s} auto={e['auto']:10s} best={e['best']:10s} "
                      f"{e['auto_over_best']:.2f}x", flush=True)
        del vol
    _scenes.write(args, "auto", table, fields)
    _scenes.write(args, "auto", rows, fields, stem="auto_measure")
    ok = sum(t["within_target"] for t in table)
    print(f"auto within {TARGET}x of the best: {ok} of {len(table)} scene workloads", flush=True)
    if args.fit:
        params = fit(rows)
        t = _scenes.tag(args, fields)
        path = results_dir(args.results, t) / f"auto_fit_{t}.json"
        path.write_text(json.dumps({**fields, "backend": backend, "params": params}, indent=1))
        print(f"fitted: {json.dumps(params)}\nwrote {path}", flush=True)
    if not args.no_plot:
        _plot(table, _scenes.png_path(args, "auto", fields), fields)
    return 0


def _plot(table, path, fields):
    plt = _plots.pyplot()
    if plt is None:
        return
    fig, ax = plt.subplots(figsize=(11, 4))
    labels = [f"{t['dataset']} {t['tf_kind']} {t['workload']}" for t in table]
    ax.bar(range(len(table)), [t["auto_over_best"] for t in table],
           color=["C2" if t["within_target"] else "C3" for t in table])
    ax.axhline(TARGET, color="k", lw=0.8, ls="--")
    for i, t in enumerate(table):
        ax.annotate(t["auto"], (i, t["auto_over_best"]), fontsize=5, rotation=90, ha="center", va="bottom")
    ax.set_xticks(range(len(table)), labels, fontsize=5, rotation=70, ha="right")
    ax.set_ylabel("auto's time / best method's")
    _plots.save(fig, path, fields, "auto against the best method per scene and workload")
