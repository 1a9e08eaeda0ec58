"""Frame times, samples and samples / oracle of every method (issue 4's "What to measure").

Per dataset and method: the median kernel time of ``--repeat`` frames after a warm-up, the
samples a frame takes, the oracle (lattice samples with alpha > 0) and their ratio, and
G samples / s. One index per (dataset, method) serves every filter mode. On the CPU
``--threads`` lists the pool sizes to measure Warp's scaling with.

On the GPU machine (no Warp, no OpenVDB; smoke travels as smoke.npy)::

    CMAKE_ARGS=-DCMAKE_CUDA_ARCHITECTURES=90 pip install --no-build-isolation --no-deps ./native
    HYVOL_DATA=DIR python -m pytest tests/gpu
    python -m hyvol bench render --data DIR            # 2160x2160, hw and sw
"""
from __future__ import annotations

import os
import time

from . import _scenes

DEFAULT_DATASETS = "aneurism,bonsai,smoke,nbody-256,nbody-512,nbody-1024"


def add_arguments(p):
    _scenes.add_common(p, DEFAULT_DATASETS, res=2160, repeat=3)
    p.add_argument("--methods", default=",".join(_scenes.METHODS))
    p.add_argument("--filters", default=None, help="comma-separated filter modes (default: hw,sw on CUDA, sw on the CPU)")
    p.add_argument("--threads", default=None, help="CPU only: comma-separated pool sizes (default: all cores)")
    p.add_argument("--step", type=float, default=1.0)
    p.add_argument("--ert", type=float, default=0.99)
    p.add_argument("--shallow", default="children", choices=("children", "paper"),
                   help="the shallow tree's halting rule (index.KdOptions.shallow); paper writes render-paper-shallow_TAG.csv")


def _row(vol, cam, method, filt, threads, ms, st, cst, build_ms):
    samples, oracle = cst["samples"], cst["oracle"]
    return {**_scenes.describe(vol), "res": cam.width, "method": method, "backend": st["backend"],
            "filter": filt, "threads": threads or "", "step": st["step"], "ert": st["ert"], "ms": ms,
            "ms_min": st["ms_min"], "frame_ms": st["frame_ms"], "fps": 1e3 / ms if ms > 0 else "", "samples": samples, "oracle": oracle,
            "samples_per_oracle": samples / oracle if oracle else "", "steps": cst["steps"],
            "gsamples_per_s": samples / ms / 1e6 if ms > 0 else "", "build_ms": build_ms,
            "leaves": st["leaves"], "nodes": st["nodes"], "index_bytes": st["index_bytes"],
            # the host's 1-minute load: on a shared machine it says how many cores were really free
            "load_avg": round(os.getloadavg()[0], 2)}


def run(args) -> int:
    import hyvol
    from ..index import KdOptions
    from ..rendering import Renderer
    fields = _scenes.machine_fields()
    backend = _scenes.resolve_backend(args)
    filters = _scenes.names(args.filters) if args.filters else (["hw", "sw"] if backend == "cuda" else ["sw"])
    threads = [int(t) for t in _scenes.names(args.threads)] if args.threads and backend == "cpu" else [None]
    methods = _scenes.names(args.methods)
    rows = []
    for name in _scenes.names(args.datasets):
        t0 = time.perf_counter()
        try:
            vol = _scenes.load(name, args.data)
        except hyvol.HyvolError as e:
            print(f"skip {name}: {e}", flush=True)
            continue
        print(f"{name}: {vol!r} loaded in {time.perf_counter() - t0:.1f} s", flush=True)
        tf = _scenes.tf_for(vol)
        cam = _scenes.camera(vol, args.res)
        for method in methods:
            t1 = time.perf_counter()
            kd = KdOptions(shallow=args.shallow)
            index = hyvol.build(vol, tf, method, kd=kd) if method != "naive" else vol
            build_ms = (time.perf_counter() - t1) * 1e3 if method != "naive" else 0.0
            for filt in filters:
                for nt in threads:
                    r = Renderer(index, tf, method, backend=backend, filter=filt, threads=nt)
                    ms, st, _ = _scenes.frame_ms(r, cam, args.repeat, step=args.step, ert=args.ert)
                    _, cst, _ = r.render(cam, step=args.step, ert=args.ert, counters=True)
                    row = _row(vol, cam, method, filt, nt, ms, st, cst, build_ms)
                    rows.append(row)
                    print(f"  {name:12s} {method:10s} {filt} {('t=%d' % nt) if nt else '':4s} {ms:9.2f} ms "
                          f"{row['samples'] / 1e6:10.1f} M samples  x{row['samples_per_oracle'] or 0:.3f} oracle "
                          f"{row['gsamples_per_s'] or 0:7.2f} G/s", flush=True)
                    del r
            del index
        del vol
        _speedups(rows)
        if rows:   # after every dataset, so a run cut short keeps what it measured
            path = _scenes.write(args, "render", rows, fields,
                                 stem="render-paper-shallow" if args.shallow == "paper" else None)
    if not rows:
        return 1
    if not args.no_plot:
        _plot(rows, _scenes.png_path(args, "render", fields), fields)
    print(f"wrote {path}")
    return 0


def _speedups(rows):
    for x in rows:
        base = next((y["ms"] for y in rows if y["dataset"] == x["dataset"] and y["method"] == "naive"
                     and y["filter"] == x["filter"] and y["threads"] == x["threads"]), None)
        x["speedup_vs_naive"] = base / x["ms"] if base and x["ms"] else ""


def _plot(rows, path, fields):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    keys = sorted({(r["filter"], r["threads"]) for r in rows}, key=str)
    datasets = list(dict.fromkeys(r["dataset"] for r in rows))
    methods = list(dict.fromkeys(r["method"] for r in rows))
    fig, axes = plt.subplots(1, len(keys), figsize=(6 * len(keys), 4.5), squeeze=False)
    for ax, (filt, nt) in zip(axes[0], keys):
        w = 0.8 / max(1, len(methods))
        for j, m in enumerate(methods):
            ys = [next((r["ms"] for r in rows if r["dataset"] == d and r["method"] == m and r["filter"] == filt
                        and r["threads"] == nt), 0) for d in datasets]
            ax.bar([i + j * w for i in range(len(datasets))], ys, w, label=m)
        ax.set_xticks([i + 0.4 - w / 2 for i in range(len(datasets))], datasets, rotation=20)
        ax.set_yscale("log")
        ax.set_ylabel("ms per frame")
        res = rows[0]["res"]
        ax.set_title(f"{res}x{res}, {rows[0]['backend']} {filt}{f', {nt} threads' if nt else ''}")
        ax.legend(fontsize=7)
    fig.suptitle(f"{fields['card'] if rows[0]['backend'] == 'cuda' else fields['cpu']} — {fields['date']}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"wrote {path}", flush=True)
