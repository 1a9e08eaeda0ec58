"""HyVol where Blender users look for it, with the panels and tooltips they expect."""
import pytest

# Blender's panels that apply to HyVol renders, and those that do not.
APPLY = ["RENDER_PT_format", "RENDER_PT_frame_range", "RENDER_PT_output", "RENDER_PT_color_management",
         "RENDER_PT_stamp", "RENDER_PT_post_processing", "DATA_PT_context_camera", "DATA_PT_lens",
         "DATA_PT_camera", "DATA_PT_camera_safe_areas", "WORLD_PT_context_world", "VIEWLAYER_PT_layer",
         "OBJECT_PT_visibility", "OBJECT_PT_custom_props", "TEXTURE_PT_colors_ramp", "PHYSICS_PT_fluid",
         "PARTICLE_PT_render", "DATA_PT_volume_file", "MATERIAL_PT_custom_props"]
NOT_APPLY = ["DATA_PT_light", "DATA_PT_spot", "DATA_PT_preview", "DATA_PT_lightprobe", "DATA_PT_camera_stereoscopy",
             "RENDER_PT_stereoscopy", "RENDER_PT_freestyle", "VIEWLAYER_PT_freestyle", "MATERIAL_PT_freestyle_line",
             "RENDER_PT_simplify", "DATA_PT_volume_render", "EEVEE_MATERIAL_PT_viewport_settings",
             "OBJECT_PT_shading"]


@pytest.fixture(scope="module")
def ui(blender):
    return blender.run("ui_checks.py", timeout=600)


def test_file_import_and_add_menu_entries(ui):
    imp = ui["menus"]["TOPBAR_MT_file_import"]
    assert imp["appended"]
    assert [x[1] for x in imp["drawn"] if x[0] == "operator"] == ["hyvol.import_raw", "hyvol.import_vdb"]
    add = ui["menus"]["VIEW3D_MT_add"]
    assert add["appended"] and add["drawn"] == [["menu", "VIEW3D_MT_hyvol_add"]]
    ops = [x[1] for x in ui["add_menu"] if x[0] in ("operator", "menu_enum")]
    assert ops == ["hyvol.import_raw", "hyvol.import_vdb", "hyvol.from_volume_object", "hyvol.add_generated"]


def test_only_the_panels_that_apply_show_for_hyvol(ui):
    compat = ui["compat"]
    present = [p for p in APPLY if p in compat]
    assert len(present) >= len(APPLY) - 2, sorted(set(APPLY) - set(present))   # a few differ by version
    assert [p for p in present if not compat[p]] == []
    assert [p for p in NOT_APPLY if compat.get(p)] == []
    assert compat["HYVOL_PT_render"] and compat["HYVOL_PT_world"]


def test_the_world_panel_shows_what_hyvol_composites(blender, ui):
    assert ui["world_poll"] is True
    assert ["prop", "NodeSocketColor", "default_value"] in ui["world_nodes"]
    assert ["prop", "NodeSocketFloat", "default_value"] in ui["world_nodes"]
    if blender.version < (5, 0):
        assert ui["world_plain"][0] == ["prop", "World", "color"]
    # A world surface HyVol cannot evaluate: its viewport colour, said so in the panel.
    assert ui["world_textured"][0] == ["prop", "World", "color"]
    assert any(x[0] == "label" and "not a plain Background" in x[1] for x in ui["world_textured"])
    assert ui["world_textured_color"]


def test_every_property_and_operator_has_a_tooltip(ui):
    assert len(ui["operators"]) >= 10
    assert ui["missing_tooltips"] == []


def test_last_stats_show_the_real_build_time_after_a_render(ui):
    rows = dict(ui["stats_rows"])
    assert ui["index_build_ms"] > 0
    assert rows["Build Time"] == f"{ui['index_build_ms']:.1f} ms" != "0.0 ms"
    assert rows["Method"] == "hybrid-pc" and rows["Device"] == "CPU"
    assert int(rows["Leaves"]) > 0 and rows["Samples"].replace(",", "").isdigit()
    labels = [x[1] for x in ui["stats_panel"] if x[0] == "label"]
    assert "Build Time" in labels and "Render Time" in labels and rows["Build Time"] in labels
