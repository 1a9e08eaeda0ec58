"""The CPU kernels ship compiled in the package: a fresh process with no writable HOME renders
without compiling; a shipped object that does not load falls back to compiling, with one
warning, and renders the same picture."""
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

import hyvol
from hyvol.rendering import warp_backend

SCRIPT = """
import pathlib, sys, numpy as np, hyvol
from hyvol.rendering import warp_backend as wb
if len(sys.argv) > 2:                      # stand-in shipped folder, and a cache of our own
    wb.SHIPPED = pathlib.Path(sys.argv[2])
    wb.set_kernel_cache_dir(sys.argv[3])
vol = hyvol.generate.nbody(32, seed=3)
tf = hyvol.tf.preset("sparse-simulation", value_range=(0.0, 0.1 * vol.value_range[1]))
img, _, _ = hyvol.render(vol, tf, hyvol.Camera.orbit(vol, width=24, height=20), method="hybrid-pc", backend="cpu")
np.save(sys.argv[1], img)
print("ORIGIN", wb.kernel_origin, wb.warp().config.kernel_cache_dir)
"""


def run(tmp_path, *args, home="/proc/1/nonexistent"):
    env = {k: v for k, v in os.environ.items() if not k.startswith(("WARP_", "XDG_CACHE"))}
    env.update(HOME=home, PYTHONWARNINGS="ignore")
    p = subprocess.run([sys.executable, "-c", SCRIPT, str(tmp_path / "img.npy"), *map(str, args)],
                       capture_output=True, text=True, timeout=600, env=env)
    assert p.returncode == 0, p.stderr[-3000:]
    origin = [line.split()[1:] for line in p.stdout.splitlines() if line.startswith("ORIGIN")][0]
    return origin, np.load(tmp_path / "img.npy"), p.stderr


@pytest.fixture(scope="module")
def shipped_dir():
    pytest.importorskip("warp")
    d = warp_backend.SHIPPED
    if not d.is_dir():
        pytest.skip("this build of hyvol shipped no CPU kernels (Warp was not importable when it was built)")
    return d


def test_the_package_ships_the_kernels_of_its_warp(shipped_dir):
    import warp
    assert sorted(p.suffix for p in (shipped_dir / warp.__version__).iterdir()) == [".meta", ".o"]


def test_a_fresh_process_without_a_writable_home_renders_without_compiling(shipped_dir, tmp_path):
    (origin, cache), img, err = run(tmp_path)
    assert origin == "shipped" and img[..., 3].max() > 0.2
    # Warp's cache had to move off the unwritable HOME; nothing was compiled into it.
    assert not cache.startswith("/proc") and not list(pathlib.Path(cache).rglob("*.o"))
    assert "hyvol: warning" not in err


def test_shipped_kernels_that_do_not_load_fall_back_to_compiling_with_one_warning(shipped_dir, tmp_path):
    import warp
    (_, cache), want, _ = run(tmp_path, home=str(tmp_path))
    broken = tmp_path / "shipped"
    (broken / warp.__version__).mkdir(parents=True)
    for f in (shipped_dir / warp.__version__).iterdir():     # the right names, damaged contents
        (broken / warp.__version__ / f.name).write_bytes(b"\0" * 64)
    (origin, cache), img, err = run(tmp_path, broken, tmp_path / "cache")
    assert origin == "compiled"
    warnings = [line for line in err.splitlines() if "hyvol: warning" in line]
    assert len(warnings) == 1 and "compiling them once" in warnings[0], err[-2000:]
    assert list((tmp_path / "cache").rglob("*.o"))      # compiled into the cache given
    assert np.array_equal(img, want)


def test_warps_start_up_keeps_its_native_lines_but_the_cpu_only_notice(capfd):
    # Warp's native library prints the notice on every machine without a CUDA driver, past
    # config.quiet; what else it writes at start-up is passed on.
    with warp_backend._without_cpu_only_notice():
        os.write(2, b"Warp CUDA warning: Could not find or load the NVIDIA CUDA driver. Proceeding in CPU-only mode.\n")
        os.write(2, b"Warp Warning: Version mismatch detected in Warp native library.\n")
    err = capfd.readouterr().err
    assert "CPU-only" not in err and "Version mismatch detected" in err


def test_a_cpu_render_prints_no_line_of_warps_own(tmp_path):
    cam = tmp_path / "cam.json"
    cam.write_text(hyvol.Camera.orbit(hyvol.generate.nbody(16), width=6, height=5).to_json())
    p = subprocess.run([sys.executable, "-m", "hyvol", "render", "gen:nbody:16", "--camera", str(cam),
                        "--backend", "cpu", "--out", str(tmp_path / "x.npy")], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, p.stderr
    assert "Warp" not in p.stderr, p.stderr
