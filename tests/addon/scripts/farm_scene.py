"""An artist's shot for the farm: a HyVol volume read from the project folder (a relative
path), an animated camera, the CUDA device (the workstation's), output `//render/frame_####`
as EXR. Saves PROJECT/shot.blend and renders frame 2 for comparison."""
import pathlib
import sys

import bpy
import mathutils

import _boot

_boot.enable()
api = _boot.sub("api")
import hyvol  # noqa: E402

R = _boot.RESULT
proj = pathlib.Path(sys.argv[1])
(proj / "data").mkdir(parents=True)
raw = proj / "data" / "cloud_40x40x40_uint8.raw"
raw.write_bytes(hyvol.generate.nbody(40, seed=9).data.tobytes())

scene = _boot.new_scene()
bpy.ops.wm.save_as_mainfile(filepath=str(proj / "shot.blend"))
bpy.ops.hyvol.import_raw(filepath=str(raw))
vol = bpy.context.active_object
vol.hyvol.tf_range = (0.0, 40.0)
vol.scale = (1.0 / 40,) * 3
cam = _boot.add_camera(scene)
bpy.context.view_layer.update()
for f, d in ((1, (1.0, -1.0, 0.4)), (3, (0.2, -1.0, 0.8))):
    api.look_at(cam, vol, direction=d)
    cam.keyframe_insert("location", frame=f)
    cam.keyframe_insert("rotation_euler", frame=f)
scene.render.engine = "HYVOL"
scene.hyvol.device = "CUDA"
r = scene.render
r.resolution_x, r.resolution_y, r.resolution_percentage = 40, 30, 100
r.film_transparent = True
scene.frame_start, scene.frame_end = 1, 3
_boot.exr_settings(scene, "//render/frame_####")
bpy.ops.wm.save_mainfile()
R["stored_path"] = vol.hyvol.source_file.filepath

# The artist's own render of frame 2, kept outside the project for the comparison.
scene.frame_set(2)
r.filepath = str(_boot.WORK / "artist_frame2.exr")
bpy.ops.render.render(write_still=True)
