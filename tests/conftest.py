import os
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
DATA = ROOT.parent / "shared" / "data"


def pytest_configure(config):
    config.addinivalue_line("markers", "gpu: needs a CUDA device (skipped where there is none)")
    config.addinivalue_line("markers", "bpy: runs Blender as a module in a subprocess")


@pytest.fixture(scope="session")
def data_dir():
    if not DATA.is_dir():
        pytest.skip("../shared/data is not beside this checkout")
    return DATA


def openvdb_or_skip():
    """The OpenVDB module hyvol finds (bundled with bpy), or skip where there is none."""
    from hyvol import vdb
    from hyvol.errors import VolumeError
    try:
        return vdb.openvdb_module()
    except VolumeError as e:
        pytest.skip(str(e))


@pytest.fixture(scope="session")
def ov():
    return openvdb_or_skip()


def one_line(err):
    """The one ``hyvol: error:`` line a refused command printed (asserting it is one line)."""
    lines = [ln for ln in err.strip().splitlines() if not ln.startswith("Warp CUDA warning")]
    assert len(lines) == 1 and lines[0].startswith("hyvol: error:") and "Traceback" not in err, err
    return lines[0]


def run_cli(*args, timeout=600):
    """Run `python -m hyvol ARGS` in a subprocess: exit code, stdout, stderr."""
    p = subprocess.run([sys.executable, "-m", "hyvol", *map(str, args)], capture_output=True,
                       text=True, timeout=timeout, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    return p.returncode, p.stdout, p.stderr
