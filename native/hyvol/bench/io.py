"""Volume I/O: load times of the shared volumes, generation time and peak memory of nbody.

Raw files are memory-mapped, so their "load" is only the mapping; the first full touch
(computing the value range) is where the bytes are read, and both are timed, cold-ish
(the file's pages dropped from the page cache first, where the OS allows it) and warm.
Each generated size runs in its own subprocess so its peak RSS is its own.
"""
from __future__ import annotations

import json
import os
import pathlib
import re
import statistics
import subprocess
import sys
import time

from ._common import machine_fields, results_dir, write_csv

RAW_FILES = ("bonsai_256x256x256_uint8.raw", "aneurism_256x256x256_uint8.raw")
VDB_FILE = "smoke.vdb"


def add_arguments(p):
    p.add_argument("--sizes", default="256,512,1024",
                   help="nbody sizes to generate, comma-separated (2048 needs ~9 GiB of RAM)")
    p.add_argument("--kinds", default="nbody", help="generated kinds to time, comma-separated")
    p.add_argument("--data", default=None,
                   help="folder with the shared volumes (default: HYVOL_DATA or ../shared/data)")
    p.add_argument("--repeat", type=int, default=5, help="warm repetitions per load case")
    p.add_argument("--tag", default=None, help="host kind in the file names (default: from the machine)")
    p.add_argument("--results", default=None, help="results folder (default: bench/results)")
    p.add_argument("--no-plot", action="store_true", help="skip the PNG")


def _tag(fields) -> str:
    if fields["card"] != "none":
        card = fields["card"].lower().replace("nvidia", "")
        m = re.search(r"[a-z]\d{2,4}", card)
        kind = m.group(0) if m else re.sub(r"[^a-z0-9]+", "-", card).strip("-")
    else:
        kind = "cpu"
    return f"{kind}-{fields['cores']}c"


def _data_dir(arg):
    for d in (arg, os.environ.get("HYVOL_DATA"), "../shared/data"):
        if d and pathlib.Path(d).is_dir():
            return pathlib.Path(d)
    return None


def _drop_cache(path) -> bool:
    """Ask the OS to forget the file's cached pages (no root needed; may be ignored)."""
    try:
        fd = os.open(path, os.O_RDONLY)
        try:
            os.posix_fadvise(fd, 0, 0, os.POSIX_FADV_DONTNEED)
        finally:
            os.close(fd)
        return True
    except (AttributeError, OSError):
        return False


def _ms(t0):
    return (time.perf_counter() - t0) * 1e3


def _load_cases(data, repeat):
    from .. import io
    rows = []
    for name in RAW_FILES:
        path = data / name
        if not path.is_file():
            continue
        dropped = _drop_cache(path)
        t0 = time.perf_counter()
        vol = io.load(path)
        load_ms = _ms(t0)
        t0 = time.perf_counter()
        vol.value_range
        touch_ms = _ms(t0)
        rows.append(dict(case="raw", dataset=name, phase="load-cold", ms=load_ms, bytes=vol.nbytes,
                         note="page cache dropped" if dropped else "cache drop refused"))
        rows.append(dict(case="raw", dataset=name, phase="touch-cold", ms=touch_ms, bytes=vol.nbytes,
                         note="value_range: first full read"))
        loads, touches = [], []
        for _ in range(repeat):
            t0 = time.perf_counter()
            vol = io.load(path)
            loads.append(_ms(t0))
            t0 = time.perf_counter()
            vol.value_range
            touches.append(_ms(t0))
        rows.append(dict(case="raw", dataset=name, phase="load-warm", ms=statistics.median(loads),
                         ms_min=min(loads), bytes=vol.nbytes, note=f"median of {repeat}"))
        rows.append(dict(case="raw", dataset=name, phase="touch-warm", ms=statistics.median(touches),
                         ms_min=min(touches), bytes=vol.nbytes, note=f"median of {repeat}"))
    vdb_path = data / VDB_FILE
    if vdb_path.is_file():
        rows += _vdb_cases(vdb_path, repeat)
    return rows


_VDB_COLD = """
import json, sys, time
t0 = time.perf_counter()
from hyvol import io, vdb
vdb.openvdb_module()
t1 = time.perf_counter()
vol = io.load(sys.argv[1])
t2 = time.perf_counter()
print(json.dumps({"import_ms": (t1 - t0) * 1e3, "load_ms": (t2 - t1) * 1e3, "bytes": vol.nbytes}))
"""


def _vdb_cases(path, repeat):
    from .. import io
    from ..errors import VolumeError
    dropped = _drop_cache(path)
    p = subprocess.run([sys.executable, "-c", _VDB_COLD, str(path)], capture_output=True, text=True)
    if p.returncode != 0:
        return [dict(case="vdb", dataset=path.name, phase="load-cold", ms="", note=p.stderr.strip()[-200:])]
    cold = json.loads(p.stdout.strip().splitlines()[-1])
    rows = [dict(case="vdb", dataset=path.name, phase="openvdb-import", ms=cold["import_ms"],
                 note="first use: bpy + bundled openvdb"),
            dict(case="vdb", dataset=path.name, phase="load-cold", ms=cold["load_ms"], bytes=cold["bytes"],
                 note="page cache dropped" if dropped else "cache drop refused")]
    loads = []
    try:
        for _ in range(repeat):
            t0 = time.perf_counter()
            vol = io.load(path)
            loads.append(_ms(t0))
    except VolumeError as e:
        return rows + [dict(case="vdb", dataset=path.name, phase="load-warm", ms="", note=str(e))]
    rows.append(dict(case="vdb", dataset=path.name, phase="load-warm", ms=statistics.median(loads),
                     ms_min=min(loads), bytes=vol.nbytes, note=f"median of {repeat}"))
    return rows


_GEN_ONE = """
import json, sys, time
from hyvol import generate, tf
from hyvol.index import native_threads

def hwm():
    # VmHWM is this process image's own peak (ru_maxrss would include the parent's, from before exec).
    for line in open("/proc/self/status"):
        if line.startswith(("VmHWM:", "VmRSS:")):
            yield int(line.split()[1]) * 1024

kind, n = sys.argv[1], int(sys.argv[2])
base = max(hwm())
t0 = time.perf_counter()
vol = generate.by_name(kind, n)
ms = (time.perf_counter() - t0) * 1e3
peak = max(hwm())
t0 = time.perf_counter()
occ = tf.default_for(vol).nonempty_fraction(vol.data)
print(json.dumps({"ms": ms, "peak": peak, "base": base, "bytes": vol.nbytes, "occupancy": occ,
                  "classify_ms": (time.perf_counter() - t0) * 1e3, "threads": native_threads()}))
"""


def _gen_cases(kinds, sizes):
    rows = []
    for kind in kinds:
        for n in sizes:
            p = subprocess.run([sys.executable, "-c", _GEN_ONE, kind, str(n)], capture_output=True, text=True)
            if p.returncode != 0:
                rows.append(dict(case="generate", dataset=kind, n=n, phase="generate", ms="",
                                 note=(p.stderr.strip().splitlines() or ["failed"])[-1][:200]))
                continue
            r = json.loads(p.stdout.strip().splitlines()[-1])
            rows.append(dict(case="generate", dataset=kind, n=n, phase="generate", ms=r["ms"], bytes=r["bytes"],
                             peak_rss_mb=r["peak"] / 2 ** 20, base_rss_mb=r["base"] / 2 ** 20,
                             rss_over_bytes=r["peak"] / r["bytes"], occupancy=r["occupancy"],
                             threads=r["threads"], note=f"occupancy under default TF took {r['classify_ms']:.0f} ms"))
            print(f"  {kind} {n}^3: {r['ms'] / 1e3:.2f} s, peak RSS {r['peak'] / 2 ** 30:.2f} GiB "
                  f"({r['peak'] / r['bytes']:.2f}x its bytes), {100 * r['occupancy']:.4f} % non-empty", flush=True)
    return rows


def _plot(rows, path):
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8))
    loads = [r for r in rows if r["case"] in ("raw", "vdb") and r.get("ms") not in ("", None)]
    if loads:
        labels = [f"{r['dataset'].split('_')[0]}\n{r['phase']}" for r in loads]
        a.barh(range(len(loads)), [r["ms"] for r in loads], color=["C0" if r["case"] == "raw" else "C1" for r in loads])
        a.set_yticks(range(len(loads)), labels, fontsize=6)
        a.set_xscale("log")
        a.set_xlabel("ms (log)")
        a.set_title("loading (raw: mmap + first touch)", fontsize=9)
    gens = [r for r in rows if r["case"] == "generate" and r.get("ms") not in ("", None)]
    if gens:
        for kind in sorted({r["dataset"] for r in gens}):
            g = [r for r in gens if r["dataset"] == kind]
            b.plot([r["n"] for r in g], [r["ms"] / 1e3 for r in g], "o-", label=f"{kind}: seconds")
            b.plot([r["n"] for r in g], [r["rss_over_bytes"] for r in g], "s--", label=f"{kind}: peak RSS / bytes")
        b.set_xscale("log", base=2)
        b.set_yscale("log")
        b.set_xlabel("n (volume n^3)")
        b.legend(fontsize=7)
        b.set_title(f"generation, {gens[0]['threads']} threads", fontsize=9)
    r0 = rows[0]
    fig.suptitle(f"hyvol bench io — {r0['cpu']} ({r0['cores']} cores), {r0['date'][:10]}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _round(col, v):
    if not isinstance(v, float):
        return v
    return float(f"{v:.6g}") if col == "occupancy" else round(v, 3)


def run(args) -> int:
    from ..errors import HyvolError
    try:
        sizes = [int(s) for s in args.sizes.split(",") if s.strip()]
    except ValueError:
        raise HyvolError(f"--sizes must be integers like 256,512, got {args.sizes!r}") from None
    kinds = [k.strip() for k in args.kinds.split(",") if k.strip()]
    fields = machine_fields()
    tag = args.tag or _tag(fields)
    out = results_dir(args.results, tag)
    rows = []
    data = _data_dir(args.data)
    if data is None:
        print("no shared data folder: load cases skipped (pass --data)", flush=True)
    else:
        print(f"loading from {data}", flush=True)
        rows += _load_cases(data, args.repeat)
        for r in rows:
            print(f"  {r['dataset']:34s} {r['phase']:15s} {r['ms'] if r['ms'] == '' else round(r['ms'], 2)} ms",
                  flush=True)
    print(f"generating {', '.join(kinds)} at {', '.join(map(str, sizes))}", flush=True)
    rows += _gen_cases(kinds, sizes)
    cols = ["suite", "case", "dataset", "n", "phase", "ms", "ms_min", "bytes", "peak_rss_mb", "base_rss_mb",
            "rss_over_bytes", "occupancy", "threads", "note"]
    full = [{**fields, **{c: _round(c, r.get(c, "")) for c in cols}, "suite": "io"} for r in rows]
    csv_path = write_csv(out / f"io_{tag}.csv", full)
    print(f"wrote {csv_path}")
    if not args.no_plot:
        png = _plot(full, out / f"io_{tag}.png")
        if png:
            print(f"wrote {png}")
    return 0
