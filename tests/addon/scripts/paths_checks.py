"""File paths of HyVol volumes under Blender's own path rules: relative to a saved .blend,
remapped by Save As, converted by File > External Data, found by Find Missing Files, and
a project folder that moves keeps rendering."""
import os
import shutil

import bpy
import numpy as np

import _boot

_boot.enable()
api, hscene, hcam, cache = (_boot.sub(n) for n in ("api", "scene", "camera", "cache"))
import hyvol  # noqa: E402

R = _boot.RESULT
W = _boot.WORK
ops = bpy.ops.hyvol
RAW = "cloud_48x48x48_uint8.raw"


def make_project(root):
    (root / "data").mkdir(parents=True)
    (root / "data" / RAW).write_bytes(hyvol.generate.nbody(48, seed=4).data.tobytes())
    if R["openvdb_error"] is None:
        shutil.copy(_boot.DATA / "smoke.vdb", root / "data" / "smoke.vdb")


def stored(obj):
    return obj.hyvol.source_file.filepath


def frame_pixels(name):
    """An F12 render of the current scene as linear RGBA (an error report becomes a string)."""
    scene = bpy.context.scene
    _boot.exr_settings(scene, W / f"{name}.exr")
    err = _boot.error_of(lambda: bpy.ops.render.render(write_still=True))
    return err if err else _boot.rgba_of(_boot.read_exr(W / f"{name}.exr"))


def scene_with_camera(obj):
    scene = bpy.context.scene
    scene.render.engine = "HYVOL"
    scene.hyvol.device = "CPU"
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 40, 32, 100
    scene.render.film_transparent = True
    cam = _boot.add_camera(scene)
    bpy.context.view_layer.update()
    api.look_at(cam, obj, direction=(0.7, -1.0, 0.5))


R["openvdb_error"] = _boot.openvdb_error()
proj = W / "project"
make_project(proj)
bpy.context.preferences.filepaths.use_relative_paths = True

# 1. A saved .blend: an import keeps the path relative (the preference), or absolute when asked.
_boot.new_scene()
bpy.ops.wm.save_as_mainfile(filepath=str(proj / "scene.blend"))
ops.import_raw(filepath=str(proj / "data" / RAW))
vol = bpy.context.active_object
vol.name = "Cloud"
vol.hyvol.tf_range = (0.0, 40.0)
R["import_relative"] = stored(vol)
ops.import_raw(filepath=str(proj / "data" / RAW), relative_path=False)
R["import_absolute"] = stored(bpy.context.active_object)
bpy.data.objects.remove(bpy.context.active_object)

# 2. File > External Data > Make Paths Absolute / Relative act on it as on Blender's own paths.
bpy.ops.file.make_paths_absolute()
R["made_absolute"] = stored(vol)
bpy.ops.file.make_paths_relative()
R["made_relative"] = stored(vol)

# 3. A Blender Volume object's relative path stays its own: the HyVol volume shares it.
if R["openvdb_error"] is None:
    vdata = bpy.data.volumes.new("SmokeData")
    vdata.filepath = "//data/smoke.vdb"
    vobj = bpy.data.objects.new("Smoke", vdata)
    bpy.context.scene.collection.objects.link(vobj)
    bpy.context.view_layer.objects.active = vobj
    ops.from_volume_object()
    smoke = bpy.context.active_object
    R["from_volume"] = {"path": stored(smoke), "same_datablock": smoke.hyvol.source_file == vdata}
    bpy.data.objects.remove(smoke)
    bpy.data.objects.remove(vobj)

scene_with_camera(vol)
before = frame_pixels("before_move")
R["before_alpha"] = float(before[..., 3].max())
bpy.ops.wm.save_mainfile()

# 4. Save As into a subfolder remaps the relative path, as Blender does for its own data.
(proj / "shots").mkdir()
bpy.ops.wm.save_as_mainfile(filepath=str(proj / "shots" / "shot.blend"))
R["save_as_remapped"] = stored(bpy.data.objects["Cloud"])
bpy.ops.wm.save_as_mainfile(filepath=str(proj / "scene.blend"))

# 5. The whole project folder moves; the reopened file still finds and renders its volume.
moved = W / "moved"
os.rename(proj, moved)
cache.CACHE.clear()
bpy.ops.wm.open_mainfile(filepath=str(moved / "scene.blend"))
after = frame_pixels("after_move")
R["moved_path"] = hscene.source_path(bpy.data.objects["Cloud"])
R["moved_diff"] = after if isinstance(after, str) else float(np.abs(after - before).max())

# 6. With absolute paths a moved folder loses the file: the render says so in one line, and
# Find Missing Files repairs it as it repairs Blender's own paths.
bpy.ops.file.make_paths_absolute()
bpy.ops.wm.save_mainfile()
again = W / "moved_again"
os.rename(moved, again)
cache.CACHE.clear()
bpy.ops.wm.open_mainfile(filepath=str(again / "scene.blend"))
R["missing_error"] = frame_pixels("missing")
bpy.ops.file.find_missing_files(directory=str(again / "data"))
R["found_path"] = stored(bpy.data.objects["Cloud"])
found = frame_pixels("found")
R["found_diff"] = found if isinstance(found, str) else float(np.abs(found - before).max())

# 7. An unsaved file keeps absolute paths; its first save makes them relative.
_boot.new_scene()
ops.import_raw(filepath=str(again / "data" / RAW))
R["unsaved_path"] = stored(bpy.context.active_object)
bpy.ops.wm.save_as_mainfile(filepath=str(again / "fresh.blend"))
R["first_save_path"] = stored(bpy.context.active_object)
R["work"] = str(W)
