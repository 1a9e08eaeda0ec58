"""bpy.ops.hyvol.* on bonsai, smoke.vdb and generated volumes, and on bad input."""
import numpy as np
import pytest


@pytest.fixture(scope="module")
def ops(blender, data_dir):
    return blender.run("ops_checks.py", timeout=600)


def test_import_raw_takes_dims_and_type_from_the_name(ops):
    b = ops["bonsai"]
    assert b["dims"] == [256, 256, 256] and b["dtype"] == "uint8" and b["kind"] == "RAW"
    assert b["edges"] == 12 and b["faces"] == 0        # the volume box, wire only
    assert b["box"] == [256.0, 256.0, 256.0]           # corner 7 = the far corner in volume space
    assert b["tf_range"] == [0.0, 255.0] and b["ramp"] >= 2


def test_import_raw_explicit_fields_beat_the_name(ops):
    r = ops["raw_explicit"]
    assert r["dims"] == [128, 256, 256] and r["dtype"] == "uint16"
    assert r["extent"] == [128.0, 256.0, 512.0]


def test_import_vdb_and_from_volume_object(blender, ops):
    if ops["openvdb_error"] is not None:
        # The bpy 4.2 wheel has no OpenVDB module: the import says so in one line, not "pip install".
        assert blender.version < (4, 4), ops["openvdb_error"]
        bad = ops["bad"]["vdb_without_openvdb"]
        assert "has no OpenVDB Python module" in bad["error"] and "pip" not in bad["error"] and bad["unchanged"]
        pytest.skip(f"Blender {blender.line} reads no .vdb files")
    s = ops["smoke"]
    assert s["grid"] == "density"
    assert s["dims"] == [111, 222, 112]               # active bbox (1,2,1)-(111,223,112)
    # placed where this Blender draws the file's voxels: [i - 0.5, i + 0.5] (5.x), [i, i + 1] (4.x)
    half = 0.5 * np.array(s["spacing"]) if blender.version < (5, 0) else 0.0
    assert np.allclose(s["location"], np.array(s["origin"]) + half, atol=1e-6)
    f = ops["from_volume"]
    assert f["parent"] == "Smoke" and f["is_volume"]
    assert f["matrix_error"] < 1e-5                    # follows the Blender volume object
    assert f["shares_datablock"]                       # one path, the Volume's own


def test_add_generated(ops):
    g = ops["generated"]
    assert g == {"source": "gen:nbody:64:3", "dims": [64, 64, 64], "kind": "GENERATED"}


def test_operators_that_change_the_scene_support_undo(ops):
    assert all(ops["undo"].values()), ops["undo"]


def test_leaves_mesh_is_one_object_with_12_edges_per_leaf(ops):
    for key, r in ops["index"].items():
        assert r["leaves"] == r["index_leaves"] > 0, key
        assert r["edges"] == 12 * r["leaves"] and r["faces"] == 0, key
        assert r["leaf_objects"] == 1 and r["parent"] == key.split("/")[0], key
        assert r["hide_render"] and r["matrix_local_identity"] and r["boxes_match"], key
    # Rebuilding with another method replaced the mesh rather than adding one.
    assert ops["meshes_after_rebuilds"] == 1
    assert ops["many"]["edges"] == 12 * 40000 and ops["many"]["verts"] == 8 * 40000
    assert ops["many"]["objects"] == 1


def test_box_wire_is_the_12_edges_of_the_box(ops):
    v = np.array(ops["one_box"]["verts"])
    edges = ops["one_box"]["edges"]
    assert len(v) == 8 and len({tuple(x) for x in v}) == 8
    assert len(edges) == 12 and len({tuple(sorted(e)) for e in edges}) == 12
    for a, b in edges:   # each edge runs along exactly one axis
        assert np.count_nonzero(v[a] != v[b]) == 1


def test_build_index_without_a_method_keeps_the_volumes_own(ops):
    assert ops["build_keeps_method"] == ["kd-deep", "kd-deep"]


def test_export_stats(ops):
    s = ops["stats_file"]
    assert s["method"] == "kd-deep" and s["leaves"] == ops["index"][f"{ops['bonsai']['name']}/kd-deep"]["leaves"]
    assert s["index_bytes"] > 0


def test_transfer_function_ramp_round_trips(ops):
    assert ops["preset_error"] < 1e-6
    assert ops["exported_error"] < 1e-6
    assert ops["import_small"]["range"] == [10.0, 200.0]
    assert ops["import_small"]["error"] < 1e-6       # 16 entries fit a ramp exactly
    assert ops["import_big"]["elements"] == 32 and ops["import_big"]["fit_error"] > 0


@pytest.mark.parametrize("case, words", [
    ("raw_wrong_size", "16777216 bytes"), ("raw_missing", "not found"), ("raw_directory", "directory"),
    ("vdb_no_float_grid", "no grid hyvol can render"), ("vdb_missing", "not found"), ("vdb_unreadable", "not an OpenVDB file"),
    ("from_volume_not_a_volume", "Volume object"), ("stats_unwritable", "cannot write"),
    ("tf_malformed", "malformed")])
def test_bad_input_cancels_with_an_error_and_changes_nothing(blender, ops, case, words):
    if case.startswith("vdb_") and ops["openvdb_error"] is not None:
        pytest.skip(f"Blender {blender.line} reads no .vdb files")
    bad = ops["bad"][case]
    assert bad["error"] and bad["error"].startswith("Error:") and words in bad["error"], bad
    assert "\n" not in bad["error"] and "Traceback" not in bad["error"]
    assert bad["unchanged"], case


def test_operators_need_a_volume(ops):
    assert "not a HyVol volume" in ops["poll_without_volume"]


def test_panels_draw_existing_properties_and_operators(ops):
    p = ops["panels"]
    ops_drawn = {x[1] for x in p["HYVOL_PT_load"] if x[0] == "operator"}
    assert ops_drawn == {"hyvol.import_raw", "hyvol.import_vdb", "hyvol.from_volume_object", "hyvol.add_generated"}
    assert ["ramp", "color_ramp"] in p["HYVOL_PT_tf"] and ["menu", "hyvol.tf_preset"] in p["HYVOL_PT_tf"]
    props = {x[1] for x in p["HYVOL_PT_method"] if x[0] == "prop"}
    assert props == {"method", "step", "ert", "filter", "device"}
    assert ["operator", "hyvol.export_stats"] in p["HYVOL_PT_stats"]
    assert ["label", "Leaves"] in p["HYVOL_PT_stats"] and ["label", "Build Time"] in p["HYVOL_PT_stats"]
    assert {x[1] for x in p["preferences"]} == {"device", "cache_mib", "max_memory_mib"}
    assert p["render_poll"] is True
