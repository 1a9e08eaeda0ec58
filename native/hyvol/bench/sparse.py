"""Sparse storage: the bytes a volume takes as its 8³ bricks against its dense box, and the
frame time from the bricks against the dense array, across occupancy.

Per volume: ``dense_bytes``; ``resident_bytes`` of the brick pool (payload and tables);
``active_bytes``, the bytes of the voxels that differ from the background (the floor any
storage of the values has); the index build from each storage; and, where the backend
renders bricks, the frame time from each (``hybrid-pc``, default TF, orbit camera). The
generated clouds (``generate.clusters_grow``: three balls) sweep occupancy at one box size.
``--large 4096`` adds clouds made brick by brick (the dense box is never built) at
``--large-occupancy``, with the whole pipeline's time and the process's peak memory.

What the CUDA engine would hold for each pool is counted here on the host, from the arrays it
uploads: ``card_atlas_bytes`` (the 9³-slot atlas and its table, which either filter reads) and
``card_compact_bytes`` (the payload and its records, the ``sw`` filter's lean layout), with the
voxels in ``card_voxel_dtype`` (float16 for a float volume of halves).
"""
from __future__ import annotations

import statistics
import time

import numpy as np

from ._common import machine_fields, results_dir, write_csv
from .io import _data_dir, _tag


def add_arguments(p):
    p.add_argument("--size", type=int, default=256, help="box side of the generated clouds (default 256)")
    p.add_argument("--occupancy", default="0.001,0.005,0.01,0.02,0.05,0.1",
                   help="occupancies of the generated clouds, comma-separated")
    p.add_argument("--image", type=int, default=256, help="image side for the frame times (default 256)")
    p.add_argument("--backend", default="cpu", choices=("auto", "cuda", "cpu"))
    p.add_argument("--repeat", type=int, default=3, help="frames timed per storage")
    p.add_argument("--data", default=None, help="folder with the shared volumes (default: HYVOL_DATA or ../shared/data)")
    p.add_argument("--tag", default=None, help="host kind in the file names (default: from the machine)")
    p.add_argument("--results", default=None, help="results folder (default: bench/results)")
    p.add_argument("--no-plot", action="store_true", help="skip the PNG")
    p.add_argument("--no-shared", action="store_true", help="leave out the shared volumes")
    p.add_argument("--large", default="", help="box sides of clouds generated as bricks only, e.g. 4096 (default none)")
    p.add_argument("--large-occupancy", default="0.005", help="occupancies of the --large clouds")


def _volumes(args):
    import hyvol
    from .. import generate
    data = None if args.no_shared else _data_dir(args.data)
    if data is not None:
        for name in ("bonsai_256x256x256_uint8.raw", "aneurism_256x256x256_uint8.raw", "smoke.vdb"):
            path = data / name
            if path.exists():
                try:
                    yield name.split("_")[0].split(".")[0], hyvol.load(path)
                except hyvol.HyvolError as e:
                    print(f"skipping {name}: {e}", flush=True)
    for occ in (float(x) for x in args.occupancy.split(",") if x.strip()):
        # three balls of radius r (a fraction of the edge) fill 4 pi r^3 of the box
        yield f"cloud-{args.size}-{occ:g}", generate.clusters_grow(args.size, (occ / (4 * np.pi)) ** (1 / 3))


def _frame_ms(vol, tf, camera, backend, repeat):
    import hyvol
    try:
        r = hyvol.Renderer(hyvol.build(vol, tf, "hybrid-pc"), tf, "hybrid-pc", backend=backend)
        r.render(camera)
    except hyvol.HyvolError as e:
        return None, str(e)
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        r.render(camera)
        times.append((time.perf_counter() - t) * 1e3)
    return statistics.median(times), r.backend.name


def _over(row, key):
    return None if row[key] is None else round(row[key] / max(1, row["active_bytes"]), 3)


def _card_columns(row, pool):
    from ..rendering.cuda_backend import layout_bytes
    held = layout_bytes(pool)
    row.update({"card_voxel_dtype": held["voxel_dtype"], "card_atlas_bytes": held["atlas"],
                "card_compact_bytes": held["compact"]})
    for k in ("atlas", "compact"):
        row[f"card_{k}_over_active"] = _over(row, f"card_{k}_bytes")
    return row


def _card_note(row):
    return (f"on the card ({row['card_voxel_dtype']}): atlas {row['card_atlas_over_active']}x, "
            f"compact {row['card_compact_over_active']}x (sw)")


def _large_rows(args, fields):
    """Clouds too large for a dense box: generated, indexed and rendered from their bricks."""
    import resource

    import hyvol
    from .. import generate
    for size in (int(x) for x in args.large.split(",") if x.strip()):
        for occ in (float(x) for x in args.large_occupancy.split(",")):
            t = time.perf_counter()
            vol = generate.clusters_grow(size, (occ / (4 * np.pi)) ** (1 / 3), storage="sparse")
            gen_ms = (time.perf_counter() - t) * 1e3
            pool = vol.pool
            payload = np.asarray(pool.payload)
            bg = payload.dtype.type(pool.background)
            # no partial bricks at a side that is a multiple of 8: every stored voxel is a voxel
            active = int(sum(np.count_nonzero(payload[i:i + 4096] != bg) for i in range(0, len(payload), 4096)))
            tf = hyvol.tf.preset("sparse-simulation", value_range=(0.0, 255.0))
            t = time.perf_counter()
            index = hyvol.build(vol, tf, "hybrid-pc")
            build_ms = (time.perf_counter() - t) * 1e3
            camera = hyvol.Camera.orbit(vol, width=args.image, height=args.image)
            try:
                r = hyvol.Renderer(index, tf, "hybrid-pc", backend=args.backend)
                img, st, _ = r.render(camera)
                times = [r.render(camera)[1]["frame_ms"] for _ in range(args.repeat)]
                frame_ms, backend, held = statistics.median(times), st["backend"], st["resident_bytes"]
                lit = float(img[..., 3].max())
            except hyvol.HyvolError as e:
                frame_ms, backend, held, lit = None, f"not rendered: {e}", None, None
            item = np.dtype(vol.dtype).itemsize
            row = {**fields, "volume": f"cloud-{size}-{occ:g}", "dims": "x".join(map(str, vol.dims)),
                   "dtype": vol.dtype, "occupancy": round(active / float(size) ** 3, 6),
                   "dense_bytes": size ** 3 * item, "resident_bytes": vol.nbytes, "active_bytes": active * item,
                   "resident_over_active": round(vol.nbytes / max(1, active * item), 3),
                   "resident_over_dense": round(vol.nbytes / (size ** 3 * item), 4), "bricks": int(pool.brick_count),
                   "pool_ms": round(gen_ms, 1), "build_dense_ms": None, "build_sparse_ms": round(build_ms, 1),
                   "backend": backend, "image": f"{args.image}x{args.image}", "frame_dense_ms": None,
                   "frame_sparse_ms": None if frame_ms is None else round(frame_ms, 2),
                   "backend_bytes": held, "peak_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
                   "alpha_max": lit}
            _card_columns(row, pool)
            print(f"{row['volume']}: generated as {row['bricks']} bricks in {gen_ms / 1e3:.1f} s, "
                  f"{vol.nbytes / 2**30:.3f} GiB ({row['resident_over_active']}x its active voxels, "
                  f"{100 * row['resident_over_dense']:.2f} % of the box); index {build_ms / 1e3:.1f} s; "
                  f"frame {row['frame_sparse_ms']} ms on {backend}; peak RSS {row['peak_rss_bytes'] / 2**30:.2f} GiB; "
                  f"{_card_note(row)}",
                  flush=True)
            yield row


def run(args) -> int:
    import hyvol
    from .. import io
    fields = machine_fields()
    rows = list(_large_rows(args, fields)) if args.large else []
    for name, vol in _volumes(args):
        t = time.perf_counter()
        sp = io.sparse(vol)
        pool_ms = (time.perf_counter() - t) * 1e3
        bg = sp.pool.background
        active = int(np.count_nonzero(vol.data != np.asarray(bg, dtype=vol.data.dtype)))
        item = np.dtype(vol.dtype).itemsize
        tf = hyvol.tf.default_for(vol)
        builds = {}
        for label, v in (("dense", vol), ("sparse", sp)):
            t = time.perf_counter()
            hyvol.build(v, tf, "hybrid-pc")
            builds[label] = (time.perf_counter() - t) * 1e3
        camera = hyvol.Camera.orbit(vol, width=args.image, height=args.image)
        dense_ms, backend = _frame_ms(vol, tf, camera, args.backend, args.repeat)
        sparse_ms, why = _frame_ms(sp, tf, camera, args.backend, args.repeat)
        row = {**fields, "volume": name, "dims": "x".join(map(str, vol.dims)), "dtype": vol.dtype,
               "occupancy": round(active / vol.data.size, 6), "dense_bytes": vol.nbytes,
               "resident_bytes": sp.nbytes, "active_bytes": active * item,
               "resident_over_active": round(sp.nbytes / max(1, active * item), 3),
               "resident_over_dense": round(sp.nbytes / vol.nbytes, 4), "bricks": int(sp.pool.brick_count),
               "pool_ms": round(pool_ms, 1), "build_dense_ms": round(builds["dense"], 1),
               "build_sparse_ms": round(builds["sparse"], 1), "backend": backend, "image": f"{args.image}x{args.image}",
               "frame_dense_ms": None if dense_ms is None else round(dense_ms, 2),
               "frame_sparse_ms": None if sparse_ms is None else round(sparse_ms, 2)}
        rows.append(_card_columns(row, sp.pool))
        frames = (f"frame {row['frame_dense_ms']} ms dense, {row['frame_sparse_ms']} ms sparse" if sparse_ms is not None
                  else f"frame {row['frame_dense_ms']} ms dense; sparse not rendered: {why}")
        print(f"{name} {row['dims']} occupancy {100 * row['occupancy']:.3f} %: dense {vol.nbytes / 2**20:.1f} MiB, "
              f"bricks {sp.nbytes / 2**20:.2f} MiB ({row['resident_over_active']}x its active voxels); "
              f"index {row['build_dense_ms']} / {row['build_sparse_ms']} ms; {frames}; {_card_note(row)}", flush=True)
    tag = args.tag or _tag(fields)
    out = write_csv(results_dir(args.results, tag) / f"sparse_{tag}.csv", rows)
    print(f"-> {out}")
    if not args.no_plot:
        plot(rows, fields, str(out).replace(".csv", ".png"))
    return 0


def plot(rows, fields, path):
    from ._plots import pyplot, save
    plt = pyplot()
    if plt is None:
        return None
    clouds = [r for r in rows if r["volume"].startswith("cloud")]
    others = [r for r in rows if not r["volume"].startswith("cloud")]
    fig, (a, b) = plt.subplots(1, 2, figsize=(8.5, 3.4))
    for group, marker in ((clouds, "o-"), (others, "s")):
        if not group:
            continue
        occ = [100 * r["occupancy"] for r in group]
        a.plot(occ, [r["resident_bytes"] / 2**20 for r in group], marker, color="C3", label="bricks" if group is clouds else None)
        a.plot(occ, [r["dense_bytes"] / 2**20 for r in group], marker, color="0.45", label="dense" if group is clouds else None)
        a.plot(occ, [r["active_bytes"] / 2**20 for r in group], marker, color="C0", mfc="none",
               label="active voxels" if group is clouds else None)
        for key, color, label in (("card_atlas_bytes", "C1", "card: atlas"),
                                  ("card_compact_bytes", "C2", "card: compact (sw)")):
            held = [(100 * r["occupancy"], r[key] / 2**20) for r in group if r.get(key)]
            if held:
                a.plot(*zip(*held), marker, color=color, lw=0.8, ms=3, label=label if group is clouds else None)
        timed = [r for r in group if r["frame_sparse_ms"] is not None and r["frame_dense_ms"]]
        if timed:
            b.plot([100 * r["occupancy"] for r in timed], [r["frame_sparse_ms"] / r["frame_dense_ms"] for r in timed],
                   marker, color="C3")
    for r in others:
        a.annotate(r["volume"], (100 * r["occupancy"], r["resident_bytes"] / 2**20), fontsize=6)
    a.set_xscale("log"), a.set_yscale("log")
    a.set_xlabel("occupancy (% of voxels not background)", fontsize=8), a.set_ylabel("MiB", fontsize=8)
    a.legend(fontsize=7)
    b.axhline(1.0, color="0.6", lw=0.8)
    b.set_xscale("log")
    b.set_xlabel("occupancy (%)", fontsize=8), b.set_ylabel("frame time, bricks / dense", fontsize=8)
    return save(fig, path, fields, "Sparse storage")
