"""The paper's Fig. 3: frames per second for every method on every dataset, with the TF
that suits it and with a dense TF that leaves nothing empty (the overhead of each structure
when nothing can be skipped); ``naive`` is the line to beat.

Frame times are the renderer's own ``render_ms`` (median after a warm-up frame, index built
beforehand); samples per frame come from one extra frame with the counters on.
"""
from __future__ import annotations

from . import _plots, _scenes
from ._common import machine_fields


def add_arguments(p):
    _scenes.add_common(p, "aneurism,bonsai,smoke,nbody-256", res=256, repeat=3)
    p.add_argument("--methods", default=",".join(_scenes.METHODS))
    p.add_argument("--tfs", default="default,dense", help="TF kinds: default, dense")
    p.add_argument("--no-counters", action="store_true", help="skip the counted frame (samples per frame)")


def scene_rows(vol, tf, cam, methods, args, tf_kind="default") -> list[dict]:
    """One row per method: ms and FPS for this volume, TF and camera (shared with fig5)."""
    import hyvol
    rows = []
    r = None
    for method in methods:
        # One renderer per scene: the volume is uploaded once, each method adds its index.
        if r is None:
            r = hyvol.Renderer(vol, tf, method, backend=args.backend, filter=args.filter)
        else:
            r.build_ms = 0.0
            r.set_method(method)
        ms, st, _ = _scenes.frame_ms(r, cam, args.repeat)
        row = {**_scenes.describe(vol), "tf": tf.name, "tf_kind": tf_kind, "camera": _scenes.cam_text(cam),
               "res": cam.width, "method": method, "backend": st["backend"], "filter": st["filter"],
               "step": st["step"], "ert": st["ert"], "ms": ms, "ms_min": st["ms_min"], "fps": 1e3 / ms if ms > 0 else "",
               "build_ms": r.build_ms, "leaves": st["leaves"], "nodes": st["nodes"],
               "index_bytes": st["index_bytes"]}
        if not getattr(args, "no_counters", False):
            _, cs, _ = r.render(cam, counters=True)
            row["samples"], row["steps"] = cs["samples"], cs["steps"]
        rows.append(row)
    del r
    naive = next((x["ms"] for x in rows if x["method"] == "naive"), None)
    for x in rows:
        x["speedup_vs_naive"] = naive / x["ms"] if naive and x["ms"] else ""
        print(f"  {x['dataset']:22s} {x['tf_kind']:7s} {x['method']:10s} {x['ms']:9.2f} ms  "
              f"{x['speedup_vs_naive'] if x['speedup_vs_naive'] == '' else round(x['speedup_vs_naive'], 2)}x naive",
              flush=True)
    return rows


def run(args) -> int:
    fields = machine_fields()
    _scenes.resolve_backend(args)
    methods = _scenes.names(args.methods)
    rows, sink = [], _scenes.Sink(args, "fig3", fields)
    for name in _scenes.names(args.datasets):
        vol = _scenes.load(name, args.data)
        cam = _scenes.camera(vol, args.res)
        for kind in _scenes.names(args.tfs):
            new = scene_rows(vol, _scenes.tf_for(vol, kind), cam, methods, args, kind)
            sink.add(new)
            rows += new
        del vol
    if not args.no_plot:
        _plot(rows, _scenes.png_path(args, "fig3", fields), fields, methods)
    return 0


def _plot(rows, path, fields, methods):
    plt = _plots.pyplot()
    if plt is None:
        return
    kinds = list(dict.fromkeys(r["tf_kind"] for r in rows))
    fig, axes = plt.subplots(1, len(kinds), figsize=(6.5 * len(kinds), 4), squeeze=False)
    for ax, kind in zip(axes[0], kinds):
        sel = [r for r in rows if r["tf_kind"] == kind]
        sets = list(dict.fromkeys(r["dataset"] for r in sel))
        series = {m: [next((r["fps"] for r in sel if r["dataset"] == d and r["method"] == m), None) for d in sets]
                  for m in methods}
        _plots.grouped_bars(ax, sets, series, log=True, ylabel="frames per second")
        ax.set_title(f"TF: {kind}, {sel[0]['res']}², {sel[0]['backend']} {sel[0]['filter']}", fontsize=9)
    _plots.save(fig, path, fields, "Fig. 3: FPS per method")
