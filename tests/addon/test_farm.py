"""docs/FARM.md, the steps that run here: a worker installs the zip from the command line,
renders a frame range of a saved shot whose project folder moved, on the CPU when the shot
asks for CUDA and there is none, with an unwritable HOME and the shipped CPU kernels."""
import pathlib
import shutil

import numpy as np
import OpenEXR
import pytest


def rgba(path):
    with OpenEXR.File(str(path), separate_channels=True) as f:
        ch = f.channels()
        return np.stack([ch[c].pixels for c in "RGBA"], axis=-1)


@pytest.fixture(scope="module")
def farm(blender, extension_zip, tmp_path_factory):
    base = tmp_path_factory.mktemp(f"farm-{blender.line}")
    artist = blender.run("farm_scene.py", base / "project", timeout=600)
    shutil.move(base / "project", base / "shared" / "project")     # another mount on the farm
    worker_user = base / "worker"
    worker_user.mkdir()
    worker = blender.with_user_dir(worker_user)
    nohome = {"HOME": "/proc/1/nonexistent"}    # not writable, even for root
    inst = worker.run("farm_install.py", extension_zip, timeout=600, env=nohome)
    render = worker.run("farm_worker.py", base / "shared" / "project" / "shot.blend", timeout=600, env=nohome)
    return {"artist": artist, "install": inst, "render": render, "base": base, "worker_user": worker_user}


def test_the_command_line_installs_and_enables_the_extension(blender, farm):
    assert farm["install"]["install_rc"] == 0
    if blender.version >= (4, 3):          # the bpy 4.2 module cannot read preferences back
        assert farm["render"]["enabled"]


def test_a_frame_range_renders_from_a_moved_project(farm):
    assert farm["artist"]["stored_path"] == "//data/cloud_40x40x40_uint8.raw"
    out = farm["base"] / "shared" / "project" / "render"
    assert sorted(p.name for p in out.iterdir()) == ["frame_0002.exr", "frame_0003.exr"]
    mine = rgba(out / "frame_0002.exr")
    assert mine[..., 3].max() > 0.2
    assert np.abs(mine - rgba(farm["artist"]["_work"] / "artist_frame2.exr")).max() == 0.0
    assert np.abs(mine - rgba(out / "frame_0003.exr")).max() > 1e-3       # the camera moved


def test_a_gpu_less_worker_renders_on_the_cpu_and_says_so(farm):
    assert "no usable CUDA device" in farm["render"]["_log"] and "rendering on the CPU" in farm["render"]["_log"]


def test_the_cpu_kernels_come_shipped_and_any_cache_is_the_extensions_own(farm):
    r = farm["render"]
    assert r["kernel_origin"] == "shipped"
    assert pathlib.Path(r["kernel_cache"]).is_relative_to(farm["worker_user"])
