"""Speed against accuracy: for step sizes 0.25, 0.5, 1, 2 and the filters ``sw`` and ``hw``
(CUDA only), the error of each image against the float64 reference (step 0.125) — PSNR, max
absolute error, and SSIM of the tone-mapped image — against ms per frame, with the Pareto
front per dataset.

Early ray termination is off by default (``--ert 1``) so the error is the discretisation's
alone; the reference is computed on every ``--stride``-th pixel of the full image.
"""
from __future__ import annotations

from . import _plots, _reference, _scenes
from ._common import machine_fields


def add_arguments(p):
    _scenes.add_common(p, "bonsai,nbody-256", res=192, repeat=3)
    p.add_argument("--steps", default="0.25,0.5,1,2")
    p.add_argument("--filters", default="sw,hw", help="hw is skipped where the backend has none")
    p.add_argument("--methods", default="hybrid-pc,naive")
    p.add_argument("--ert", type=float, default=1.0)
    p.add_argument("--stride", type=int, default=2, help="reference pixel lattice stride")


def pareto(points: list[tuple[float, float]]) -> list[int]:
    """Indices of the points (ms, error) that no other point beats in both (lower is better)."""
    keep = []
    for i, (t, e) in enumerate(points):
        if not any((t2 <= t and e2 <= e) and (t2 < t or e2 < e) for t2, e2 in points):
            keep.append(i)
    return keep


def run(args) -> int:
    import hyvol
    fields = machine_fields()
    _scenes.resolve_backend(args)
    rows, sink = [], _scenes.Sink(args, "accuracy", fields)
    for name in _scenes.names(args.datasets):
        vol = _scenes.load(name, args.data)
        tf = _scenes.tf_for(vol)
        cam = _scenes.camera(vol, args.res)
        ref = _reference.reference(vol, tf, cam, 0.125, args.stride)
        sel = []
        for filt in _scenes.names(args.filters):
            if args.backend == "cpu" and filt != "sw":
                continue
            for method in _scenes.names(args.methods):
                r = hyvol.Renderer(vol, tf, method, backend=args.backend, filter=filt)
                for step in (float(s) for s in _scenes.names(args.steps)):
                    ms, st, (rgba, _) = _scenes.frame_ms(r, cam, args.repeat, step=step, ert=args.ert)
                    lat = _reference.on_lattice(rgba, args.stride)
                    row = {**_scenes.describe(vol), "tf": tf.name, "camera": _scenes.cam_text(cam), "res": args.res,
                           "method": method, "backend": st["backend"], "filter": filt, "step": step, "ert": args.ert,
                           "ms": ms, "ms_min": st["ms_min"], "psnr_db": _reference.psnr(lat, ref),
                           "max_abs": _reference.max_abs(lat, ref), "ssim": _reference.ssim(lat, ref),
                           "ref_step": 0.125, "ref_stride": args.stride}
                    sel.append(row)
                    print(f"  {vol.name:14s} {filt} {method:10s} step {step:<5g} {ms:9.2f} ms  "
                          f"PSNR {row['psnr_db']:6.2f} dB  max {row['max_abs']:.2e}  SSIM {row['ssim']:.5f}", flush=True)
        front = set(pareto([(r["ms"], -r["psnr_db"]) for r in sel]))
        for i, r in enumerate(sel):
            r["pareto"] = int(i in front)
        sink.add(sel)
        rows += sel
        del vol
    if not args.no_plot:
        _plot(rows, _scenes.png_path(args, "accuracy", fields), fields)
    return 0


def _shown(db):
    return min(float(db), 150.0)      # identical images (inf dB) sit at the top of the axis


def _plot(rows, path, fields):
    plt = _plots.pyplot()
    if plt is None:
        return
    sets = list(dict.fromkeys(r["dataset"] for r in rows))
    fig, axes = plt.subplots(1, len(sets), figsize=(5 * len(sets), 4), squeeze=False)
    for ax, d in zip(axes[0], sets):
        sel = [r for r in rows if r["dataset"] == d]
        for (m, f) in dict.fromkeys((r["method"], r["filter"]) for r in sel):
            rs = sorted((r for r in sel if r["method"] == m and r["filter"] == f), key=lambda r: r["step"])
            ax.plot([r["ms"] for r in rs], [_shown(r["psnr_db"]) for r in rs], "o-" if f == "sw" else "s--",
                    color=_plots.COLORS.get(m), label=f"{m} {f}")
            for r in rs:
                ax.annotate(f"{r['step']:g}", (r["ms"], _shown(r["psnr_db"])), fontsize=6)
        front = sorted((r for r in sel if r["pareto"]), key=lambda r: r["ms"])
        ax.step([r["ms"] for r in front], [_shown(r["psnr_db"]) for r in front], "k:", where="post", label="Pareto front")
        ax.axhline(50, color="0.7", lw=0.8)
        ax.set_xscale("log")
        ax.set_xlabel("ms per frame (labels: step)")
        ax.set_ylabel("PSNR vs float64 step-0.125 reference (dB)")
        ax.set_title(d, fontsize=9)
        ax.legend(fontsize=6)
    _plots.save(fig, path, fields, "speed against accuracy")
