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


def test_the_picture_passes_the_view_transform_once(vp):
    log = [e[0] for e in vp["colour_log"]]
    one = ["blend", "bind", "shader", "push", "scale", "sampler", "draw", "pop", "unbind", "blend"]
    assert log == one + one                          # each draw binds and unbinds once
    assert vp["colour_log"][0] == ["blend", "ALPHA_PREMULT"] and vp["colour_log"][1] == ["bind", "True"]
    assert vp["colour_log"][2] == ["shader", "IMAGE"] and vp["colour_log"][-1] == ["blend", "NONE"]
    assert vp["colour_uploads"] == 1                 # a picture goes up once, however often drawn
    size, fmt, kind = vp["colour_texture"]
    assert size == [64, 48] and fmt == "RGBA16F" and kind == "FLOAT"
    assert vp["colour_upload_equals_picture"]        # linear, premultiplied, no tone map of its own
    tex, pos = vp["colour_texcoords"]
    # the quad's bottom corners (y = 0) read the texture's last row: row 0 of the picture is on top
    assert [t[1] for t, p in zip(tex, pos) if p[1] == 0] == [1, 1]
