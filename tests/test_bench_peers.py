"""``hyvol bench peers`` end to end against a stand-in for the peer program: a script with
nvdb_dvr's command line and output that renders what it was handed (the volume file, the TF,
the camera and the spacing hyvol wrote) with hyvol's own ``naive``. If the suite handed over
other bytes, another layout or another camera, its rows would not match hyvol's naive."""
import argparse
import csv
import os
import stat
import sys

import pytest

from hyvol.errors import HyvolError

STAND_IN = r'''#!{python}
import json, re, sys, numpy as np, hyvol
a = sys.argv[1:]
opt = {{a[i]: a[i + 1] for i in range(1, len(a) - 1, 2)}}
path = a[0]
if path.endswith(".npy"):
    data = np.load(path)
else:
    nx, ny, nz = map(int, re.search(r"_(\d+)x(\d+)x(\d+)_uint8\.raw$", path).groups())
    data = np.fromfile(path, np.uint8).reshape(nz, ny, nx)
if opt.get("--fail"):
    sys.exit("nvdb_dvr: cannot build the grid")
vol = hyvol.Volume(data, spacing=tuple(map(float, opt["--spacing"].split(","))))
tf, cam = hyvol.TransferFunction.load(opt["--tf"]), hyvol.Camera.load(opt["--camera"])
img, st, _ = hyvol.render(vol, tf, cam, method="naive", backend="cpu", step=float(opt["--step"]),
                          ert=float(opt["--ert"]), counters=True)
for k, m in enumerate(opt["--method"].split(",")):
    np.save(opt["--out"].replace("{{method}}", m), img)
    print(json.dumps(dict(renderer="nanovdb-" + m, device="cpu", ms_median=10.0 + k, ms_min=9.0 + k,
                          samples=st["samples"], nonempty=st["oracle"], host_build_ms=1.0, grid_bytes=1024,
                          leaves=1)))
'''


@pytest.fixture
def stand_in(tmp_path):
    p = tmp_path / "nvdb_dvr"
    p.write_text(STAND_IN.format(python=sys.executable))
    p.chmod(p.stat().st_mode | stat.S_IXUSR)
    return p


def _run(tmp_path, *argv):
    from hyvol.bench import peers
    p = argparse.ArgumentParser()
    peers.add_arguments(p)
    args = p.parse_args(["--results", str(tmp_path / "out"), "--work", str(tmp_path / "work"), "--backend", "cpu",
                         "--filters", "sw", "--res", "24", "--repeat", "1", "--no-plot", *map(str, argv)])
    assert peers.run(args) == 0
    with open(next((tmp_path / "out").rglob("peers_*.csv")), newline="") as f:
        return list(csv.DictReader(f))


def test_peer_rows_match_hyvol_naive_on_the_bytes_hyvol_handed_over(tmp_path, stand_in, data_dir):
    rows = _run(tmp_path, "--datasets", "bonsai,smoke", "--data", data_dir, "--nvdb", stand_in,
                "--nvdb-methods", "hdda,hdda-1acc")
    assert {r["scene"] for r in rows} == {"bonsai", "smoke"}
    for scene in ("bonsai", "smoke"):
        mine = {r["renderer"]: r for r in rows if r["scene"] == scene}
        assert set(mine) == {"nanovdb-hdda", "nanovdb-hdda-1acc", "hyvol-naive", "hyvol-hybrid-pc"}
        naive = mine["hyvol-naive"]
        for r in mine.values():
            assert float(r["max_abs_diff_vs_naive"]) <= 1e-5, r
            assert int(r["oracle"]) == int(naive["oracle"]) > 0
            assert int(r["samples"]) >= int(r["oracle"])
        # the best peer variant is the faster stand-in (10 ms); every row is timed against it
        assert float(mine["nanovdb-hdda"]["vs_best_peer"]) == 1.0
        assert float(mine["nanovdb-hdda-1acc"]["vs_best_peer"]) == pytest.approx(10.0 / 11.0, rel=1e-4)
        assert float(mine["hyvol-naive"]["vs_best_peer"]) == pytest.approx(10.0 / float(naive["ms_median"]), rel=1e-3)
    assert not list((tmp_path / "work").glob("*.npy")), "dumped volumes and peer images are left behind"


def test_a_failing_peer_costs_its_rows_only(tmp_path, stand_in):
    rows = _run(tmp_path, "--datasets", "nbody-32", "--nvdb", stand_in, "--nvdb-methods", "hdda",
                "--nvdb-device", "cpu", "--step", "1", "--ert", "0.99")
    assert {r["renderer"] for r in rows} == {"nanovdb-hdda", "hyvol-naive", "hyvol-hybrid-pc"}
    failing = tmp_path / "failing"
    failing.write_text(stand_in.read_text().replace('opt.get("--fail")', 'True'))
    failing.chmod(0o755)
    rows = _run(tmp_path, "--datasets", "nbody-32", "--nvdb", failing)
    assert {r["renderer"] for r in rows} == {"hyvol-naive", "hyvol-hybrid-pc"}


def test_without_the_peer_program_it_says_so(tmp_path):
    from hyvol.bench import peers
    p = argparse.ArgumentParser()
    peers.add_arguments(p)
    args = p.parse_args(["--nvdb", str(tmp_path / "missing"), "--results", str(tmp_path)])
    with pytest.raises(HyvolError, match="nvdb_dvr"):
        peers.run(args)


def test_vtk_rows_beside_hyvols_with_every_pictures_psnr(tmp_path, data_dir):
    pytest.importorskip("vtkmodules.vtkRenderingVolume")
    rows = _run(tmp_path, "--peers", "vtk", "--datasets", "bonsai", "--data", data_dir, "--res", "32",
                "--methods", "naive,hybrid-pc", "--reference-stride", "2")
    mine = {r["renderer"]: r for r in rows}
    assert set(mine) == {"vtk-fixedpoint", "hyvol-naive", "hyvol-hybrid-pc"}
    for r in mine.values():
        assert float(r["ms_median"]) > 0 and float(r["psnr_db"]) > 20, r
    # hyvol's methods are one picture, so one PSNR; VTK's is its own integral, further off
    assert mine["hyvol-naive"]["psnr_db"] == mine["hyvol-hybrid-pc"]["psnr_db"]
    assert float(mine["vtk-fixedpoint"]["max_abs_diff_vs_naive"]) > 1e-3
    assert float(mine["vtk-fixedpoint"]["vs_best_peer"]) == 1.0
