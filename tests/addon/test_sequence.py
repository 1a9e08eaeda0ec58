"""VDB sequences in Blender (scripts/sequence_checks.py): one file per frame, in step with
Blender's own Volume objects, every frame of an animation written, the next one read ahead."""
import pytest


@pytest.fixture(scope="module")
def seq(blender, data_dir):   # the checks read smoke.vdb: none here, no run
    res = blender.run("sequence_checks.py", timeout=900)
    if res["openvdb_error"] is not None:
        assert "\n" not in res["openvdb_error"]
        pytest.skip(f"Blender {blender.line} reads no .vdb files: {res['openvdb_error']}")
    return res


def test_a_numbered_import_plays_as_blender_imports_a_sequence(seq):
    # As bpy.ops.object.volume_import does for four selected files: frame 1 shows the first.
    assert seq["datablock"] == [True, 1, 0, 4]
    assert seq["blender_datablock"] == [True, 1, 0, 4]


def test_every_frame_of_an_animation_render_is_its_own_file_where_that_file_puts_it(seq):
    # the same TF shown in a second ramp differs by float rounding, so the images by as little
    assert max(seq["ramp_deviation"]) < 1e-6
    assert max(seq["frame_vs_single"]) < 1e-5
    assert min(seq["frame_alpha"]) > 0.02 and seq["frames_differ"] > 0.05


def test_a_frame_past_a_clipped_sequence_shows_nothing(seq):
    assert seq["after_end_alpha"] == 0.0


def test_the_file_of_each_frame_is_the_one_blender_shows_in_every_mode(seq):
    assert seq["modes_disagree"] == [] and seq["modes_agree"] == 4 * 3 * 17


def test_the_next_frame_is_read_and_indexed_while_this_one_renders(seq):
    assert seq["ahead_pending"] and seq["ahead_taken"] and seq["ahead_index"]


def test_a_missing_file_of_a_sequence_shows_nothing_and_the_render_goes_on(seq):
    assert seq["missing_frame"] == [None, 0.0]


def test_the_preferences_memory_budget_refuses_a_vdb_before_reading_it(seq):
    err, added = seq["budget_refusal"]
    assert added == 0 and "\n" not in err and "1 MiB" not in err and "budget of 0.000977 GiB" in err
    # past the budget as a dense box (0.0103 GiB), smoke is read as its bricks, and those too are past it
    assert "3074 bricks of 8^3 voxels: they need 0.00586 GiB" in err and seq["budget_after"] is None


def test_the_importer_plays_several_selected_files_as_a_sequence(seq):
    assert seq["importer_sequence"] == [True, 1, 1, 2]      # the two selected, s_0002 and s_0003
    assert seq["importer_single"] is False


def test_a_rotated_vdb_is_placed_as_openvdb_places_it(seq):
    assert seq["rotated_corner_error"] < 1e-6
