import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from conftest import run_cli


def test_info_on_a_real_raw_file(data_dir):
    path = data_dir / "bonsai_256x256x256_uint8.raw"
    rc, out, err = run_cli("info", path)
    assert rc == 0, err
    assert "256 x 256 x 256" in out and "uint8" in out and str(256 ** 3) in out
    raw = np.fromfile(path, np.uint8)
    assert f"[{raw.min()}, {raw.max()}]" in out
    # the printed occupancy is the default TF's per-voxel alpha > 0 fraction
    import hyvol
    vol = hyvol.load(str(path))
    frac = hyvol.tf.default_for(vol).nonempty_fraction(raw.reshape(256, 256, 256))
    assert f"{100 * frac:.4f} %" in out


def test_info_with_a_preset_and_a_tf_file(tmp_path, data_dir):
    import hyvol
    t = hyvol.tf.preset("angiography", value_range=(0, 255))
    t.save(tmp_path / "tf.json")
    path = data_dir / "aneurism_256x256x256_uint8.raw"
    rc1, out1, _ = run_cli("info", path, "--tf", tmp_path / "tf.json")
    rc2, out2, _ = run_cli("info", path, "--tf", "preset:angiography")
    line = lambda s: [l for l in s.splitlines() if l.startswith("non-empty")][0]
    assert rc1 == rc2 == 0 and line(out1) == line(out2)


def test_python_m_and_entry_point_agree():
    exe = shutil.which("hyvol", path=os.path.dirname(sys.executable))
    if exe is None:
        pytest.skip("hyvol entry point is not installed beside this interpreter")
    a = subprocess.run([exe, "info", "gen:box:32"], capture_output=True, text=True)
    rc, out, err = run_cli("info", "gen:box:32")
    strip = lambda s: [l for l in s.splitlines() if not l.startswith("timing")]
    assert a.returncode == rc == 0 and strip(a.stdout) == strip(out)


def test_unknown_preset_is_one_line_error():
    rc, out, err = run_cli("info", "gen:box:32", "--tf", "preset:nope")
    assert rc == 2 and "unknown TF preset" in err and len(err.strip().splitlines()) == 1
