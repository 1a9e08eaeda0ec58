"""How long a thread that loads Warp keeps the main thread from the interpreter lock: the main
thread wakes every millisecond and records its longest wait while a second thread loads Warp,
either as Warp loads itself (``plain``: ``import warp; warp.init()``) or as hyvol loads it
(``hyvol``: ``warp_backend.warp()``, the viewport worker's path). Each run is a fresh process.

    python bench/probes/warp_load_lock.py [--runs 3] [--out FILE.csv]
"""
import argparse
import csv
import datetime
import os
import platform
import subprocess
import sys

CHILD = r"""
import sys, threading, time
mode = sys.argv[1]
def load():
    if mode == "plain":
        import warp
        warp.config.quiet = True
        warp.init()
    else:
        from hyvol.rendering import warp_backend
        warp_backend.warp()
if mode == "hyvol":
    import hyvol.rendering.warp_backend   # hyvol itself loaded first in both modes' terms
else:
    import hyvol                           # noqa: F401
t = threading.Thread(target=load)
gaps, last = [], time.perf_counter()
t.start()
while t.is_alive():
    time.sleep(0.001)
    now = time.perf_counter()
    gaps.append(now - last)
    last = now
print("RESULT", max(gaps) * 1e3, sum(g > 0.03 for g in gaps))
"""

p = argparse.ArgumentParser()
p.add_argument("--runs", type=int, default=3)
p.add_argument("--out", default=None)
args = p.parse_args()
rows = []
for mode in ("plain", "hyvol"):
    for run in range(args.runs):
        r = subprocess.run([sys.executable, "-c", CHILD, mode], capture_output=True, text=True, timeout=300)
        line = next(x for x in r.stdout.splitlines() if x.startswith("RESULT"))
        longest, over = float(line.split()[1]), int(line.split()[2])
        rows.append(dict(date=datetime.date.today().isoformat(), python=platform.python_version(),
                         cores=os.cpu_count(), mode=mode, run=run, longest_wait_ms=round(longest, 1),
                         waits_over_30ms=over))
        print(f"{mode:5s} run {run}: longest wait {longest:6.1f} ms, {over} waits over 30 ms", flush=True)
if args.out:
    with open(args.out, "a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        if f.tell() == 0:
            w.writeheader()
        w.writerows(rows)
