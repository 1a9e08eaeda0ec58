"""The viewport never renders on Blender's UI thread (see scripts/viewport_checks.py)."""
import pytest


@pytest.fixture(scope="module")
def vp(blender):
    return blender.run("viewport_checks.py", timeout=400)


def test_viewport_frames_render_on_the_worker_coarse_first_and_end_exact(vp):
    assert vp["settled"]
    assert vp["render_threads"] == ["hyvol-viewport"], "view_draw must not render on the UI thread"
    assert vp["factors"][:2] == [4, 1]            # a coarse pass, then the full picture
    assert vp["final_factor"] == 1 and vp["final_key_is_view"]
    assert vp["alpha"] > 0.2, "the view must show the volume"
    assert vp["final_vs_direct"] == 0.0           # the worker's picture is the exact one
    assert vp["redraws_asked"] > 0                # Blender is asked back while work remains


def test_a_tf_edit_re_renders_the_view(vp):
    assert vp["tf_edit_changed"] > 1e-3
    assert vp["tf_edit_vs_direct"] == 0.0


def test_only_changes_to_what_the_picture_shows_render_again(vp):
    assert vp["unrelated_frames"] == 0
    assert vp["moved_frames"] == 1


def test_a_newer_view_cancels_the_frame_in_flight(vp):
    assert vp["a_in_flight"]
    f = vp["cancel_frames"]
    assert f["cancelled"] == 1 and f["finished"] == 1 and f["started"] == 2
    assert vp["cancel_final_factor"] == 1 and vp["cancel_final_vs_b"] == 0.0


def test_an_error_on_the_worker_is_one_report_line(vp):
    assert vp["missing_raised"] is None
    msgs = [m for level, m in vp["missing_reports"]]
    assert msgs, "the missing file must be reported"
    assert any("viewport.raw" in m for m in msgs)
    assert all("\n" not in m and "Traceback" not in m for m in msgs)
