"""Every benchmark suite end to end at tiny sizes (32^3-64^3): it runs, writes its CSV with the
machine columns in every row, and what it measures obeys the invariants the suite is for."""
import argparse
import csv
import importlib

import numpy as np
import pytest

from conftest import run_cli

MACHINE = ["date", "cpu", "cores", "card", "driver"]


def _run(suite, tmp_path, *argv):
    mod = importlib.import_module(f"hyvol.bench.{suite}")
    p = argparse.ArgumentParser()
    mod.add_arguments(p)
    args = p.parse_args([*map(str, argv), "--results", str(tmp_path)])
    assert mod.run(args) == 0
    return args


def _rows(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    assert rows, f"{path} is empty"
    assert list(rows[0])[:5] == MACHINE
    for r in rows:
        assert r["date"].endswith("Z") and int(r["cores"]) >= 1 and r["card"]
    return rows


def _csv(tmp_path, stem):
    found = sorted(tmp_path.glob(f"{stem}_*.csv"))
    assert found, f"no {stem}_*.csv in {sorted(p.name for p in tmp_path.iterdir())}"
    return _rows(found[0])


def test_table1(tmp_path, data_dir):
    _run("table1", tmp_path, "--datasets", "nbody-64,bonsai", "--data", data_dir)
    rows = _csv(tmp_path, "table1")
    assert {r["dataset"] for r in rows} == {"nbody-64", "bonsai"}
    for d in ("nbody-64", "bonsai"):
        sh = next(r for r in rows if r["dataset"] == d and r["tree"] == "kd-shallow")
        dp = next(r for r in rows if r["dataset"] == d and r["tree"] == "kd-deep")
        assert int(dp["height"]) >= int(sh["height"]) and int(dp["nodes"]) >= int(sh["nodes"])
        assert sh["occupancy"] == dp["occupancy"] and 0 < float(sh["occupancy"]) < 1
    assert list(tmp_path.glob("table1_*.png"))


def test_cells_cover_the_non_empty_volume_and_shrink_with_the_edge(tmp_path, data_dir):
    import hyvol
    _run("cells", tmp_path, "--datasets", "nbody-64,bonsai", "--data", data_dir)
    rows = _csv(tmp_path, "cells")
    for d in ("nbody-64", "bonsai"):
        rs = sorted((r for r in rows if r["dataset"] == d), key=lambda r: -int(r["cell"]))
        ratios = [float(r["cell_volume_over_nonempty"]) for r in rs]
        # Halving the edge nests the grids: occupied cells never cover less than the non-empty
        # voxel cells, and never more than the coarser grid did.
        assert all(x >= 1.0 for x in ratios) and all(a >= b for a, b in zip(ratios, ratios[1:])), ratios
    from hyvol import bench
    vol = bench.load_scene("bonsai", data_dir)
    index = hyvol.build(vol, bench.scene_tf(vol), "hybrid-pc")
    row16 = next(r for r in rows if r["dataset"] == "bonsai" and int(r["cell"]) == 16)
    assert int(row16["occupied_cells"]) == int(index.cell_occupied.sum())
    assert list(tmp_path.glob("cells_*.png"))


def test_fig4(tmp_path):
    _run("fig4", tmp_path, "--datasets", "nbody-32", "--repeat", "1")
    rows = _csv(tmp_path, "fig4")
    cases = {(r["method"], r["case"]) for r in rows}
    assert ("hybrid-pc", "update_tf") in cases and ("grid", "build") in cases
    grid_update = next(r for r in rows if r["method"] == "grid" and r["case"] == "update_tf")
    # A TF change re-derives only the range tree for the min-max grid.
    assert float(grid_update["classify_ms"]) == 0 and float(grid_update["sweep_ms"]) == 0


def test_fig3_and_replot(tmp_path):
    _run("fig3", tmp_path, "--datasets", "nbody-32", "--res", "32", "--repeat", "1", "--backend", "cpu")
    rows = _csv(tmp_path, "fig3")
    assert {r["method"] for r in rows} == {"naive", "grid", "kd-shallow", "kd-deep", "hybrid-mm", "hybrid-pc"}
    assert {r["tf_kind"] for r in rows} == {"default", "dense"}
    for r in rows:
        assert float(r["ms"]) > 0 and int(r["samples"]) > 0
        if r["method"] == "naive":
            assert float(r["speedup_vs_naive"]) == 1.0
    # With a sparse TF no skipping method takes more samples than naive, and the tight
    # trees take fewer (at 32^3 the 16^3 grid has 8 cells, all of them occupied).
    default = {r["method"]: int(r["samples"]) for r in rows if r["tf_kind"] == "default"}
    assert all(s <= default["naive"] for s in default.values())
    assert default["kd-deep"] < default["naive"] and default["kd-shallow"] < default["naive"]
    csv_path = next(tmp_path.glob("fig3_*.csv"))
    png = csv_path.with_suffix(".png")
    png.unlink()
    _run_replot(csv_path)
    assert png.is_file()


def _run_replot(path):
    from hyvol.bench import replot
    assert replot.replot(path) is not None


def test_fig5(tmp_path):
    _run("fig5", tmp_path, "--n", "32", "--res", "32", "--repeat", "1", "--grow", "0.1", "--many", "4",
         "--backend", "cpu", "--methods", "naive,hybrid-pc")
    rows = _csv(tmp_path, "fig5")
    assert {r["benchmark"] for r in rows} == {"clusters-grow", "clusters-many"}
    assert all(0 < float(r["occupancy"]) < 1 for r in rows)


def test_fig1_samples_never_below_the_oracle(tmp_path):
    _run("fig1", tmp_path, "--datasets", "nbody-48", "--res", "40", "--backend", "cpu")
    rows = _csv(tmp_path, "fig1")
    assert {r["method"] for r in rows} == {"naive", "kd-shallow", "kd-deep", "hybrid-pc"}
    for r in rows:
        assert int(r["oracle"]) > 0
        assert int(r["samples"]) >= int(r["oracle"]) and int(r["pixels_below_oracle"]) == 0
    assert list(tmp_path.glob("fig1_nbody-48_*.png"))


def test_accuracy(tmp_path, data_dir):
    _run("accuracy", tmp_path, "--datasets", "bonsai", "--data", data_dir, "--res", "32", "--steps", "0.5,2", "--repeat", "1",
         "--backend", "cpu", "--methods", "hybrid-pc")
    rows = _csv(tmp_path, "accuracy")
    by_step = {float(r["step"]): r for r in rows}
    # A finer lattice is closer to the step-0.125 reference.
    assert float(by_step[0.5]["psnr_db"]) > float(by_step[2.0]["psnr_db"]) > 20
    assert any(r["pareto"] == "1" for r in rows)


def test_stability_every_method_exact(tmp_path):
    _run("stability", tmp_path, "--n", "24", "--res", "24", "--repeat", "1", "--backend", "cpu",
         "--methods", "naive,kd-shallow,hybrid-pc")
    rows = _csv(tmp_path, "stability")
    cases = {r["case"] for r in rows}
    assert {"camera-inside", "camera-grazing", "slab-1xNxN", "narrow-spike-tf", "nan-policy"} <= cases
    nan = next(r for r in rows if r["case"] == "nan-policy")
    assert nan["exact"] == "1" and "NaN" in nan["note"]
    bad = [(r["case"], r["method"]) for r in rows if r["exact"] != "1"]
    assert bad == []


def test_interactive(tmp_path):
    _run("interactive", tmp_path, "--datasets", "nbody-32", "--res", "32", "--edits", "2", "--moves", "2",
         "--backend", "cpu")
    path = next(p for p in tmp_path.glob("interactive_*.csv") if "events" not in p.name)
    summary = next(r for r in _rows(path) if r["row"] == "summary")
    assert float(summary["tf-change_ms_median"]) > 0 and float(summary["camera-move_ms_median"]) > 0
    events = _csv(tmp_path, "interactive_events")
    assert [r["event"] for r in events] == ["tf-change"] * 2 + ["camera-move"] * 2


def test_auto_suite(tmp_path):
    _run("auto", tmp_path, "--datasets", "nbody-32", "--tfs", "default", "--res", "32", "--repeat", "1",
         "--edits", "1", "--backend", "cpu", "--fit")
    rows = _csv(tmp_path, "auto")
    assert [r["workload"] for r in rows] == ["static", "edited"]
    for r in rows:
        best = min(float(r[f"{m}_ms"]) for m in ("naive", "grid", "kd-shallow", "kd-deep", "hybrid-mm", "hybrid-pc"))
        assert float(r["best_ms"]) == pytest.approx(best)
        assert float(r["auto_over_best"]) >= 1.0
    assert list(tmp_path.glob("auto_fit_*.json"))


@pytest.mark.bpy
def test_cycles(tmp_path, data_dir):
    pytest.importorskip("bpy")
    _run("cycles", tmp_path, "--datasets", "bonsai", "--data", data_dir, "--res", "32", "--samples", "2", "--repeat", "1",
         "--methods", "hybrid-pc", "--stride", "2")
    rows = _csv(tmp_path, "cycles")
    cyc = next(r for r in rows if r["renderer"] == "cycles")
    hv = next(r for r in rows if r["renderer"] == "hyvol")
    assert float(cyc["frame_ms"]) > 0 and int(cyc["samples_per_pixel"]) == 2
    # Both see the same volume through the same camera: Cycles is noisy, hyvol close.
    assert 15 < float(cyc["psnr_db"]) < float(hv["psnr_db"]) and float(cyc["noise_std"]) > 0
    assert float(hv["psnr_db"]) > 40


def test_sets_list_every_step():
    for suite in ("cpu", "gpu"):
        rc, out, err = run_cli("bench", suite, "--dry-run")
        assert rc == 0, err
        lines = [ln for ln in out.splitlines() if ln.startswith("hyvol bench ")]
        assert any(" fig3 " in ln for ln in lines) and any(" table1" in ln for ln in lines)


def test_unknown_dataset_is_one_line_error(tmp_path):
    rc, out, err = run_cli("bench", "table1", "--datasets", "nosuch", "--results", tmp_path)
    assert rc == 2 and "nosuch" in err and "Traceback" not in err
