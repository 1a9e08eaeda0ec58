"""Where methods fail: hard scenes for every method — a dense TF, a TF with a narrow alpha
spike, a camera inside the volume and one grazing its top face, volumes one voxel thick
(1xNxN, NxNx1), values at the type's extremes, points of the occupancy sweeps, and the NaN
policy. For each: does every method stay exact (image equal to naive's within 1e-5, the
contract of DESIGN.md §5), and how does its time compare with naive's."""
from __future__ import annotations

import numpy as np

from . import _plots, _scenes
from ._common import machine_fields

EXACT = 1e-5


def add_arguments(p):
    _scenes.add_common(p, "", res=128, repeat=2)
    p.add_argument("--n", type=int, default=96, help="edge of the generated volumes")
    p.add_argument("--methods", default=",".join(_scenes.METHODS))


def _spike_tf(vol):
    from .. import tf as T
    n = 256
    rgba = np.zeros((n, 4))
    rgba[:, :3] = (1.0, 0.8, 0.4)
    rgba[n // 3, 3] = 0.8        # one entry: only values within one entry width of it show
    return T.TransferFunction(rgba, T.value_range_for(vol), name="narrow-spike")


def _extremes(n, dtype):
    """A ball whose values run to both ends of ``dtype``'s range, in empty space at the other end."""
    from ..volume import Volume
    info = np.iinfo(dtype) if np.dtype(dtype).kind in "iu" else np.finfo(dtype)
    c = (np.arange(n) + 0.5) / n - 0.5
    r = np.sqrt(c[:, None, None] ** 2 + c[None, :, None] ** 2 + c[None, None, :] ** 2)
    lo, hi = float(info.min), float(info.max)
    data = np.where(r < 0.35, hi - (hi - lo) * (r / 0.35), lo)
    return Volume(data.astype(dtype), name=f"extremes-{np.dtype(dtype).name}")


def _ramp_tf(vol):
    from .. import tf as T
    lo, hi = vol.value_range
    return T.from_points([(0.0, 0, 0, 0, 0), (0.5, 0.2, 0.5, 1.0, 0), (0.7, 1, 0.6, 0.2, 0.2), (1.0, 1, 1, 1, 0.6)],
                         (lo, hi), name="ramp")


def cases(n: int, res: int):
    """``(case, volume, tf, camera)`` for every hard scene (volumes made lazily)."""
    from .. import generate
    from ..camera import Camera
    from ..volume import Volume

    def nb():
        return generate.nbody(n)
    yield "dense-tf", nb, lambda v: _scenes.tf_for(v, "dense"), None
    yield "narrow-spike-tf", nb, _spike_tf, None

    def inside(v):
        ext = np.asarray(v.extent, dtype=float)
        return Camera.look_at(ext * 0.45, ext * np.array([0.9, 0.6, 0.55]), (0, 0, 1), res, res, 70.0)
    yield "camera-inside", nb, None, inside

    def grazing(v):
        ext = np.asarray(v.extent, dtype=float)
        # Rays skim the top face: the eye sits on its plane, the image straddles it.
        return Camera.look_at((ext[0] / 2, -ext[1], ext[2]), (ext[0] / 2, ext[1], ext[2]), (0, 0, 1), res, res, 30.0)
    yield "camera-grazing", nb, None, grazing
    yield "slab-1xNxN", lambda: Volume(np.ascontiguousarray(generate.nbody(n).data[:, :, n // 2:n // 2 + 1]),
                                       name="nbody-slab-x"), None, None
    yield "slab-NxNx1", lambda: Volume(np.ascontiguousarray(generate.nbody(n).data[n // 2:n // 2 + 1]),
                                       name="nbody-slab-z"), None, None
    for dt in ("uint16", "int16", "float32"):
        yield f"extremes-{dt}", (lambda dt=dt: _extremes(n, dt)), _ramp_tf, None
    yield "clusters-grow-holes", lambda: generate.clusters_grow(n, 0.2), None, None
    yield "clusters-many-512", lambda: generate.clusters_many(n, 512), None, None
    yield "holes", lambda: generate.holes(n), None, None


def nan_policy_row() -> dict:
    from ..errors import HyvolError
    from ..volume import Volume
    data = np.zeros((8, 8, 8), np.float32)
    data[2, 3, 4] = np.nan
    data[5, 5, 5] = np.inf
    try:
        Volume(data)
        return {"case": "nan-policy", "exact": 0, "note": "a volume with NaN/inf was accepted"}
    except HyvolError as e:
        return {"case": "nan-policy", "exact": 1, "note": f"rejected before any method runs: {e}"}


def run(args) -> int:
    import hyvol
    fields = machine_fields()
    _scenes.resolve_backend(args)
    methods = _scenes.names(args.methods)
    rows = []
    for case, make_vol, make_tf, make_cam in cases(args.n, args.res):
        vol = make_vol()
        tf = make_tf(vol) if make_tf else _scenes.tf_for(vol)
        cam = make_cam(vol) if make_cam else _scenes.camera(vol, args.res)
        base = {"case": case, **_scenes.describe(vol), "tf": tf.name, "camera": _scenes.cam_text(cam), "res": args.res}
        ref, naive_ms = None, None
        r = None
        for method in methods:
            if r is None:
                r = hyvol.Renderer(vol, tf, method, backend=args.backend, filter=args.filter)
            else:
                r.set_method(method)
            ms, st, (rgba, _) = _scenes.frame_ms(r, cam, args.repeat)
            if method == "naive":
                ref, naive_ms = rgba, ms
            diff = float(np.max(np.abs(rgba - ref))) if ref is not None else ""
            rows.append({**base, "method": method, "backend": st["backend"], "filter": st["filter"], "ms": ms,
                         "ms_min": st["ms_min"], "time_over_naive": ms / naive_ms if naive_ms else "",
                         "max_abs_vs_naive": diff, "exact": int(diff != "" and diff <= EXACT),
                         "alpha_max": float(rgba[..., 3].max()), "leaves": st["leaves"]})
            print(f"  {case:20s} {method:10s} {ms:9.2f} ms  |img - naive| {diff if diff == '' else f'{diff:.1e}'}"
                  f"{'' if rows[-1]['exact'] else '  NOT EXACT'}", flush=True)
        del r, vol
    rows.append(nan_policy_row())
    print(f"  nan-policy: {rows[-1]['note']}", flush=True)
    _scenes.write(args, "stability", rows, fields)
    if not args.no_plot:
        _plot(rows, _scenes.png_path(args, "stability", fields), fields, methods)
    bad = [f"{r['case']}:{r['method']}" for r in rows if not r["exact"]]
    # A report, not a test: the exactness tests live in tests/; here a failure is a finding.
    print("exact everywhere" if not bad else f"NOT exact: {', '.join(bad)}", flush=True)
    return 0


def _plot(rows, path, fields, methods):
    plt = _plots.pyplot()
    if plt is None:
        return
    sel = [r for r in rows if r.get("method")]
    case_names = list(dict.fromkeys(r["case"] for r in sel))
    fig, ax = plt.subplots(figsize=(11, 4))
    series = {m: [next((r["time_over_naive"] for r in sel if r["case"] == c and r["method"] == m), None)
                  for c in case_names] for m in methods if m != "naive"}
    _plots.grouped_bars(ax, case_names, series, log=True, ylabel="time / naive's (lower is better)")
    ax.axhline(1.0, color="0.4", lw=0.8)
    bad = [f"{r['case']}:{r['method']}" for r in sel if not r["exact"]]
    ax.set_title("all methods exact (image = naive's within 1e-5)" if not bad else "NOT exact: " + ", ".join(bad),
                 fontsize=8)
    _plots.save(fig, path, fields, "stability: hard scenes")
