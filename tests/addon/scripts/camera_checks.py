"""Scene cameras and viewports carried into volume space, checked against Blender's projection.

For each configuration, points are projected by Blender (``world_to_camera_view``) and by
the hyvol Camera the add-on makes (its image-plane mapping, the one the renderers use)
from the same points in the placement's space (the scaled volume's); the largest
difference in normalised frame coordinates is recorded. Placements: identity, a uniform
scale, a non-uniform scale, and a mirror.
"""
import math

import bpy
import mathutils
import numpy as np
from bpy_extras.object_utils import world_to_camera_view

import _boot

_boot.enable()
hcam = _boot.sub("camera")
from hyvol.errors import CameraError  # noqa: E402

R = _boot.RESULT
rng = np.random.default_rng(3)


def project(camera, p_vol):
    """Normalised frame coordinates (x right, y up, origin bottom-left) of volume-space points."""
    u, v, w = camera.frame
    d = p_vol - np.asarray(camera.eye)
    if camera.projection == "perspective":
        a, b = (d @ u) / (d @ w), (d @ v) / (d @ w)
    else:
        a, b = d @ u, d @ v
    pl = camera.plane()
    px, py = (a - pl["ox"]) / pl["sx"], (b - pl["oy"]) / pl["sy"]
    return np.stack([px / camera.width, 1.0 - py / camera.height], axis=1)


def blender_project(scene, cam_obj, pts_world):
    return np.array([tuple(world_to_camera_view(scene, cam_obj, mathutils.Vector(p)))[:2] for p in pts_world])


def points_in_view(cam_obj, n=40):
    # Points spread in front of the camera, inside and around its view.
    m = np.array(cam_obj.matrix_world)
    local = np.stack([rng.uniform(-1.2, 1.2, n), rng.uniform(-1.2, 1.2, n), -rng.uniform(2.0, 8.0, n)], axis=1)
    return (m[:3, :3] @ local.T).T + m[:3, 3]


scene = _boot.new_scene()
cam_obj = _boot.add_camera(scene, location=(0.4, -5.0, 1.1), rotation=(math.radians(80), 0.1, math.radians(8)))
vol_obj = bpy.data.objects.new("Vol", None)
scene.collection.objects.link(vol_obj)

moved = mathutils.Matrix.Translation((1.5, -0.5, 2.0)) @ mathutils.Euler((0.3, -0.7, 1.1)).to_matrix().to_4x4()
matrices = {
    "identity": mathutils.Matrix.Identity(4),
    "placed": moved @ mathutils.Matrix.Scale(0.02, 4),
    "stretched": moved @ mathutils.Matrix.Diagonal((0.02, 0.05, 0.01, 1.0)),
    "mirrored": moved @ mathutils.Matrix.Diagonal((-0.03, 0.02, 0.02, 1.0)),
}
configs = []
for persp in ("PERSP", "ORTHO"):
    for fit in ("AUTO", "HORIZONTAL", "VERTICAL"):
        for res in ((64, 48, 100), (48, 80, 50)):
            for shift in ((0.0, 0.0), (0.13, -0.21)):
                configs.append((persp, fit, res, shift))

errors = {}
view_errors = {}
for mname, m in matrices.items():
    vol_obj.matrix_world = m
    bpy.context.view_layer.update()
    to_local = hcam.placement(vol_obj.matrix_world).to_local
    for persp, fit, (W, H, pct), shift in configs:
        c = cam_obj.data
        c.type, c.sensor_fit, c.lens, c.sensor_width, c.sensor_height = persp, fit, 42.0, 36.0, 20.0
        c.ortho_scale = 3.2
        c.shift_x, c.shift_y = shift
        r = scene.render
        r.resolution_x, r.resolution_y, r.resolution_percentage = W, H, pct
        bpy.context.view_layer.update()
        pts = points_in_view(cam_obj)
        want = blender_project(scene, cam_obj, pts)
        pv = (to_local[:3, :3] @ pts.T).T + to_local[:3, 3]
        key = f"{mname}/{persp}/{fit}/{W}x{H}@{pct}/{shift}"
        camera = hcam.scene_camera(scene, cam_obj, vol_obj.matrix_world)
        errors[key] = float(np.abs(project(camera, pv) - want).max())
        # The viewport path: the same camera given as view and projection matrices.
        w, h = hcam.frame_size(r)
        proj = cam_obj.calc_matrix_camera(bpy.context.evaluated_depsgraph_get(), x=w, y=h)
        vcam = hcam.view_camera(cam_obj.matrix_world.inverted(), proj, w, h, vol_obj.matrix_world,
                                persp == "PERSP")
        view_errors[key] = float(np.abs(project(vcam, pv) - want).max())
R["errors"] = errors
R["view_errors"] = view_errors

# Render size and border.
r = scene.render
r.resolution_x, r.resolution_y, r.resolution_percentage = 40, 30, 50
r.use_border = True
r.border_min_x, r.border_max_x, r.border_min_y, r.border_max_y = 0.25, 0.75, 0.3, 0.8
camera = hcam.scene_camera(scene, cam_obj, vol_obj.matrix_world)
R["size"] = [camera.width, camera.height]
R["crop"] = list(camera.crop)
r.border_min_x, r.border_max_x, r.border_min_y, r.border_max_y = 0.0, 1.0, 0.0, 1.0
R["full_border_crop"] = hcam.scene_camera(scene, cam_obj, vol_obj.matrix_world).crop
r.use_border = False


def error_text(fn):
    try:
        fn()
    except CameraError as e:
        return str(e)
    return None


# A rotated child of a non-uniformly scaled parent is sheared; a zero scale is degenerate.
parent = bpy.data.objects.new("Parent", None)
scene.collection.objects.link(parent)
parent.scale = (1.0, 3.0, 1.0)
vol_obj.parent = parent
vol_obj.matrix_basis = mathutils.Euler((0.0, 0.0, 0.6)).to_matrix().to_4x4()
bpy.context.view_layer.update()
R["sheared"] = error_text(lambda: hcam.scene_camera(scene, cam_obj, vol_obj.matrix_world))
vol_obj.parent = None
vol_obj.matrix_world = mathutils.Matrix.Diagonal((1.0, 0.0, 1.0, 1.0))
R["degenerate"] = error_text(lambda: hcam.scene_camera(scene, cam_obj, vol_obj.matrix_world))
vol_obj.matrix_world = mathutils.Matrix.Identity(4)
R["no_camera"] = error_text(lambda: hcam.scene_camera(scene, None, vol_obj.matrix_world))
r.pixel_aspect_x = 2.0
R["pixel_aspect"] = error_text(lambda: hcam.scene_camera(scene, cam_obj, vol_obj.matrix_world))
