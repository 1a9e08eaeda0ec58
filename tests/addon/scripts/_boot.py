"""Shared by the check scripts: enable the installed extension, record results, compare scenes.

Each script runs in its own bpy process (see tests/addon/conftest.py) and writes what it
measured as JSON to $HYVOL_TEST_OUT; the pytest side asserts on it.
"""
import atexit
import importlib
import json
import os
import pathlib
import time

import bpy
import numpy as np

ADDON = os.environ["HYVOL_ADDON"]
WORK = pathlib.Path(os.environ["HYVOL_TEST_WORK"])
DATA = pathlib.Path(os.environ["HYVOL_DATA"])
ROOT = pathlib.Path(os.environ["HYVOL_ROOT"])
RESULT: dict = {}


def _write():
    # Registered first, so it runs last at exit: the runner times Blender's exit from here.
    RESULT["_written_at"] = time.time()
    pathlib.Path(os.environ["HYVOL_TEST_OUT"]).write_text(json.dumps(RESULT, indent=1, default=str))


atexit.register(_write)


def enable():
    """Enable the installed extension (installed once per session) and return its package."""
    import addon_utils
    addon_utils.enable(ADDON, default_set=True, handle_error=_raise)
    return importlib.import_module(ADDON)


def _raise(e):
    raise e


def sub(name):
    return importlib.import_module(f"{ADDON}.{name}")


def new_scene():
    """An empty file with the add-on still enabled."""
    bpy.ops.wm.read_homefile(use_empty=True)
    return bpy.context.scene


def error_of(fn):
    """The error report an operator call raised, or None when it raised none."""
    try:
        fn()
    except RuntimeError as e:
        return str(e).strip()
    return None


def snapshot():
    """What an operator that fails must leave unchanged."""
    bpy.context.view_layer.update()   # evaluated matrices, so only real changes differ
    d = bpy.data
    return {
        "objects": sorted(o.name for o in d.objects),
        "meshes": len(d.meshes), "textures": len(d.textures), "images": len(d.images),
        "matrices": {o.name: [list(r) for r in o.matrix_world] for o in d.objects},
        "volumes": sorted(v.name for v in d.volumes),
        "hyvol": {o.name: [o.hyvol.is_volume, o.hyvol.source, o.hyvol.source_file and o.hyvol.source_file.filepath,
                           o.hyvol.stats] for o in d.objects},
    }


def add_camera(scene, location=(0, -3, 0), rotation=(1.5708, 0, 0), lens=50.0):
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    cam.location, cam.rotation_euler = location, rotation
    cam.data.lens = lens
    scene.camera = cam
    return cam


def exr_settings(scene, path, multilayer=False):
    s = scene.render.image_settings
    if "media_type" in s.bl_rna.properties:   # Blender 5.0+: a multilayer EXR is a media type
        s.media_type = "MULTI_LAYER_IMAGE" if multilayer else "IMAGE"
        if not multilayer:
            s.file_format = "OPEN_EXR"
    else:
        s.file_format = "OPEN_EXR_MULTILAYER" if multilayer else "OPEN_EXR"
    s.color_depth = "32"
    s.exr_codec = "ZIP"
    s.color_mode = "RGBA"
    scene.render.filepath = str(path)


def read_exr(path):
    """``{channel name: (H, W) float32}`` with row 0 on top, read by the OpenEXR package
    (independent of the engine and of Blender, whose bpy 4.2 wheel has no image module)."""
    import OpenEXR
    with OpenEXR.File(str(path), separate_channels=True) as f:
        return {name: np.asarray(ch.pixels, np.float32) for name, ch in f.channels().items()}


def rgba_of(ch, prefix=""):
    return np.stack([ch[f"{prefix}{c}"] for c in "RGBA"], axis=-1)


def openvdb_module():
    from hyvol import vdb
    return vdb.openvdb_module()


def openvdb_error():
    """None where this Blender can read .vdb files, else the add-on's one-line reason."""
    from hyvol.errors import VolumeError
    try:
        openvdb_module()
    except VolumeError as e:
        return str(e)
    return None
