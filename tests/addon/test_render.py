"""The HYVOL engine's F12 render equals `hyvol render` for the same camera and TF.

Compared on linear float data (32-bit EXR read with the OpenEXR package), never on
view-transformed PNGs. The engine runs inside Blender from the installed extension; the reference is the
engine's command line in this checkout.
"""
import os
import subprocess
import sys

import numpy as np
import pytest

TOL = 1e-4


@pytest.fixture(scope="module")
def shots(blender, data_dir):
    return blender.run("render_checks.py", timeout=600)


def hyvol_render(shots, name, tmp_path, method="hybrid-pc", source=None):
    work = shots["_work"]
    out, counts = tmp_path / f"{name}.npy", tmp_path / f"{name}_counts.npy"
    # The camera lives in the placement's space, where the object's scale is in the spacing.
    p = subprocess.run([sys.executable, "-m", "hyvol", "render", source or shots["source"], "--tf", work / f"{name}_tf.json",
                        "--camera", work / f"{name}_cam.json", "--method", method, "--backend", "cpu",
                        "--spacing", shots["spacing"][name], "--out", out, "--counts", counts],
                       capture_output=True, text=True, timeout=300, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    assert p.returncode == 0, p.stderr
    return np.load(out), np.load(counts, allow_pickle=False)


def test_f12_equals_hyvol_render(shots, tmp_path):
    ref, _ = hyvol_render(shots, "persp", tmp_path)
    got = np.load(shots["_work"] / "persp_rgba.npy")
    assert got.shape == ref.shape == (40, 60, 4)
    assert ref[..., 3].max() > 0.3, "the shot must show the volume"
    assert np.abs(got - ref).max() <= TOL


def test_auto_method_renders_what_hyvol_render_auto_renders(shots, tmp_path):
    assert shots["auto_method"] in ("naive", "grid", "kd-shallow", "kd-deep", "hybrid-mm", "hybrid-pc")
    ref, _ = hyvol_render(shots, "auto", tmp_path, method="auto")
    got = np.load(shots["_work"] / "auto_rgba.npy")
    assert np.abs(got - ref).max() <= TOL


def test_samples_pass_holds_the_sample_counts(blender, shots, tmp_path):
    if blender.version >= (5, 0):
        assert shots["pass_in_compositor"]     # Blender 5 routes passes through the compositor
    _, counts = hyvol_render(shots, "persp", tmp_path)
    got = np.load(shots["_work"] / "persp_samples.npy")
    samples = counts[0]                   # --counts holds int32 (2, H, W): samples, steps
    assert got.shape == samples.shape
    assert np.array_equal(got, samples.astype(np.float32))
    assert got.max() > 0
    st = shots["persp_stats"]           # the stats the sidebar shows for the last render
    assert st["samples"] == int(samples.sum()) and (st["width"], st["height"]) == (60, 40)
    assert st["method"] == "hybrid-pc" and st["backend"] == "cpu"


def test_shift_orthographic_percentage_and_border(shots, tmp_path):
    ref, _ = hyvol_render(shots, "ortho_border", tmp_path)
    got = np.load(shots["_work"] / "ortho_border_rgba.npy")
    # 150 % of 60x40 is 90x60; the border keeps x 18..81, rows 60-42=18 .. 60-6=54.
    assert got.shape == ref.shape == (36, 63, 4)
    assert ref[..., 3].max() > 0.3
    assert np.abs(got - ref).max() <= TOL


def test_tf_edit_marks_index_stale_and_renders_new_tf(shots, tmp_path):
    assert shots["current_before_edit"] is True
    assert shots["current_after_edit"] is False
    assert shots["current_after_render"] is True
    ref, _ = hyvol_render(shots, "tf_edit", tmp_path)
    got = np.load(shots["_work"] / "tf_edit_rgba.npy")
    assert np.abs(got - ref).max() <= TOL
    before = np.load(shots["_work"] / "persp_rgba.npy")
    assert np.abs(got - before).max() > 1e-2, "the edit must change the picture"


def test_world_background_under_the_volume(shots, tmp_path):
    ref, _ = hyvol_render(shots, "world", tmp_path)
    got = np.load(shots["_work"] / "world_rgba.npy")
    want = ref.copy()
    want[..., :3] += (1 - ref[..., 3:4]) * np.array([0.05, 0.1, 0.2], np.float32)   # colour x strength
    want[..., 3] = 1
    assert np.abs(got - want).max() <= TOL


def test_viewport_pixel_path(shots, tmp_path):
    # The viewport's pixels are the engine's render of the viewport's camera ...
    ref, _ = hyvol_render(shots, "viewport", tmp_path)
    assert np.abs(np.load(shots["_work"] / "viewport_rgba.npy") - ref).max() <= TOL
    # ... and that camera, made from Blender's float32 view and projection matrices, is
    # the scene camera up to float32 rounding of the rays (test_camera bounds it), so the
    # pictures agree to about that, with and without the world background.
    assert shots["viewport_vs_f12"] <= 1e-3
    assert shots["viewport_vs_f12_world"] <= 1e-3


def test_animation_and_cancellation(shots):
    assert shots["anim_files"] == ["anim_0001.exr", "anim_0002.exr"]
    assert shots["anim_alpha"] > 0.3 and shots["anim_diff"] > 1e-3
    assert shots["cancelled"] is True


def test_blender_volume_object_renders_like_hyvol_render_of_its_vdb(blender, shots, tmp_path):
    if shots["openvdb_error"] is not None:
        # The bpy 4.2 wheel has no OpenVDB module: the one-line reason says so, inside Blender.
        assert blender.version < (4, 4), shots["openvdb_error"]
        assert "has no OpenVDB Python module" in shots["openvdb_error"] and "pip install" not in shots["openvdb_error"]
        pytest.skip(f"Blender {blender.line} reads no .vdb files: {shots['openvdb_error']}")
    ref, _ = hyvol_render(shots, "smoke", tmp_path, source=shots["smoke_source"])
    got = np.load(shots["_work"] / "smoke_rgba.npy")
    assert ref[..., 3].max() > 0.1
    assert np.abs(got - ref).max() <= TOL


def test_volumes_composite_front_to_back(shots):
    assert shots["two_volumes_overlap"] > 0.01          # they do overlap on screen
    assert shots["two_volumes_error"] <= 1e-6


def test_preferences_device_and_cache_size(shots):
    assert shots["prefs_backend"] == "cpu"
    assert shots["cache_max_bytes"] == 128 << 20


def test_missing_volume_file_is_reported(shots):
    assert shots["gone_error"] and "not found" in shots["gone_error"] and "tiny_16x16x16" in shots["gone_error"]


def test_missing_camera_is_an_error_and_writes_nothing(shots):
    assert shots["no_camera_error"] and "camera" in shots["no_camera_error"].lower()
    assert shots["no_camera_file"] is False
    assert shots["no_camera_unchanged"] is True


def test_save_reopen_rerender(blender, shots):
    res = blender.run("reopen_checks.py", shots["_work"] / "scene.blend", timeout=300)
    assert res["cache_entries_after_open"] == 0          # nothing of the voxels is in the .blend
    assert res["cache_entries_after_render"] == 1        # reloaded from its source on demand
    assert res["ramp_elements"] >= 5                     # the edited ramp survived
    got = np.load(res["_work"] / "reopen_rgba.npy")
    want = np.load(shots["_work"] / "tf_edit_rgba.npy")
    assert np.abs(got - want).max() == 0.0
