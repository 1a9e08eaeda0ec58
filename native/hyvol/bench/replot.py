"""Draw a suite's PNG from its CSV (and fig1's .npz), for results written on a host without
matplotlib (the GPU machine): ``hyvol bench replot bench/results/h100-16c/fig3_h100-16c.csv ...``."""
from __future__ import annotations

import csv
import pathlib

import numpy as np


def add_arguments(p):
    p.add_argument("files", nargs="+", help="CSV files written by a suite (or fig1 .npz files)")


def _value(text):
    if text == "":
        return ""
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def read_rows(path) -> list[dict]:
    with open(path, newline="") as f:
        return [{k: _value(v) for k, v in r.items()} for r in csv.DictReader(f)]


def replot(path: pathlib.Path) -> pathlib.Path | None:
    from . import accuracy, auto, build, fig1, fig3, fig4, fig5, interactive, peers, render, stability, table1
    from ._common import machine_fields
    png = path.with_suffix(".png")
    if path.suffix == ".npz":
        z = np.load(path)
        maps = {k[len("count_"):]: z[k] for k in z.files if k.startswith("count_")}
        name, res = (str(x) for x in z["meta"])
        fields = {**machine_fields(), "card": path.stem.rsplit("_", 1)[-1], "date": "(see CSV)"}
        fig1._plot(z["image"].astype(np.float32), maps, png, fields, name, int(res))
        return png
    rows = read_rows(path)
    if not rows:
        return None
    fields = {k: rows[0][k] for k in ("date", "cpu", "cores", "card", "driver")}
    fields["date"] = str(fields["date"])
    suite = rows[0]["suite"]
    methods = list(dict.fromkeys(r["method"] for r in rows if r.get("method")))
    if suite == "table1":
        table1._plot(rows, png, fields)
    elif suite == "render":
        render._plot(rows, png, fields)
    elif suite == "fig3":
        fig3._plot(rows, png, fields, methods)
    elif suite == "fig5":
        fig5._plot(rows, png, fields, methods)
    elif suite == "fig4":
        fig4._plot(rows, png, fields)
    elif suite == "peers":
        peers._plot(rows, png, fields)
    elif suite == "build" and "case" in rows[0]:
        build._plot_times(rows, png)
    elif suite == "accuracy":
        accuracy._plot(rows, png, fields)
    elif suite == "stability":
        stability._plot(rows, png, fields, methods)
    elif suite == "interactive" and any(r["row"] == "event" for r in rows):
        png = png.with_name(png.name.replace("interactive_events_", "interactive_"))
        interactive._plot([r for r in rows if r["row"] == "event"], png, fields)
    elif suite == "auto" and "workload" in rows[0]:
        auto._plot(rows, png, fields)
    else:
        print(f"{path}: no plot for suite {suite!r}")
        return None
    return png


def run(args) -> int:
    for f in args.files:
        replot(pathlib.Path(f))
    return 0
