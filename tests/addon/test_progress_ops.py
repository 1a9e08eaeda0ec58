"""Operators and renders that take a while: progress, Esc, the scene as it was (scripts/progress_checks.py)."""
import pytest


@pytest.fixture(scope="module")
def pc(blender):
    return blender.run("progress_checks.py", timeout=400)


def test_build_index_on_the_worker_reports_to_the_end_and_stores_its_stats(pc):
    assert pc["build_out"] == ["FINISHED"] and pc["build_shown_last"] == 100 and pc["build_stats"]


def test_esc_during_a_build_cancels_and_keeps_nothing(pc):
    assert pc["cancel_out"] == ["CANCELLED"]
    assert pc["cancel_reports"] == [["INFO", "HyVol: cancelled; nothing changed"]]
    assert not pc["cancel_index_cached"] and pc["cancel_stats"] == ""


def test_esc_during_a_read_adds_nothing_and_leaves_the_file(pc):
    assert pc["import_cancel_out"] == ["CANCELLED"]
    assert pc["import_cancel_same_scene"] and pc["import_file_same"]


def test_a_read_on_the_worker_ends_with_its_object(pc):
    assert pc["import_out"] == ["FINISHED"] and pc["import_fraction"] == 1.0 and pc["import_shown_last"] == 100
    assert pc["import_added"] == ["big"]


def test_an_error_on_the_worker_is_one_error_report(pc):
    assert pc["error_out"] == ["CANCELLED"]
    [(level, msg)] = pc["error_reports"]
    assert level == "ERROR" and "gone_8x8x8_uint8.raw" in msg and "\n" not in msg


def test_operators_from_scripts_still_run_in_place(pc):
    assert pc["exec_build"] == ["FINISHED"] and pc["exec_generated"] == ["FINISHED"]


def test_a_render_stops_inside_a_cold_index_build(pc):
    assert pc["f12_cancelled"] and not pc["f12_index_cached"]


def test_a_frame_keeps_its_tf_while_another_thread_edits_it(pc):
    assert pc["tf_race_alpha"] > 0.2               # the shot shows the volume
    assert pc["tf_race_a_vs_b"] > 1e-3            # and the two TFs render it differently
    assert pc["tf_race_max_diff"] == 0.0
