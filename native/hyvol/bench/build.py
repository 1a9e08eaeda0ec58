"""Index build: the paper's Table 1, build and update_tf time per method and phase, range tree.

Writes, under bench/results/ (TAG is the host kind, e.g. cpu-2c or h100-16c):
  build_table1_TAG.csv   height, nodes, KB of the shallow and deep trees per volume, with occupancy
  build_times_TAG.csv    build and update_tf time per method and phase, per thread count
  build_range_tree_TAG.csv  range-tree build time per TF size
  build_raster_TAG.csv   the sweep's raster / axes / top-level binning choice: sweep time vs leaf volume
  build_times_TAG.png, build_raster_TAG.png
Runs without Blender or a GPU: ``python -m hyvol bench build --sizes 256,512,1024,2048``.
"""
from __future__ import annotations

import os
import statistics
import time

import numpy as np

from ._common import machine_fields, results_dir, write_csv
from .io import RAW_FILES, _data_dir, _tag

METHODS = ("naive", "grid", "kd-shallow", "kd-deep", "hybrid-mm", "hybrid-pc")
PHASES = ("classify_ms", "svt_ms", "sweep_ms", "grid_ms", "range_tree_ms")
STUDY = {"raster": (1, 2, 4, 8, 16), "max_bins": (0, 32, 64), "all_axes": (True, False)}


def add_arguments(p):
    p.add_argument("--sizes", default="256,512", help="nbody sizes, comma-separated (1024 and 2048 for big hosts)")
    p.add_argument("--data", default=None, help="folder with the shared volumes (default: HYVOL_DATA or ../shared/data)")
    p.add_argument("--repeat", type=int, default=5, help="timed repetitions per case (the median is reported)")
    p.add_argument("--threads", default="max", help="OpenMP thread counts to time, e.g. 1,max")
    p.add_argument("--study-sizes", default="256",
                   help="nbody sizes in the raster/axes/binning study (empty: only the shared volumes)")
    p.add_argument("--no-study", action="store_true", help="skip the raster/axes/binning study")
    p.add_argument("--tag", default=None, help="host kind in the file names (default: from the machine)")
    p.add_argument("--results", default=None, help="results folder (default: bench/results)")
    p.add_argument("--no-plot", action="store_true", help="skip the PNGs")


def _ints(text):
    return [int(x) for x in str(text).split(",") if x.strip()]


def _volumes(args):
    from .. import generate, io
    data = _data_dir(args.data)
    for name in RAW_FILES:
        if data is not None and (data / name).is_file():
            vol = io.load(data / name)
            yield vol.name or name.split("_")[0], vol
    for n in _ints(args.sizes):
        yield f"nbody-{n}", generate.nbody(n)


def _shifted(tf, shift=0.03):
    """The same TF with its alpha moved up the value range: changes which ranges are empty."""
    from ..tf import TransferFunction
    a = tf.alpha
    k = max(1, int(round(shift * tf.n)))
    b = np.concatenate([np.zeros(k, np.float32), a[:-k]])
    return TransferFunction(np.c_[tf.rgba[:, :3], b], tf.range, name=f"{tf.name}+{shift:g}")


def _recoloured(tf):
    from ..tf import TransferFunction
    return TransferFunction(np.c_[tf.rgba[:, :3][:, ::-1], tf.alpha * 0.5], tf.range, name=f"{tf.name}-recolour")


def _median_stats(runs):
    keys = [k for k, v in runs[0].items() if isinstance(v, (int, float)) and not isinstance(v, bool)]
    out = dict(runs[0])
    for k in keys:
        vals = [r[k] for r in runs if r.get(k) is not None]
        if vals:
            out[k] = statistics.median(vals)
    return out


def _table1(base, name, vol, tf, shallow=("children",)):
    """Table 1's rows: a shallow tree per halting rule in ``shallow`` (index.SHALLOW_RULES; the
    "paper" one is named kd-shallow-paper), then the deep tree."""
    from .. import index
    rows = []
    trees = [("kd-shallow" if r == "children" else f"kd-shallow-{r}", "kd-shallow", r) for r in shallow]
    for tree, method, rule in trees + [("kd-deep", "kd-deep", "children")]:
        ix = index.build(vol, tf, method, kd=index.KdOptions(shallow=rule))
        s = ix.stats
        rows.append({**base, "dataset": name, "dims": "x".join(map(str, vol.dims)), "tf": tf.name,
                     "tree": tree, "height": s["height_tree"], "nodes": s["nodes"], "leaves": s["leaves"],
                     "kb": round(ix.nodes.nbytes / 1024, 2), "occupancy": s["occupancy"],
                     "leaf_fraction": s["leaf_fraction"], "build_ms": round(s["build_ms"], 2)})
    return rows


def _times(base, name, vol, tf, repeat):
    from .. import index
    rows = []
    tf2, tf3 = _shifted(tf), _recoloured(tf)
    for method in METHODS:
        builds, cpu = [], []
        for _ in range(repeat):
            c0 = time.process_time()
            builds.append(index.build(vol, tf, method).stats)
            cpu.append((time.process_time() - c0) * 1e3)
        s = _median_stats(builds)
        row = {**base, "dataset": name, "dims": "x".join(map(str, vol.dims)), "method": method, "case": "build",
               "ms": round(s["build_ms"], 3), **{p: round(s[p], 3) for p in PHASES},
               "index_bytes": s["index_bytes"], "index_pct_of_volume": round(100 * s["index_bytes"] / vol.nbytes, 4),
               "occupancy": s["occupancy"], "empty_cell_fraction": s["empty_cell_fraction"],
               "leaf_fraction": s["leaf_fraction"],
               # CPU time of all threads: on a shared host it is less disturbed than wall time.
               "cpu_ms": round(statistics.median(cpu), 3)}
        rows.append(row)
        ix = index.build(vol, tf, method)
        for case, other in (("update_tf", tf2), ("update_tf-recolour", tf3)):
            ups, cpu = [], []
            for i in range(repeat):
                c0 = time.process_time()
                ix.update_tf(other if i % 2 == 0 else tf)
                cpu.append((time.process_time() - c0) * 1e3)
                ups.append(dict(ix.stats))
            u = _median_stats(ups)
            rows.append({**row, "case": case, "ms": round(u["update_ms"], 3), **{p: round(u[p], 3) for p in PHASES},
                         "cpu_ms": round(statistics.median(cpu), 3)})
    return rows


def _range_tree_rows(base):
    from .. import index
    rows = []
    rng = np.random.default_rng(0)
    for n in (256, 512, 1024, 2048, 4096, 8192):
        a = rng.random(n).astype(np.float32)
        reps = 2000
        t0 = time.perf_counter()
        for _ in range(reps):
            index.range_tree(a)
        per = (time.perf_counter() - t0) / reps * 1e3
        rows.append({**base, "entries": n, "ms": round(per, 5), "repeat": reps,
                     "note": "hyvol._core.range_tree through Python (call overhead included)"})
    return rows


def _study(base, name, vol, tf):
    from .. import index
    rows = []
    for method in ("kd-shallow", "kd-deep"):
        for raster in STUDY["raster"]:
            for max_bins in STUDY["max_bins"]:
                for all_axes in STUDY["all_axes"]:
                    kd = index.KdOptions(raster=raster, max_bins=max_bins, all_axes=all_axes)
                    runs = [index.build(vol, tf, method, kd=kd).stats for _ in range(2)]
                    s = _median_stats(runs)
                    rows.append({**base, "dataset": name, "tree": method, "raster": raster, "max_bins": max_bins,
                                 "axes": "xyz" if all_axes else "longest", "sweep_ms": round(s["sweep_ms"], 3),
                                 "leaf_fraction": s["leaf_fraction"], "nodes": s["nodes"],
                                 "height": s["height_tree"]})
    return rows


def _plot_times(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    builds = [r for r in rows if r["case"] == "build" and r["method"] != "naive"]
    datasets = list(dict.fromkeys(r["dataset"] for r in builds))
    threads = sorted({r["threads"] for r in builds})
    fig, axes = plt.subplots(len(threads), len(datasets), figsize=(2.8 * len(datasets), 3.4 * len(threads)),
                             squeeze=False)
    colours = dict(zip(PHASES, ("#4c72b0", "#dd8452", "#55a868", "#c44e52", "#8172b3")))
    for ax, (th, ds) in zip(axes.ravel(), [(t, d) for t in threads for d in datasets]):
        rs = [r for r in builds if r["dataset"] == ds and r["threads"] == th]
        bottom = np.zeros(len(rs))
        for p in PHASES:
            v = np.array([r[p] for r in rs])
            ax.bar(range(len(rs)), v, bottom=bottom, color=colours[p], label=p[:-3])
            bottom += v
        ups = [next((u["ms"] for u in rows if u["case"] == "update_tf" and u["dataset"] == ds
                     and u["threads"] == th and u["method"] == r["method"]), np.nan) for r in rs]
        ax.plot(range(len(rs)), ups, "k_", markersize=14, mew=2, label="update_tf")
        ax.set_xticks(range(len(rs)), [r["method"] for r in rs], rotation=60, fontsize=8)
        ax.set_title(f"{ds}, {th} threads", fontsize=9)
        ax.set_ylabel("ms")
    axes[0][0].legend(fontsize=7)
    fig.suptitle(f"hyvol index build per phase ({rows[0]['cpu']}, {rows[0]['date'][:10]})", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_study(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    datasets = list(dict.fromkeys(r["dataset"] for r in rows))
    trees = ("kd-shallow", "kd-deep")
    fig, axes = plt.subplots(2, len(datasets), figsize=(3.4 * len(datasets), 7), squeeze=False)
    for ax, (tree, ds) in zip(axes.ravel(), [(t, d) for t in trees for d in datasets]):
        for (mb, axs), mk in zip([(b, a) for b in STUDY["max_bins"] for a in ("xyz", "longest")], "os^vDx"):
            rs = [r for r in rows if r["dataset"] == ds and r["tree"] == tree and r["max_bins"] == mb
                  and r["axes"] == axs]
            ax.plot([r["sweep_ms"] for r in rs], [100 * r["leaf_fraction"] for r in rs], marker=mk,
                    label=f"bins {mb or 'off'}, {axs}")
            for r in rs:
                ax.annotate(str(r["raster"]), (r["sweep_ms"], 100 * r["leaf_fraction"]), fontsize=6)
        ax.set_xscale("log")
        ax.set_xlabel("sweep ms")
        ax.set_ylabel("% of volume in leaves")
        ax.set_title(f"{ds} {tree}", fontsize=9)
    axes[0][0].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(args) -> int:
    from .. import tf as tfmod
    from ..index import native_threads, set_native_threads
    fields = machine_fields()
    tag = args.tag or _tag(fields)
    out = results_dir(args.results, tag)
    max_threads = native_threads()
    threads = [max_threads if t.strip() == "max" else int(t) for t in args.threads.split(",")]
    base = {**fields, "suite": "build", "load_avg": round(os.getloadavg()[0], 2),
            "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY", "")}
    table, times, study = [], [], []
    for name, vol in _volumes(args):
        tf = figure_tf(vol)
        set_native_threads(max_threads)
        table += _table1({**base, "threads": max_threads}, name, vol, tf)
        print(f"{name}: " + "; ".join(f"{r['tree']} height {r['height']} nodes {r['nodes']} {r['kb']} KB"
                                       for r in table[-2:]) + f"; occupancy {100 * table[-1]['occupancy']:.3f} %",
              flush=True)
        for th in threads:
            set_native_threads(th)
            rows = _times({**base, "threads": th}, name, vol, tf, args.repeat)
            times += rows
            pc = next(r for r in rows if r["method"] == "hybrid-pc" and r["case"] == "update_tf")
            bd = next(r for r in rows if r["method"] == "hybrid-pc" and r["case"] == "build")
            print(f"  {th} threads: hybrid-pc build {bd['ms']:.1f} ms, update_tf {pc['ms']:.1f} ms", flush=True)
        set_native_threads(max_threads)
        is_study = not args.no_study and (not name.startswith("nbody")
                                          or int(name.split("-")[1]) in _ints(args.study_sizes))
        if is_study:
            study += _study({**base, "threads": max_threads}, name, vol, tf)
        del vol
    set_native_threads(max_threads)
    rt = _range_tree_rows({**base, "threads": 1})
    print("range tree: " + ", ".join(f"{r['entries']}: {1e3 * r['ms']:.1f} us" for r in rt))
    paths = [write_csv(out / f"build_table1_{tag}.csv", table), write_csv(out / f"build_times_{tag}.csv", times),
             write_csv(out / f"build_range_tree_{tag}.csv", rt)]
    if study:
        paths.append(write_csv(out / f"build_raster_{tag}.csv", study))
    if not args.no_plot:
        try:
            _plot_times(times, out / f"build_times_{tag}.png")
            paths.append(out / f"build_times_{tag}.png")
            if study:
                _plot_study(study, out / f"build_raster_{tag}.png")
                paths.append(out / f"build_raster_{tag}.png")
        except ImportError:
            print("matplotlib is missing: no plots")
    for p in paths:
        print(f"wrote {p}")
    return 0
