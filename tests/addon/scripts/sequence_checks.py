"""VDB sequences in Blender: a numbered cache plays one file per frame, as Blender's own Volume
objects play it; an animation render writes every frame; the next frame is read ahead."""
import os

import bpy
import numpy as np

import _boot

_boot.enable()
api, hscene = _boot.sub("api"), _boot.sub("scene")
import hyvol  # noqa: E402
from hyvol import sequence  # noqa: E402

R = _boot.RESULT
W = _boot.WORK
R["openvdb_error"] = _boot.openvdb_error()
FRAMES = 4


def write_sequence(folder):
    """smoke.vdb at half resolution, its box moved k voxels along x in frame k: the boxes
    differ from frame to frame as a simulation's do."""
    ov = _boot.openvdb_module()
    smoke = hyvol.load(_boot.DATA / "smoke.vdb").data[::2, ::2, ::2]
    folder.mkdir()
    for k in range(1, FRAMES + 1):
        g = ov.FloatGrid()
        g.name = "density"
        g.copyFromArray(np.ascontiguousarray(smoke.transpose(2, 1, 0)) * (0.6 + 0.1 * k), ijk=(3 * k, 0, 0))
        g.transform = ov.createLinearTransform(voxelSize=0.5)
        g.gridClass = ov.GridClass.FOG_VOLUME
        ov.write(str(folder / f"s_{k:04d}.vdb"), grids=[g])
        del g


def setup_render(scene):
    scene.render.engine = "HYVOL"
    scene.hyvol.device = "CPU"
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 48, 40, 100
    scene.render.film_transparent = True
    cam = _boot.add_camera(scene, location=(20.0, -60.0, 20.0), rotation=(1.32, 0.0, 0.33))
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = 70.0


def still(path):
    _boot.exr_settings(bpy.context.scene, path)
    bpy.ops.render.render(write_still=True)
    return _boot.rgba_of(_boot.read_exr(path))


if R["openvdb_error"] is None:
    write_sequence(W / "seq")

    # 1. One file per frame, each frame where its own file puts it.
    scene = _boot.new_scene()
    setup_render(scene)
    obj = api.add_volume(str(W / "seq" / "s_####.vdb"))
    data = obj.hyvol.source_file
    R["datablock"] = [data.is_sequence, data.frame_start, data.frame_offset, data.frame_duration]
    scene.frame_start, scene.frame_end = 1, FRAMES + 1
    _boot.exr_settings(scene, W / "anim" / "f_####")
    bpy.ops.render.render(animation=True)
    anim = {k: _boot.rgba_of(_boot.read_exr(W / "anim" / f"f_{k:04d}.exr")) for k in range(1, FRAMES + 2)}
    tf = api.get_tf(obj)        # a sequence keeps one TF: its first frame's default
    obj.hide_render = True
    diffs, alphas, ramp = [], [], []
    for k in range(1, FRAMES + 1):
        one = api.add_volume(str(W / "seq" / f"s_{k:04d}.vdb"))
        ramp.append(api.set_tf(one, tf))
        single = still(W / f"single_{k}.exr")
        bpy.data.objects.remove(one)
        diffs.append(float(np.abs(anim[k] - single).max()))
        alphas.append(float(anim[k][..., 3].mean()))
    R["frame_vs_single"], R["ramp_deviation"] = diffs, ramp
    R["frame_alpha"] = alphas
    R["after_end_alpha"] = float(anim[FRAMES + 1][..., 3].max())
    # frames differ (the box moves): they are not one file rendered four times
    R["frames_differ"] = float(np.abs(anim[1] - anim[FRAMES]).max())

    # 2. Made from Blender's own Volume object: plays as its datablock says, mode by mode.
    scene = _boot.new_scene()
    files = [{"name": f"s_{k:04d}.vdb"} for k in range(1, FRAMES + 1)]
    bpy.ops.object.volume_import(filepath=str(W / "seq" / "s_0001.vdb"), directory=str(W / "seq") + "/",
                                 files=files)
    vobj = bpy.context.active_object
    R["blender_datablock"] = [vobj.data.is_sequence, vobj.data.frame_start, vobj.data.frame_offset,
                              vobj.data.frame_duration]
    hobj = api.from_volume_object(vobj)
    agree, disagree = 0, []
    for mode in sequence.MODES:
        for start, offset in ((1, 0), (3, 1), (-2, 0)):
            vobj.data.sequence_mode, vobj.data.frame_start, vobj.data.frame_offset = mode, start, offset
            for f in range(-3, 14):
                scene.frame_set(f)
                ev = vobj.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
                shown = ev.grids.frame_filepath if ev.grids.frame != 2147483647 and ev.grids.frame_filepath else None
                blender_file = shown and bpy.path.abspath(shown)
                ours = hscene.source_path(hobj, f)
                ours = ours if ours is not None and os.path.isfile(ours) else None   # Blender shows a missing file as none
                same = (blender_file is None and ours is None) or (
                    blender_file is not None and ours is not None
                    and bpy.path.basename(blender_file) == bpy.path.basename(ours))
                if same:
                    agree += 1
                else:
                    disagree.append([mode, start, offset, f, blender_file, ours])
    R["modes_agree"], R["modes_disagree"] = agree, disagree[:5]

    # 3. The next frame is read (and indexed) while this one renders.
    vobj.data.sequence_mode, vobj.data.frame_start, vobj.data.frame_offset = "CLIP", 1, 0
    setup_render(scene)
    vobj.hide_render = True
    scene.frame_set(1)
    still(W / "ahead_1.exr")
    key2 = hscene.cache_key(hobj, 2)
    R["ahead_pending"] = key2 in _boot.sub("job").READ_AHEAD.pending() or hscene.data_cache().peek_volume(key2) is not None
    scene.frame_set(2)
    still(W / "ahead_2.exr")
    R["ahead_taken"] = key2 not in _boot.sub("job").READ_AHEAD.pending() and hscene.data_cache().peek_volume(key2) is not None
    R["ahead_index"] = hscene.data_cache().peek_index(key2, hobj.hyvol.method) is not None

    # 4. A file missing from the cache: nothing shows at that frame, the render goes on.
    vobj.data.frame_offset = 1           # frame 4 shows s_0005.vdb, which does not exist
    scene.frame_set(4)
    err = _boot.error_of(lambda: still(W / "missing.exr"))
    R["missing_frame"] = [err, float(_boot.rgba_of(_boot.read_exr(W / "missing.exr"))[..., 3].max()) if err is None else None]

    # 5. The memory budget of the preferences: a VDB past it is refused before it is read.
    prefs = bpy.context.preferences.addons[_boot.ADDON].preferences
    prefs.max_memory_mib = 1
    scene = _boot.new_scene()
    before = len(bpy.data.objects)
    err = _boot.error_of(lambda: bpy.ops.hyvol.import_vdb(filepath=str(_boot.DATA / "smoke.vdb")))
    R["budget_refusal"] = [err, len(bpy.data.objects) - before]
    prefs.max_memory_mib = 0
    R["budget_after"] = _boot.error_of(lambda: bpy.ops.hyvol.import_vdb(filepath=str(_boot.DATA / "smoke.vdb")))

    # 6. The importer: several numbered files selected play as a sequence; one file does not.
    scene = _boot.new_scene()
    bpy.ops.hyvol.import_vdb(filepath=str(W / "seq" / "s_0002.vdb"), directory=str(W / "seq") + "/",
                             files=[{"name": "s_0002.vdb"}, {"name": "s_0003.vdb"}])
    d = bpy.context.active_object.hyvol.source_file
    R["importer_sequence"] = [d.is_sequence, d.frame_start, d.frame_offset, d.frame_duration]
    bpy.ops.hyvol.import_vdb(filepath=str(W / "seq" / "s_0002.vdb"))
    R["importer_single"] = bpy.context.active_object.hyvol.source_file.is_sequence

    # 7. A rotating VDB transform places the object as OpenVDB places the grid.
    ov = _boot.openvdb_module()
    g = ov.FloatGrid()
    g.name = "density"
    for ijk in ((2, 3, 4), (6, 3, 4), (2, 5, 7)):
        g.getAccessor().setValueOn(ijk, 1.0)
    xf = ov.createLinearTransform(voxelSize=0.25)
    xf.postRotate(0.6, ov.Axis.Y)
    xf.postTranslate((1.0, -2.0, 0.5))
    g.transform = xf
    ov.write(str(W / "turned.vdb"), grids=[g])
    turned = api.add_volume(str(W / "turned.vdb"))
    bpy.context.view_layer.update()
    m = np.array(turned.matrix_world)
    worst = 0.0
    # where this Blender draws the cell of voxel i: [i, i + 1] before 5.0, [i - 0.5, i + 0.5] after
    start = 0.0 if bpy.app.version < (5, 0) else -0.5
    for corner in ((2, 3, 4), (7, 3, 4), (2, 6, 4), (2, 3, 8), (7, 6, 8)):
        local = (np.array(corner, float) - (2, 3, 4)) * 0.25
        want = np.array(xf.indexToWorld(tuple(float(c) + start for c in corner)))
        worst = max(worst, float(np.abs((m @ np.r_[local, 1.0])[:3] - want).max()))
    R["rotated_corner_error"] = worst
    del g
