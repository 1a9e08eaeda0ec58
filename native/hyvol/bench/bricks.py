"""Frame time and card memory from the brick pool against the dense volume, per filter.

For each scene, the same index, TF and orbit camera render from the dense volume and from its
bricks (``io.sparse``), frame about frame in turn so both see the same clocks; per storage,
filter and method the kernel time (``render_ms``, median and minimum), the whole call
(``frame_ms``), the voxel bytes the backend holds (``resident_bytes``), the largest pixel
difference between the two storages, and a TF edit's time (``tf_edit_ms``: ``set_tf`` to a
TF with a wider non-empty range and back, the index update and uploads; the pool holds every
brick that is not background whatever the TF, so an edit uploads no voxels, and
``edit_uploads`` lists what did go up).
"""
from __future__ import annotations

import statistics
import time

import numpy as np

from . import _scenes
from ._common import machine_fields, results_dir, write_csv


def add_arguments(p):
    _scenes.add_common(p, "nbody-1024,nbody-2048", res=2160, repeat=10)
    p.add_argument("--filters", default="hw,sw", help="comma-separated filters (default hw,sw)")
    p.add_argument("--methods", default="hybrid-pc,naive", help="comma-separated methods (default hybrid-pc,naive)")


def _timed(r, camera, repeat):
    kernel, call = [], []
    for _ in range(repeat):
        t = time.perf_counter()
        img, st, _ = r.render(camera)
        call.append((time.perf_counter() - t) * 1e3)
        kernel.append(st["render_ms"])
    return img, st, kernel, call


def _edit_ms(r, tfs, repeat=3):
    """Median time of set_tf between the TFs in turn, and the names uploaded on the way."""
    times, ups = [], set()
    for i in range(repeat * len(tfs)):
        uploads = getattr(r.backend, "uploads", None)
        if uploads is not None:
            uploads.clear()
        t = time.perf_counter()
        r.set_tf(tfs[(i + 1) % len(tfs)])
        times.append((time.perf_counter() - t) * 1e3)
        ups.update(uploads or ())
    return statistics.median(times), "+".join(sorted(ups))


def _wider(tf):
    """tf with its alpha spread to the entries next to every non-empty one: more cells non-empty."""
    import hyvol
    rgba = tf.rgba.copy()
    a = rgba[:, 3]
    grown = np.maximum(a, np.maximum(np.roll(a, 3), np.roll(a, -3)) * 0.5)
    rgba[:, 3] = grown
    return hyvol.TransferFunction(rgba, tf.range, name=f"{tf.name}-wider")


def run(args) -> int:
    import hyvol
    from .. import io
    fields = machine_fields()
    rows = []
    for name in _scenes.names(args.datasets):
        vol = _scenes.load(name, args.data)
        t = time.perf_counter()
        sp = io.sparse(vol)
        pool_s = time.perf_counter() - t
        tf = _scenes.figure_tf(vol)
        res = args.res
        camera = hyvol.Camera.orbit(vol, width=res, height=res)
        print(f"{name}: {sp.pool.brick_count} of {np.prod(sp.pool.bricks)} bricks stored, pool in {pool_s:.1f} s",
              flush=True)
        for method in _scenes.names(args.methods):
            index = ({"dense": vol, "sparse": sp} if method == "naive"
                     else {"dense": hyvol.build(vol, tf, method), "sparse": hyvol.build(sp, tf, method)})
            for filt in _scenes.names(args.filters):
                rs = {k: hyvol.Renderer(index[k], tf, method, backend=args.backend, filter=filt) for k in index}
                for r in rs.values():
                    r.render(camera)   # warm: uploads, first launch
                got = {k: ([], [], None, None) for k in rs}
                for _ in range(args.repeat):   # in turn, so both storages see the same clocks
                    for k, r in rs.items():
                        img, st, kern, call = _timed(r, camera, 1)
                        got[k][0].extend(kern)
                        got[k][1].extend(call)
                        got[k] = (got[k][0], got[k][1], img, st)
                diff = float(np.abs(got["dense"][2] - got["sparse"][2]).max())
                edits = {k: _edit_ms(r, [tf, _wider(tf)]) for k, r in rs.items()}
                dense_ms = statistics.median(got["dense"][0])
                for k, (kern, call, img, st) in got.items():
                    row = {**fields, "scene": name, "storage": k, "filter": filt, "method": method,
                           "backend": st["backend"], "image": f"{res}x{res}",
                           "ms_median": round(statistics.median(kern), 4), "ms_min": round(min(kern), 4),
                           "frame_ms_median": round(statistics.median(call), 3),
                           "over_dense": round(statistics.median(kern) / dense_ms, 3),
                           "resident_bytes": st["resident_bytes"], "pool_layout": st["pool_layout"] or "",
                           "host_bytes": (vol if k == "dense" else sp).nbytes,
                           "max_abs_diff_vs_dense": diff, "tf_edit_ms": round(edits[k][0], 2),
                           "edit_uploads": edits[k][1]}
                    rows.append(row)
                    print(f"  {method} {filt} {k}: {row['ms_median']} ms (min {row['ms_min']}), "
                          f"{row['over_dense']}x dense, held {row['resident_bytes'] / 2**20:.1f} MiB"
                          f"{' (' + row['pool_layout'] + ')' if row['pool_layout'] else ''}, "
                          f"|sparse - dense| {diff:.3g}; TF edit {row['tf_edit_ms']} ms ({row['edit_uploads'] or 'nothing'} up)",
                          flush=True)
                del rs
    t = _scenes.tag(args, fields)
    out = write_csv(results_dir(args.results, t) / f"bricks_{t}.csv", rows)
    print(f"-> {out}")
    return 0
