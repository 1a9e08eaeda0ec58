"""The scene camera in volume space projects every point where Blender's camera does."""
import pytest


@pytest.fixture(scope="module")
def cam(blender):
    return blender.run("camera_checks.py", timeout=300)


def test_scene_camera_matches_blender_projection(cam):
    # perspective/orthographic x sensor fit x aspect x resolution % x lens shift x volume placement
    # (identity, uniform scale, non-uniform scale, mirror)
    assert len(cam["errors"]) == 96
    # Blender projects in float32 (mathutils): 1e-5 of the frame is under a thousandth of a pixel.
    bad = {k: e for k, e in cam["errors"].items() if not e < 1e-5}
    assert not bad, bad


def test_viewport_matrices_give_the_same_camera(cam):
    # The view and projection matrices are float32 as well.
    assert len(cam["view_errors"]) == 96
    bad = {k: e for k, e in cam["view_errors"].items() if not e < 1e-5}
    assert not bad, bad


def test_resolution_percentage_and_border(cam):
    assert cam["size"] == [20, 15]
    # border x 0.25..0.75 of 20 -> 5..15; y 0.3..0.8 of 15 from the bottom -> rows 4..12,
    # i.e. rows 15-12=3 .. 15-4=11 counted from the top.
    assert cam["crop"] == [5, 3, 15, 11]
    assert cam["full_border_crop"] is None


def test_unusable_cameras_and_matrices_are_named(cam):
    assert "sheared" in cam["sheared"] and "\n" not in cam["sheared"]
    assert "degenerate" in cam["degenerate"]
    assert "no camera" in cam["no_camera"]
    assert "pixel aspect" in cam["pixel_aspect"]
