"""The paper's Fig. 1: per-pixel sample counts (heat maps on one shared colour scale) for
naive, kd-shallow, kd-deep and hybrid-pc on a sparse dataset, beside the rendered image and
the oracle (the samples with alpha > 0 that a ray takes before early termination)."""
from __future__ import annotations

import numpy as np

from . import _plots, _reference, _scenes
from ._common import machine_fields

FIG1_METHODS = ("naive", "kd-shallow", "kd-deep", "hybrid-pc")


def add_arguments(p):
    _scenes.add_common(p, "nbody-256", res=256, repeat=1)
    p.add_argument("--methods", default=",".join(FIG1_METHODS))
    p.add_argument("--oracle-stride", type=int, default=1,
                   help="count the oracle on every k-th pixel (its total is then scaled by k^2)")


def run(args) -> int:
    import hyvol
    fields = machine_fields()
    _scenes.resolve_backend(args)
    rows = []
    for name in _scenes.names(args.datasets):
        vol = _scenes.load(name, args.data)
        tf = _scenes.tf_for(vol)
        cam = _scenes.camera(vol, args.res)
        k = max(1, args.oracle_stride)
        oracle = _reference.oracle(vol, tf, cam, 1.0, 0.99, stride=k)
        total_oracle = int(oracle.sum()) * k * k
        maps, image = {"oracle": oracle}, None
        for method in _scenes.names(args.methods):
            r = hyvol.Renderer(vol, tf, method, backend=args.backend, filter=args.filter)
            rgba, st, counts = r.render(cam, counters=True)
            maps[method] = counts["samples"]
            image = rgba if image is None else image
            rows.append({**_scenes.describe(vol), "tf": tf.name, "camera": _scenes.cam_text(cam), "res": args.res,
                         "method": method, "backend": st["backend"], "filter": st["filter"],
                         "samples": st["samples"], "steps": st["steps"], "oracle": total_oracle,
                         "oracle_stride": k,
                         "samples_over_oracle": st["samples"] / total_oracle if total_oracle else "",
                         "max_pixel_samples": int(counts["samples"].max()),
                         "pixels_below_oracle": int(np.count_nonzero(counts["samples"][::k, ::k] < oracle)),
                         "leaves": st["leaves"]})
            print(f"  {vol.name}: {method:10s} {st['samples']:12d} samples  "
                  f"{rows[-1]['samples_over_oracle'] if total_oracle else '-'} x oracle", flush=True)
        if not args.no_plot:
            _plot(image, maps, _scenes.png_path(args, "fig1", fields, stem=f"fig1_{name}"), fields, vol.name, args.res)
        del vol
    _scenes.write(args, "fig1", rows, fields)
    return 0


def _plot(image, maps, path, fields, name, res):
    plt = _plots.pyplot()
    if plt is None:
        # No matplotlib here (the GPU host): keep the arrays so `hyvol bench replot` draws them.
        np.savez_compressed(path.with_suffix(".npz"), image=image.astype(np.float16),
                            **{f"count_{k}": v.astype(np.int32) for k, v in maps.items()},
                            meta=np.array([name, str(res)]))
        print(f"wrote {path.with_suffix('.npz')}", flush=True)
        return
    k = 1 + len(maps)
    fig, axes = plt.subplots(1, k, figsize=(2.9 * k, 3.3))
    from matplotlib.colors import LogNorm
    axes[0].imshow(_plots.tone(image, background=0.0))
    axes[0].set_title("image", fontsize=8)
    vmax = max(int(m.max()) for m in maps.values()) or 1
    cmap = plt.get_cmap("inferno").with_extremes(bad="black")   # bad: pixels without a sample
    norm = LogNorm(vmin=1, vmax=max(vmax, 2))
    for ax, (label, m) in zip(axes[1:], maps.items()):
        im = ax.imshow(np.ma.masked_less(m, 1), cmap=cmap, norm=norm)
        ax.set_title(f"{label}: {int(m.sum()):,} samples", fontsize=7)
    for ax in axes:
        ax.axis("off")
    fig.colorbar(im, ax=list(axes), shrink=0.7, label="samples per pixel (log, one scale for all)")
    fig.suptitle(f"Fig. 1: samples per pixel, {name} at {res}² — "
                 f"{fields['card'] if fields['card'] != 'none' else fields['cpu']}, {fields['date'][:10]}", fontsize=9)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"wrote {path}", flush=True)
