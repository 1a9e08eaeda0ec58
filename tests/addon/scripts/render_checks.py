"""F12 renders of a generated volume through the HYVOL engine, written as linear EXR.

Writes, for the pytest side to compare with ``hyvol render``: the TF and camera JSON of
each shot, its EXR (and a multilayer EXR with the samples pass); checks the viewport's
pixel path, a TF edit, the world background, animation frames, a missing camera and
cancellation; saves the .blend for the reopen check.
"""

import bpy
import mathutils
import numpy as np

import _boot

_boot.enable()
import hyvol  # noqa: E402  (the extension's engine)
api, hcam, engine, frame, hscene = (_boot.sub(n) for n in ("api", "camera", "engine", "frame", "scene"))
W = _boot.WORK
R = _boot.RESULT
read_exr, rgba_of = _boot.read_exr, _boot.rgba_of


def note_spacing(name, obj, matrix_world):
    """The spacing the shot rendered with: the volume's times the object's scale."""
    sp = np.asarray(hscene.volume(obj).spacing) * hcam.placement(matrix_world).scale
    R.setdefault("spacing", {})[name] = ",".join(repr(float(x)) for x in sp)


def shot(name, multilayer=False):
    """Render the scene camera to EXR; save the TF and camera the render used."""
    scene = bpy.context.scene
    path = W / f"{name}.exr"
    _boot.exr_settings(scene, path, multilayer)
    bpy.ops.render.render(write_still=True)
    obj = bpy.data.objects["Vol"]
    api.get_tf(obj).save(W / f"{name}_tf.json")
    ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    hcam.scene_camera(scene, scene.camera, ev.matrix_world).save(W / f"{name}_cam.json")
    note_spacing(name, obj, ev.matrix_world)
    R.setdefault("shots", []).append(name)
    return read_exr(path)


scene = _boot.new_scene()
scene.render.engine = "HYVOL"
scene.hyvol.device = "CPU"
bpy.ops.hyvol.add_generated(kind="nbody", size=48, seed=2)
vol = bpy.context.active_object
vol.name = "Vol"
vol.hyvol.method = "hybrid-pc"
vol.hyvol.tf_range = (0.0, 60.0)      # this small nbody volume peaks near 58
vol.matrix_world = (mathutils.Matrix.Translation((0.3, 0.2, -0.4)) @ mathutils.Euler((0.2, 0.1, 0.5)).to_matrix().to_4x4()
                    @ mathutils.Matrix.Scale(1.0 / 48, 4))
bpy.context.view_layer.update()
cam = _boot.add_camera(scene)
api.look_at(cam, vol, direction=(0.8, -1.0, 0.5))
r = scene.render
r.resolution_x, r.resolution_y, r.resolution_percentage = 60, 40, 100
r.film_transparent = True
R["source"] = hscene.source_path(vol)

# 1. perspective, transparent film: Combined and the samples pass. Blender 4 writes every
# pass into a multilayer EXR; Blender 5 writes only Combined there and hands the other
# passes to the compositor, so there the pass is read from the compositor's Render Layers
# node (it must list it) and its pixels from the function render() writes it from.
ch = shot("persp", multilayer=True)
R["persp_channels"] = sorted(ch)
np.save(W / "persp_rgba.npy", rgba_of(ch, "ViewLayer.Combined."))
if bpy.app.version < (5, 0):
    np.save(W / "persp_samples.npy", ch[f"ViewLayer.{engine.SAMPLES_PASS}.X"])
else:
    tree = bpy.data.node_groups.new("Compositor", "CompositorNodeTree")
    R["pass_in_compositor"] = engine.SAMPLES_PASS in tree.nodes.new("CompositorNodeRLayers").outputs
    bpy.data.node_groups.remove(tree)
    np.save(W / "persp_samples.npy", engine.final_pixels(bpy.context.evaluated_depsgraph_get())[1])
R["persp_stats"] = frame.LAST_STATS["Vol"]

# 1b. method auto: the index picks a method; the render matches hyvol render --method auto.
vol.hyvol.method = "auto"
ch = shot("auto")
np.save(W / "auto_rgba.npy", rgba_of(ch))
R["auto_method"] = hscene.cached_index(vol).method
vol.hyvol.method = "hybrid-pc"

# 2. the viewport pixel path with the camera's own matrices equals the F12 pixels.
dg = bpy.context.evaluated_depsgraph_get()
proj = cam.calc_matrix_camera(dg, x=60, y=40)
vp = engine.viewport_pixels(dg, cam.matrix_world.inverted(), proj, True, 60, 40)
np.save(W / "viewport_rgba.npy", vp)
hcam.view_camera(cam.matrix_world.inverted(), proj, 60, 40, vol.evaluated_get(dg).matrix_world,
                 True).save(W / "viewport_cam.json")
note_spacing("viewport", vol, vol.evaluated_get(dg).matrix_world)
api.get_tf(vol).save(W / "viewport_tf.json")
R["viewport_vs_f12"] = float(np.abs(vp - np.load(W / "persp_rgba.npy")).max())

# 3. lens shift, orthographic, resolution % and a cropped border.
cam.data.shift_x, cam.data.shift_y = 0.08, -0.05
cam.data.type = "ORTHO"
cam.data.ortho_scale = 1.3
r.resolution_percentage = 150
r.use_border, r.use_crop_to_border = True, True
r.border_min_x, r.border_max_x, r.border_min_y, r.border_max_y = 0.2, 0.9, 0.1, 0.7
ch = shot("ortho_border")
np.save(W / "ortho_border_rgba.npy", rgba_of(ch))
r.use_border = False
cam.data.type = "PERSP"
cam.data.shift_x = cam.data.shift_y = 0.0
r.resolution_percentage = 100

# 4. a TF edit makes the cached index stale; the next render uses the new TF.
hscene.index(vol)
R["current_before_edit"] = hscene.index_is_current(vol)
ramp = vol.hyvol.tf_texture.color_ramp
el = ramp.elements.new(0.3)
el.color = (1.0, 0.1, 0.1, 0.6)
R["current_after_edit"] = hscene.index_is_current(vol)
ch = shot("tf_edit")
np.save(W / "tf_edit_rgba.npy", rgba_of(ch))
R["current_after_render"] = hscene.index_is_current(vol)

# 5. an opaque world background: a Background node's colour times its strength.
r.film_transparent = False
scene.world = bpy.data.worlds.new("World")
if bpy.app.version < (5, 0):
    scene.world.use_nodes = True      # Blender 5 worlds always use nodes
bg = engine.background_node(scene.world)
bg.inputs["Color"].default_value = (0.1, 0.2, 0.4, 1.0)
bg.inputs["Strength"].default_value = 0.5
ch = shot("world")
np.save(W / "world_rgba.npy", rgba_of(ch))
dg = bpy.context.evaluated_depsgraph_get()
vp = engine.viewport_pixels(dg, cam.matrix_world.inverted(), cam.calc_matrix_camera(dg, x=60, y=40), True, 60, 40)
R["viewport_vs_f12_world"] = float(np.abs(vp - rgba_of(ch)).max())
r.film_transparent = True

# 6. save for the reopen check (another process, so the cache starts empty).
bpy.ops.wm.save_as_mainfile(filepath=str(W / "scene.blend"))

# 7. animation: the camera moves between two frames; each frame is written.
cam.keyframe_insert("location", frame=1)
cam.location = cam.location + mathutils.Vector((0.3, 0.0, 0.1))
cam.keyframe_insert("location", frame=2)
scene.frame_start, scene.frame_end = 1, 2
scene.render.image_settings.file_format = "OPEN_EXR"
scene.render.filepath = str(W / "anim_")
bpy.ops.render.render(animation=True)
frames = sorted(W.glob("anim_*.exr"))
R["anim_files"] = [f.name for f in frames]
if len(frames) == 2:
    a, b = (rgba_of(read_exr(f)) for f in frames)
    R["anim_diff"] = float(np.abs(a - b).max())
    R["anim_alpha"] = float(a[..., 3].max())
cam.animation_data_clear()          # later shots place the camera themselves

# 8. cancellation is honoured between bands.
try:
    with hyvol.progress.watch(cancelled=lambda: True):
        frame.render([hscene.volume_job(vol)], hcam.scene_camera(scene, cam), bands=True)
    R["cancelled"] = False
except frame.Cancelled:
    R["cancelled"] = True

# 8b. two volumes, one behind the other: the nearer lies over the farther.
bpy.ops.hyvol.add_generated(kind="nbody", size=40, seed=5)
far = bpy.context.active_object
far.hyvol.tf_range = (0.0, 60.0)
far.matrix_world = vol.matrix_world.copy()
far.location = vol.matrix_world.translation - 0.8 * (cam.matrix_world.to_3x3() @ mathutils.Vector((0, 0, 1)))
bpy.context.view_layer.update()
scene.camera = cam


def exr_pixels(name):
    _boot.exr_settings(scene, W / f"{name}.exr")
    bpy.ops.render.render(write_still=True)
    return rgba_of(read_exr(W / f"{name}.exr"))


both = exr_pixels("two_volumes")
far.hide_render = True
near_only = exr_pixels("near_only")
far.hide_render, vol.hide_render = False, True
far_only = exr_pixels("far_only")
vol.hide_render = False
R["two_volumes_error"] = float(np.abs(both - (near_only + (1 - near_only[..., 3:4]) * far_only)).max())
R["two_volumes_overlap"] = float((near_only[..., 3] * far_only[..., 3]).max())
bpy.data.objects.remove(far)

# 8c. an existing Blender Volume object (smoke.vdb), moved and turned, rendered through the
# HyVol volume that follows it (where this Blender reads .vdb files).
R["openvdb_error"] = _boot.openvdb_error()
if R["openvdb_error"] is None:
    vdata = bpy.data.volumes.new("SmokeData")
    vdata.filepath = str(_boot.DATA / "smoke.vdb")
    vobj = bpy.data.objects.new("Smoke", vdata)
    scene.collection.objects.link(vobj)
    vobj.location, vobj.rotation_euler, vobj.scale = (0.2, -0.1, 0.0), (0.0, 0.3, 0.8), (0.004,) * 3
    bpy.context.view_layer.objects.active = vobj
    bpy.ops.hyvol.from_volume_object()
    smoke = bpy.context.active_object
    vol.hide_render = True
    bpy.context.view_layer.update()
    api.look_at(cam, smoke, direction=(0.5, -1.0, 0.4))
    dg = bpy.context.evaluated_depsgraph_get()
    _boot.exr_settings(scene, W / "smoke.exr")
    bpy.ops.render.render(write_still=True)
    np.save(W / "smoke_rgba.npy", rgba_of(read_exr(W / "smoke.exr")))
    api.get_tf(smoke).save(W / "smoke_tf.json")
    hcam.scene_camera(scene, cam, smoke.evaluated_get(dg).matrix_world).save(W / "smoke_cam.json")
    note_spacing("smoke", smoke, smoke.evaluated_get(dg).matrix_world)
    R["smoke_source"] = hscene.source_path(smoke)
    bpy.data.objects.remove(smoke)
    bpy.data.objects.remove(vobj)
    vol.hide_render = False
    api.look_at(cam, vol, direction=(0.8, -1.0, 0.5))

# 9. the preferences' device and cache size.
prefs = bpy.context.preferences.addons[_boot.ADDON].preferences
prefs.device, scene.hyvol.device = "CPU", "PREFS"
R["prefs_backend"] = hscene.backend(scene)
prefs.cache_mib = 128
R["cache_max_bytes"] = hscene.data_cache().max_bytes
prefs.cache_mib = 4096

# 10. a volume whose file has gone: the render reports it (the .blend keeps only the path).
tiny = W / "tiny_16x16x16_uint8.raw"
tiny.write_bytes(np.arange(16 ** 3, dtype=np.uint8).tobytes())
bpy.ops.hyvol.import_raw(filepath=str(tiny))
vol.hide_render = True
tiny.unlink()
_boot.sub("cache").CACHE.clear()
scene.render.filepath = str(W / "gone.exr")
R["gone_error"] = _boot.error_of(lambda: bpy.ops.render.render(write_still=True))
bpy.data.objects.remove(bpy.context.active_object)
vol.hide_render = False

# 11. no camera: the render stops with an error naming it and writes nothing.
scene.camera = None
before = _boot.snapshot()
scene.render.filepath = str(W / "nocam.exr")
R["no_camera_error"] = _boot.error_of(lambda: bpy.ops.render.render(write_still=True))
R["no_camera_file"] = (W / "nocam.exr").exists()
R["no_camera_unchanged"] = _boot.snapshot() == before
