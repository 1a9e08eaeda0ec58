"""The benchmark scenes every suite shares: datasets by name, their TFs and cameras, the
common command-line options, frame timing and the CSV rows (machine columns first)."""
from __future__ import annotations

import dataclasses
import os
import pathlib
import re
import statistics
import time

import numpy as np

from ..errors import HyvolError, VolumeError
from ._common import machine_fields, results_dir, write_csv

RAW = {"aneurism": "aneurism_256x256x256_uint8.raw", "bonsai": "bonsai_256x256x256_uint8.raw"}
# The GPU machine has no OpenVDB: there the smoke grid travels as an .npy copy of its voxels
# (uniform spacing, so images match the .vdb's up to a scale of the whole scene).
SMOKE = ("smoke.vdb", "smoke.npy")
SKIPPING = ("grid", "kd-shallow", "kd-deep", "hybrid-mm", "hybrid-pc")
METHODS = ("naive",) + SKIPPING


def add_common(p, datasets: str, res: int | None = None, repeat: int = 3):
    p.add_argument("--datasets", default=datasets,
                   help="comma-separated: aneurism, bonsai, smoke, nbody-N, clusters-grow-N-SIZE, clusters-many-N-COUNT")
    p.add_argument("--data", default=None, help="folder with the shared volumes (default: HYVOL_DATA or ../shared/data)")
    p.add_argument("--results", default=None, help="results folder (default: bench/results)")
    p.add_argument("--tag", default=None, help="host kind in the file names (default: from the machine)")
    p.add_argument("--no-plot", action="store_true", help="skip the PNG")
    p.add_argument("--repeat", type=int, default=repeat, help="timed repetitions (median reported)")
    p.add_argument("--append", action="store_true",
                   help="add rows to the suite's CSV instead of replacing it (a set split into steps)")
    if res is not None:
        p.add_argument("--res", type=int, default=res, help="image width = height in pixels")
        p.add_argument("--backend", default="auto", choices=("auto", "cuda", "cpu"))
        p.add_argument("--filter", default="sw", choices=("sw", "hw"))


def names(text: str) -> list[str]:
    return [s.strip() for s in str(text).split(",") if s.strip()]


def tag(args, fields) -> str:
    from .io import _tag
    return args.tag or _tag(fields)


def data_dir(arg):
    from .io import _data_dir
    return _data_dir(arg)


def load(name: str, data=None):
    """The volume a dataset name stands for (see ``add_common``'s --datasets help)."""
    from .. import generate, io
    base = data_dir(data)
    if name in RAW:
        if base is None or not (base / RAW[name]).is_file():
            raise VolumeError(f"dataset {name!r} needs {RAW[name]} in --data")
        return io.load(base / RAW[name])
    if name == "smoke":
        for f in SMOKE:
            if base is not None and (base / f).is_file():
                try:
                    vol = io.load(base / f)
                except HyvolError:
                    continue
                return vol if f.endswith(".vdb") else _renamed(vol, "smoke")
        raise VolumeError("dataset 'smoke' needs smoke.vdb (with OpenVDB) or smoke.npy in --data")
    m = re.fullmatch(r"nbody-(\d+)", name)
    if m:
        return generate.nbody(int(m.group(1)))
    m = re.fullmatch(r"clusters-grow-(\d+)-([0-9.]+)", name)
    if m:
        return generate.clusters_grow(int(m.group(1)), float(m.group(2)))
    m = re.fullmatch(r"clusters-many-(\d+)-(\d+)", name)
    if m:
        return generate.clusters_many(int(m.group(1)), int(m.group(2)))
    m = re.fullmatch(r"(sphere-shell|box|holes)-(\d+)", name)
    if m:
        return generate.by_name(m.group(1), int(m.group(2)))
    raise VolumeError(f"unknown benchmark dataset {name!r}")


def _renamed(vol, name):
    return dataclasses.replace(vol, name=name)


#: The presets the published figures use, by dataset name, over the range they used (the
#: type's for 8-bit data, else the data's). Kept apart from ``tf.default_for``, which now
#: looks at the data, so that every figure stays comparable with its earlier runs.
_FIGURE_PRESETS = (("bonsai", "ct-soft-tissue"), ("aneurism", "angiography"), ("smoke", "smoke"))


def figure_tf(vol):
    from .. import tf as T
    name = next((p for key, p in _FIGURE_PRESETS if key in vol.name), "sparse-simulation")
    lo, hi = (0.0, 255.0) if vol.dtype == "uint8" else vol.value_range
    return T.preset(name, value_range=(lo, hi if hi > lo else lo + 1.0))


def tf_for(vol, kind: str = "default"):
    """``default``: the figures' TF of the volume (``figure_tf``); ``dense``: the same colours
    with alpha raised so that no value is empty (nothing can be skipped)."""
    from .. import tf as T
    tf = figure_tf(vol)
    if kind == "default":
        return tf
    if kind == "dense":
        rgba = tf.rgba.astype(np.float64).copy()
        rgba[:, 3] = np.maximum(rgba[:, 3], 0.01)
        return T.TransferFunction(rgba, tf.range, name=tf.name + "-dense")
    raise HyvolError(f"unknown TF kind {kind!r}")


def tf_edit(tf, shift: float = 0.03):
    """The edit of an editing session: the alpha curve slides up the value range by ``shift``
    of its entries, so the empty/non-empty threshold moves and the index re-classifies.
    Unlike ``bench build``'s shifted TF, the entries it uncovers repeat the curve's first
    alpha instead of turning empty, so a TF with no empty value stays so."""
    from .. import tf as T
    k = max(1, int(round(shift * tf.n)))
    rgba = tf.rgba.astype(np.float64).copy()
    a = rgba[:, 3].copy()
    rgba[k:, 3] = a[:-k]
    rgba[:k, 3] = a[0]
    return T.TransferFunction(rgba, tf.range, name=f"{tf.name}+edit")


def camera(vol, res: int, **kw):
    from ..camera import Camera
    return Camera.orbit(vol, width=res, height=res, **kw)


def median_ms(fn, repeat: int) -> tuple[float, float, object]:
    """(median ms, min ms, last result) of ``fn()`` over ``repeat`` calls."""
    times, out = [], None
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        out = fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times), min(times), out


def frame_ms(renderer, cam, repeat: int, **kw) -> tuple[float, dict, object]:
    """Median render_ms of ``repeat`` frames after one warm-up (kernel compilation, caches);
    the stats carry ``ms_min`` too (this host's cores are shared, so the minimum is the
    steadier figure where the two differ)."""
    rgba, st, counts = renderer.render(cam, **kw)
    times = []
    for _ in range(max(1, repeat)):
        rgba, st, counts = renderer.render(cam, **kw)
        times.append(st["render_ms"])
    st = dict(st, ms_min=min(times))
    return statistics.median(times), st, (rgba, counts)


def resolve_backend(args) -> str:
    """``auto`` becomes ``cuda`` or ``cpu`` once per run, so the fallback warns only once."""
    if getattr(args, "backend", "auto") != "auto":
        return args.backend
    from ..rendering import cuda_status
    ok, why = cuda_status()
    if not ok:
        print(f"no usable CUDA device ({why}): rendering on the CPU (Warp)", flush=True)
    args.backend = "cuda" if ok else "cpu"
    if args.backend == "cpu":
        args.filter = "sw"
    return args.backend


def describe(vol) -> dict:
    """The dataset columns, and the host's 1-minute load when the scene was measured (the
    dev host's cores are shared, which is what makes its timings noisy)."""
    nx, ny, nz = vol.dims
    return {"dataset": vol.name, "dims": f"{nx}x{ny}x{nz}", "dtype": vol.dtype, "bytes": int(vol.nbytes),
            "load_avg": round(os.getloadavg()[0], 2)}


def cam_text(cam) -> str:
    e = ",".join(f"{x:.4g}" for x in cam.eye)
    return f"{cam.projection} eye=({e}) {cam.width}x{cam.height}"


def _round(v):
    if isinstance(v, (float, np.floating)):
        v = float(v)
        return float(f"{v:.6g}")
    if isinstance(v, np.integer):
        return int(v)
    return v


def write(args, suite: str, rows: list[dict], fields=None, stem: str | None = None) -> pathlib.Path:
    """Write ``rows`` to ``<results>/<stem or suite>_<tag>.csv`` with the machine columns first."""
    fields = fields or machine_fields()
    out = results_dir(args.results, tag(args, fields))
    full = [{**fields, "suite": suite, **{k: _round(v) for k, v in r.items()}} for r in rows]
    path = out / f"{stem or suite}_{tag(args, fields)}.csv"
    if path.exists() and not getattr(args, "append", False):
        path.unlink()            # a suite's CSV holds one run: the latest
    write_csv(path, full)
    print(f"wrote {path}", flush=True)
    return path


class Sink:
    """A suite's CSV written as it goes (rows added per dataset), so a run stopped by its time
    limit keeps what it measured. Replaces the file unless ``--append``."""

    def __init__(self, args, suite: str, fields, stem: str | None = None):
        self.suite, self.fields = suite, fields
        self.path = results_dir(args.results, tag(args, fields)) / f"{stem or suite}_{tag(args, fields)}.csv"
        if self.path.exists() and not getattr(args, "append", False):
            self.path.unlink()
        self.keys = None

    def add(self, rows: list[dict]):
        full = [{**self.fields, "suite": self.suite, **{k: _round(v) for k, v in r.items()}} for r in rows]
        if not full:
            return
        if self.keys is None:
            self.keys = list(full[0])
        # One header for the whole file: later rows fill the same columns (missing ones empty).
        write_csv(self.path, [{k: r.get(k, "") for k in self.keys} for r in full])
        print(f"wrote {len(full)} rows to {self.path}", flush=True)


def run_per_dataset(args, suite: str, rows_for, plot) -> int:
    """A suite whose rows come one dataset at a time from ``rows_for(name, volume, tf)``:
    written as they come, then ``plot(rows, png, fields)`` unless ``--no-plot``."""
    from ..progress import bar
    fields = machine_fields()
    rows, sink = [], Sink(args, suite, fields)
    datasets = names(args.datasets)
    b = bar(total=len(datasets), unit="dataset", desc=suite)
    for name in datasets:
        if b is not None:
            b.set_postfix_str(name)
        vol = load(name, args.data)
        new = rows_for(name, vol, tf_for(vol))
        sink.add(new)
        rows += new
        del vol
        if b is not None:
            b.update(1)
    if b is not None:
        b.close()
    if not args.no_plot:
        plot(rows, png_path(args, suite, fields), fields)
    return 0


def png_path(args, suite: str, fields, stem: str | None = None) -> pathlib.Path:
    return results_dir(args.results, tag(args, fields)) / f"{stem or suite}_{tag(args, fields)}.png"

