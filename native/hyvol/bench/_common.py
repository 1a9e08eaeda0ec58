"""What every benchmark row records about where and when it ran."""
from __future__ import annotations

import csv
import datetime as _dt
import os
import pathlib
import platform
import subprocess


def results_dir(path=None, machine: str | None = None) -> pathlib.Path:
    """Where a suite writes: ``path`` as given, else HYVOL_RESULTS, else the checkout's
    bench/results/<machine>/ (one folder per machine kind, e.g. cpu-2c or h100-16c)."""
    if path:
        d = pathlib.Path(path)
    elif os.environ.get("HYVOL_RESULTS"):
        d = pathlib.Path(os.environ["HYVOL_RESULTS"])
    else:
        d = pathlib.Path.cwd() / "bench" / "results"
        if machine:
            d = d / machine
    d.mkdir(parents=True, exist_ok=True)
    return d


def _gpu() -> tuple[str, str]:
    try:
        out = subprocess.run(["nvidia-smi", "--query-gpu=name,driver_version", "--format=csv,noheader"],
                             capture_output=True, text=True, timeout=20).stdout.strip().splitlines()
        if out:
            name, driver = (s.strip() for s in out[0].split(",", 1))
            return name, driver
    except (OSError, subprocess.SubprocessError):
        pass
    return "none", ""


def _cpu() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_fields() -> dict:
    """Date, host CPU and cores, GPU card and driver: the columns every CSV row starts with."""
    card, driver = _gpu()
    return {
        "date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "cpu": _cpu(),
        "cores": os.cpu_count(),
        "card": card,
        "driver": driver,
    }


def write_csv(path, rows: list[dict]) -> pathlib.Path:
    """Write rows (dicts sharing keys) as CSV; appends when the file exists with the same header."""
    path = pathlib.Path(path)
    if not rows:
        return path
    keys = list(rows[0].keys())
    for r in rows[1:]:
        keys += [k for k in r if k not in keys]
    append = path.exists() and path.read_text().split("\n", 1)[0] == ",".join(keys)
    with open(path, "a" if append else "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        if not append:
            w.writeheader()
        w.writerows(rows)
    return path
