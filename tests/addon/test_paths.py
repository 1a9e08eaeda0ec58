"""HyVol volumes keep their file paths the way Blender keeps its own Volume objects' paths."""
import pytest

RAW = "cloud_48x48x48_uint8.raw"


@pytest.fixture(scope="module")
def paths(blender, data_dir):   # the checks copy the shared volumes: none here, no run
    return blender.run("paths_checks.py", timeout=600)


def test_an_import_into_a_saved_file_is_relative_unless_asked_otherwise(paths):
    assert paths["import_relative"] == f"//data/{RAW}"
    assert paths["import_absolute"] == f"{paths['work']}/project/data/{RAW}"


def test_make_paths_absolute_and_relative_convert_it(paths):
    assert paths["made_absolute"] == f"{paths['work']}/project/data/{RAW}"
    assert paths["made_relative"] == f"//data/{RAW}"


def test_save_as_remaps_the_relative_path(paths):
    assert paths["save_as_remapped"] == f"//../data/{RAW}"


def test_a_moved_project_folder_renders_the_same(paths):
    assert paths["before_alpha"] > 0.2
    assert paths["moved_path"] == f"{paths['work']}/moved/data/{RAW}"
    assert paths["moved_diff"] == 0.0


def test_a_lost_absolute_path_is_one_error_and_find_missing_files_repairs_it(paths):
    err = paths["missing_error"]
    assert isinstance(err, str) and "not found" in err and RAW in err and "\n" not in err
    assert paths["found_path"] == f"{paths['work']}/moved_again/data/{RAW}"
    assert paths["found_diff"] == 0.0


def test_an_unsaved_file_is_absolute_until_its_first_save(paths):
    assert paths["unsaved_path"] == f"{paths['work']}/moved_again/data/{RAW}"
    assert paths["first_save_path"] == f"//data/{RAW}"


def test_a_volume_object_keeps_its_own_relative_path(blender, paths):
    if paths["openvdb_error"] is not None:
        pytest.skip(f"Blender {blender.line} reads no .vdb files")
    assert paths["from_volume"] == {"path": "//data/smoke.vdb", "same_datablock": True}
