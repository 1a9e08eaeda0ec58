"""`hyvol render` shows a progress bar on a terminal, and none in a log."""
import fcntl
import os
import pty
import struct
import subprocess
import sys
import termios

import pytest

import hyvol
from conftest import run_cli

pytest.importorskip("tqdm")


def _camera(tmp_path, vol_spec="gen:nbody:96"):
    vol = hyvol.load(vol_spec)
    cam = tmp_path / "cam.json"
    hyvol.Camera.orbit(vol, width=96, height=96).save(cam)
    return cam


def test_a_render_on_a_terminal_draws_a_bar_through_its_stages(tmp_path):
    cam = _camera(tmp_path)
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 30, 100, 0, 0))   # a terminal's width
    p = subprocess.Popen([sys.executable, "-m", "hyvol", "render", "gen:nbody:96", "--camera", str(cam),
                          "--backend", "cpu", "--out", str(tmp_path / "a.npy")],
                         stdout=subprocess.PIPE, stderr=slave, text=True)
    os.close(slave)
    err = b""
    while True:
        try:
            chunk = os.read(master, 4096)
        except OSError:        # the child closed the terminal
            break
        if not chunk:
            break
        err += chunk
    out, _ = p.communicate(timeout=300)
    os.close(master)
    text = err.decode(errors="replace")
    assert p.returncode == 0, text
    assert "reading" in text and "rendering" in text and "%|" in text, text
    assert "rendered" in out


def test_a_render_into_a_log_has_no_bar(tmp_path):
    cam = _camera(tmp_path)
    rc, out, err = run_cli("render", "gen:nbody:96", "--camera", cam, "--backend", "cpu", "--out", tmp_path / "b.npy")
    assert rc == 0 and "rendered" in out
    assert "%|" not in err
