import json

import numpy as np

from conftest import run_cli


def test_background_composites_the_premultiplied_frame(tmp_path):
    cam = {"eye": [80, 60, 70], "center": [16, 16, 16], "up": [0, 0, 1], "width": 24, "height": 20,
           "projection": "perspective", "fovy_deg": 30}
    (tmp_path / "cam.json").write_text(json.dumps(cam))
    common = ["render", "gen:sphere-shell:32", "--camera", tmp_path / "cam.json", "--backend", "cpu"]
    rc1, _, e1 = run_cli(*common, "--out", tmp_path / "a.npy")
    rc2, _, e2 = run_cli(*common, "--out", tmp_path / "b.npy", "--background", "0.2,0.4,0.6")
    assert rc1 == 0 and rc2 == 0, e1 + e2
    a, b = np.load(tmp_path / "a.npy"), np.load(tmp_path / "b.npy")
    assert 0 < a[..., 3].max() and a[..., 3].min() < 0.5     # some of the frame is see-through
    want = a[..., :3] + (1 - a[..., 3:4]) * np.array([0.2, 0.4, 0.6], np.float32)
    assert np.abs(b[..., :3] - want).max() < 1e-6 and np.all(b[..., 3] == 1)


def test_bad_background_is_one_line_error(tmp_path):
    rc, _, err = run_cli("render", "gen:box:16", "--camera", tmp_path / "none.json", "--out", tmp_path / "x.npy",
                         "--background", "1,2")
    assert rc == 2 and "--background" in err and len(err.strip().splitlines()) == 1
