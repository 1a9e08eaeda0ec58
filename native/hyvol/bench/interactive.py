"""A scripted interactive session: TF edits (each moves the empty/non-empty threshold, so the
index re-classifies) and camera moves (an orbit) on one volume with one Renderer — time per
TF change (update_tf + upload + frame) and per camera move (leaf order + frame), and host
and GPU memory before and after (flat: no leak)."""
from __future__ import annotations

import statistics
import subprocess
import time

from . import _plots, _scenes
from ._common import machine_fields


def add_arguments(p):
    _scenes.add_common(p, "nbody-256", res=256, repeat=1)
    p.add_argument("--method", default="hybrid-pc")
    p.add_argument("--edits", type=int, default=30, help="TF changes (the issue's session: 100)")
    p.add_argument("--moves", type=int, default=30, help="camera moves (the issue's session: 100)")


def host_rss_mb() -> float:
    for line in open("/proc/self/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def gpu_used_mb():
    try:
        out = subprocess.run(["nvidia-smi", "--query-gpu=memory.used", "--format=csv,noheader,nounits"],
                             capture_output=True, text=True, timeout=20).stdout.split()
        return float(out[0]) if out else ""
    except (OSError, subprocess.SubprocessError, ValueError):
        return ""


def session(vol, tf, method, args, res) -> tuple[list[dict], dict]:
    """Per-event rows and a summary row of one scripted session."""
    import hyvol
    events = []
    mem0 = (host_rss_mb(), gpu_used_mb())
    t0 = time.perf_counter()
    r = hyvol.Renderer(vol, tf, method, backend=args.backend, filter=args.filter)
    cam = _scenes.camera(vol, res)
    r.render(cam)                                  # warm-up: kernels, caches, first upload
    setup_ms = (time.perf_counter() - t0) * 1e3
    mem1 = (host_rss_mb(), gpu_used_mb())
    edited = _scenes.tf_edit(tf)
    for k in range(args.edits):
        t = time.perf_counter()
        r.set_tf(edited if k % 2 == 0 else tf)
        _, st, _ = r.render(cam)
        events.append({"event": "tf-change", "k": k, "ms": (time.perf_counter() - t) * 1e3,
                       "update_ms": r.index.stats.get("update_ms", "") if r.index is not None else "",
                       "render_ms": st["render_ms"]})
    for k in range(args.moves):
        c = _scenes.camera(vol, res, azimuth_deg=35.0 + 360.0 * (k + 1) / max(1, args.moves))
        t = time.perf_counter()
        _, st, _ = r.render(c)
        events.append({"event": "camera-move", "k": k, "ms": (time.perf_counter() - t) * 1e3,
                       "render_ms": st["render_ms"]})
    mem2 = (host_rss_mb(), gpu_used_mb())
    summary = {}
    for ev in ("tf-change", "camera-move"):
        ms = [e["ms"] for e in events if e["event"] == ev]
        if ms:
            summary[f"{ev}_ms_median"] = statistics.median(ms)
            summary[f"{ev}_ms_max"] = max(ms)
    upd = [e["update_ms"] for e in events if e["event"] == "tf-change" and e.get("update_ms") not in ("", None)]
    if upd:
        summary["update_tf_ms_median"] = statistics.median(upd)
    summary.update({"setup_ms": setup_ms, "host_mb_before": mem0[0], "host_mb_after_setup": mem1[0],
                    "host_mb_after_session": mem2[0], "host_mb_growth": mem2[0] - mem1[0],
                    "gpu_mb_before": mem0[1], "gpu_mb_after_setup": mem1[1], "gpu_mb_after_session": mem2[1],
                    "gpu_mb_growth": (mem2[1] - mem1[1]) if mem2[1] != "" and mem1[1] != "" else "",
                    "backend": r.backend.name, "edits": args.edits, "moves": args.moves})
    del r
    return events, summary


def run(args) -> int:
    fields = machine_fields()
    _scenes.resolve_backend(args)
    rows, per_event = [], []
    for name in _scenes.names(args.datasets):
        vol = _scenes.load(name, args.data)
        tf = _scenes.tf_for(vol)
        events, summary = session(vol, tf, args.method, args, args.res)
        base = {**_scenes.describe(vol), "tf": tf.name, "method": args.method, "res": args.res}
        rows.append({**base, "row": "summary", **summary})
        per_event += [{**base, "row": "event", **e} for e in events]
        print(f"  {vol.name}: TF change {summary.get('tf-change_ms_median', float('nan')):.1f} ms "
              f"(update_tf {summary.get('update_tf_ms_median', float('nan')):.1f}), camera move "
              f"{summary.get('camera-move_ms_median', float('nan')):.1f} ms, host RSS growth "
              f"{summary['host_mb_growth']:.1f} MB, GPU growth {summary['gpu_mb_growth']}", flush=True)
        del vol
    _scenes.write(args, "interactive", rows, fields)
    _scenes.write(args, "interactive", per_event, fields, stem="interactive_events")
    if not args.no_plot and per_event:
        _plot(per_event, _scenes.png_path(args, "interactive", fields), fields)
    return 0


def _plot(events, path, fields):
    plt = _plots.pyplot()
    if plt is None:
        return
    fig, ax = plt.subplots(figsize=(8, 3.6))
    for d in dict.fromkeys(e["dataset"] for e in events):
        for ev, mk in (("tf-change", "o"), ("camera-move", "s")):
            es = [e for e in events if e["dataset"] == d and e["event"] == ev]
            ax.plot(range(len(es)), [e["ms"] for e in es], mk + "-", ms=3, label=f"{d} {ev}")
    ax.set_yscale("log")
    ax.set_xlabel("event")
    ax.set_ylabel("ms (change + frame)")
    ax.legend(fontsize=7)
    _plots.save(fig, path, fields, "interactive session")
