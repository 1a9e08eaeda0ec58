"""Cameras (DESIGN.md §4): JSON, pixel centres, row 0 on top, projections, shift, crop, bad input."""
import json
import math

import numpy as np
import pytest

from hyvol.camera import Camera
from hyvol.errors import CameraError

BASE = {"eye": [0, -10, 0], "center": [0, 0, 0], "up": [0, 0, 1], "width": 8, "height": 6,
        "projection": "perspective", "fovy_deg": 60}


def cam(**kw):
    return Camera.from_dict({**BASE, **kw})


def test_json_round_trip_keeps_every_key():
    c = cam(shift=[0.1, -0.2], crop=[1, 2, 5, 6])
    again = Camera.from_json(c.to_json())
    assert again.to_dict() == c.to_dict()
    o = Camera.from_dict({**BASE, "projection": "orthographic", "ortho_height": 3.0})
    assert Camera.from_json(o.to_json()).ortho_height == 3.0
    assert "fovy_deg" not in o.to_dict()


def test_perspective_rays_go_through_pixel_centres_row_zero_on_top():
    c = cam()
    o, d = c.rays()
    assert o.shape == d.shape == (6, 8, 3)
    assert np.allclose(np.linalg.norm(d, axis=-1), 1.0)
    assert np.allclose(o, [0, -10, 0])
    # row 0 looks up (+z), column 0 looks left (-x) for a camera looking along +y with z up
    assert d[0, 0, 2] > 0 > d[-1, 0, 2]
    assert d[0, 0, 0] < 0 < d[0, -1, 0]
    # the top edge of the image is at fovy/2: the centre of row 0 is half a pixel below it
    half = math.radians(30)
    want = math.atan(math.tan(half) * (1 - 1 / 6))
    col = d[0, 3:5].mean(axis=0)
    assert math.isclose(math.atan2(col[2], col[1]), want, rel_tol=1e-9)
    # symmetric about the axis: pixel (x, y) mirrors (W-1-x, H-1-y)
    assert np.allclose(d[:, :, [0, 2]], -d[::-1, ::-1][:, :, [0, 2]])


def test_orthographic_rays_are_parallel_and_start_on_the_eye_plane():
    c = Camera.from_dict({**BASE, "projection": "orthographic", "ortho_height": 3.0})
    o, d = c.rays()
    assert np.allclose(d, [0, 1, 0])
    assert np.allclose(o[..., 1], -10)
    # pixel centres span the window less half a pixel at each side
    assert math.isclose(o[0, 0, 2], 1.5 - 0.25) and math.isclose(o[-1, 0, 2], -1.5 + 0.25)
    assert math.isclose(o[0, 0, 0], -2.0 + 0.25) and math.isclose(o[0, -1, 0], 2.0 - 0.25)


def test_shift_moves_the_window_by_a_fraction_of_the_larger_side():
    o0, _ = Camera.from_dict({**BASE, "projection": "orthographic", "ortho_height": 3.0}).rays()
    o1, _ = Camera.from_dict({**BASE, "projection": "orthographic", "ortho_height": 3.0,
                              "shift": [0.25, -0.5]}).rays()
    side = 4.0  # width 8/6 * 3 = 4 is the larger side
    assert np.allclose(o1[..., 0] - o0[..., 0], 0.25 * side)
    assert np.allclose(o1[..., 2] - o0[..., 2], -0.5 * side)


def test_crop_renders_the_same_rays_as_the_full_image():
    full_o, full_d = cam().rays()
    o, d = cam(crop=[2, 1, 7, 4]).rays()
    assert d.shape == (3, 5, 3)
    assert np.array_equal(d, full_d[1:4, 2:7]) and np.array_equal(o, full_o[1:4, 2:7])
    assert cam(crop=[2, 1, 7, 4]).out_shape == (3, 5)


@pytest.mark.parametrize("change, words", [
    ({"center": [0, -10, 0]}, "coincide"),
    ({"up": [0, 0, 0]}, "zero"),
    ({"up": [0, 3, 0]}, "parallel"),
    ({"fovy_deg": 0}, "fovy_deg"),
    ({"fovy_deg": -5}, "fovy_deg"),
    ({"fovy_deg": 180}, "fovy_deg"),
    ({"width": 0}, "width"),
    ({"height": -3}, "height"),
    ({"width": 2.5}, "width"),
    ({"projection": "fisheye"}, "projection"),
    ({"projection": "orthographic", "ortho_height": 0}, "ortho_height"),
    ({"projection": "orthographic", "ortho_height": -1}, "ortho_height"),
    ({"projection": "orthographic"}, "ortho_height"),
    ({"eye": [0, "a", 0]}, "eye"),
    ({"eye": [0, float("nan"), 0]}, "eye"),
    ({"center": [1, 2]}, "center"),
    ({"crop": [0, 0, 9, 6]}, "crop"),
    ({"crop": [3, 0, 3, 6]}, "crop"),
    ({"crop": [0, 0, 1]}, "crop"),
    ({"shift": [0.1]}, "shift"),
])
def test_degenerate_cameras_raise_one_line_camera_errors(change, words):
    d = {**BASE, **change}
    if change.get("projection") == "orthographic" and "ortho_height" not in change:
        d.pop("fovy_deg")
    with pytest.raises(CameraError) as e:
        Camera.from_dict(d)
    msg = str(e.value)
    assert words in msg and "\n" not in msg


def test_malformed_json_and_missing_keys(tmp_path):
    with pytest.raises(CameraError, match="malformed"):
        Camera.from_json("{nope")
    with pytest.raises(CameraError, match="lacks 'up'"):
        Camera.from_dict({k: v for k, v in BASE.items() if k != "up"})
    with pytest.raises(CameraError, match="not found"):
        Camera.load(tmp_path / "none.json")
    p = tmp_path / "c.json"
    p.write_text(json.dumps(BASE))
    assert Camera.load(p).width == 8
