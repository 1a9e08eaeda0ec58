"""Blender cameras and viewports as hyvol cameras in a volume object's space.

A hyvol volume object's world matrix places volume space in the scene: a scale along the
volume's own axes, then a rotation (a reflection too, for a mirrored object) and a
translation. The scale folds into the voxel spacing (``Placement.scale``; the renderer
takes ``spacing * scale``), so a scaled object renders exactly as the same volume with
that spacing; the camera is carried into the rest of the placement's frame by its rigid
inverse, which keeps lengths and angles. A mirrored placement makes the camera's frame
left-handed there, which the engine's camera takes as ``mirror``. Shear (a rotated child of
a non-uniformly scaled parent) has no spacing to fold into and is refused in one line.
Blender's conventions followed here (as in its camera view-plane code): the sensor fits
the larger image side under AUTO; the fitted side spans ``sensor / lens`` (perspective) or
``ortho_scale`` (orthographic) and is the unit of lens shift; a render border is
``int(border * size)`` pixels from the bottom-left.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import hyvol
from hyvol.errors import CameraError


def frame_size(render) -> tuple[int, int]:
    """Rendered pixels ``(W, H)`` after the resolution percentage."""
    pct = render.resolution_percentage
    return int(render.resolution_x * pct / 100), int(render.resolution_y * pct / 100)


def border_crop(render, width: int, height: int):
    """The render border as the engine's crop ``[x0, y0, x1, y1]`` (row 0 on top), or None."""
    if not render.use_border:
        return None
    f32 = np.float32
    x0 = int(f32(render.border_min_x) * f32(width))
    x1 = int(f32(render.border_max_x) * f32(width))
    y0 = int(f32(render.border_min_y) * f32(height))
    y1 = int(f32(render.border_max_y) * f32(height))
    if x1 <= x0 or y1 <= y0:
        raise CameraError("the render border is empty")
    if (x0, y0, x1, y1) == (0, 0, width, height):
        return None
    return [x0, height - y1, x1, height - y0]


@dataclass
class Placement:
    """A volume object's world matrix taken apart: ``world = rigid @ diag(scale) @ volume``."""
    to_local: np.ndarray   # (4, 4) the inverse of ``rigid``: world -> the scaled volume's space
    scale: np.ndarray      # (3,) positive scale along the volume's x, y, z (folds into the spacing)
    mirrored: bool         # ``rigid`` is a reflection


def placement(matrix_world) -> Placement:
    """The placement of a volume object with world matrix ``matrix_world``, or a CameraError."""
    m = np.array(matrix_world, dtype=np.float64)
    if not np.allclose(m[3], (0, 0, 0, 1)):
        raise CameraError("the volume object's world matrix is projective")
    a = m[:3, :3]
    scale = np.linalg.norm(a, axis=0)
    if not np.all(np.isfinite(scale)) or not scale.min() > 1e-12 * max(scale.max(), 1e-300):
        raise CameraError("the volume object's world matrix is degenerate (a zero scale)")
    rot = a / scale
    if not np.allclose(rot.T @ rot, np.eye(3), rtol=0.0, atol=1e-5):
        raise CameraError("the volume object is sheared (a rotated child of a non-uniformly scaled parent): "
                          "apply the parent's scale or clear the parent, keeping the transform")
    to_local = np.eye(4)
    to_local[:3, :3] = rot.T
    to_local[:3, 3] = -rot.T @ m[:3, 3]
    return Placement(to_local, scale, bool(np.linalg.det(rot) < 0))


def _to_volume(eye, forward, up, place: Placement):
    r, t = place.to_local[:3, :3], place.to_local[:3, 3]
    eye_v = r @ np.asarray(eye, np.float64) + t
    fwd = r @ np.asarray(forward, np.float64)
    up_v = r @ np.asarray(up, np.float64)
    fwd /= np.linalg.norm(fwd)
    return eye_v, eye_v + fwd, up_v / np.linalg.norm(up_v)


def in_placement(camera: hyvol.Camera, matrix_world) -> hyvol.Camera:
    """A world-space camera (``scene_camera`` or ``view_camera`` without a matrix) as seen
    from a volume object with world matrix ``matrix_world``."""
    place = placement(matrix_world)
    eye = np.asarray(camera.eye, np.float64)
    eye, center, up = _to_volume(eye, np.asarray(camera.center, np.float64) - eye, camera.up, place)
    d = camera.to_dict()
    d.update(eye=list(eye), center=list(center), up=list(up), mirror=place.mirrored)
    return hyvol.Camera.from_dict(d)


def scene_camera(scene, cam_obj, matrix_world=None) -> hyvol.Camera:
    """The scene camera ``cam_obj`` as seen from a volume object with world matrix
    ``matrix_world`` (in world space without one)."""
    if cam_obj is None:
        raise CameraError("the scene has no camera")
    if cam_obj.type != "CAMERA":
        raise CameraError(f"the scene camera {cam_obj.name!r} is not a camera object")
    cam, render = cam_obj.data, scene.render
    if cam.type not in ("PERSP", "ORTHO"):
        raise CameraError(f"camera type {cam.type} is not supported (use perspective or orthographic)")
    if render.pixel_aspect_x != render.pixel_aspect_y:
        raise CameraError("non-square pixel aspect is not supported")
    W, H = frame_size(render)
    if W < 1 or H < 1:
        raise CameraError(f"the render size {W}x{H} is empty")
    fit = cam.sensor_fit
    if fit == "AUTO":
        fit = "HORIZONTAL" if W >= H else "VERTICAL"
    fitted = W if fit == "HORIZONTAL" else H
    cw = np.array(cam_obj.matrix_world, dtype=np.float64)
    rot = cw[:3, :3] / np.linalg.norm(cw[:3, :3], axis=0)
    place = placement(np.eye(4) if matrix_world is None else matrix_world)
    eye, center, up = _to_volume(cw[:3, 3], -rot[:, 2], rot[:, 1], place)
    # Half of the fitted side on the image plane (at distance 1 for perspective).
    if cam.type == "PERSP":
        sensor = cam.sensor_height if cam.sensor_fit == "VERTICAL" else cam.sensor_width
        half_fit = sensor / (2.0 * cam.lens)
    else:
        half_fit = cam.ortho_scale / 2.0
    half_h = half_fit * H / fitted
    half_max = half_fit * max(W, H) / fitted
    shift = (cam.shift_x * half_fit / half_max, cam.shift_y * half_fit / half_max)
    kw = dict(eye=tuple(eye), center=tuple(center), up=tuple(up), width=W, height=H,
              shift=shift, crop=border_crop(render, W, H), mirror=place.mirrored)
    if cam.type == "PERSP":
        return hyvol.Camera(projection="perspective", fovy_deg=math.degrees(2 * math.atan(half_h)), **kw)
    return hyvol.Camera(projection="orthographic", ortho_height=2 * half_h, **kw)


def view_camera(view_matrix, window_matrix, width: int, height: int, matrix_world=None,
                is_perspective: bool = True) -> hyvol.Camera:
    """A viewport (world-to-view and projection matrices) as a camera in volume space.

    The projection's off-centre terms become lens shift, so the camera view of a viewport
    with its zoom and pan maps like any other.
    """
    v = np.array(view_matrix, dtype=np.float64)
    p = np.array(window_matrix, dtype=np.float64)
    cam_to_world = np.linalg.inv(v)
    rot = cam_to_world[:3, :3] / np.linalg.norm(cam_to_world[:3, :3], axis=0)
    half_w, half_h = 1.0 / p[0, 0], 1.0 / p[1, 1]
    side = 2.0 * max(half_w, half_h)
    eye_w = cam_to_world[:3, 3]
    if is_perspective:
        cx, cy = p[0, 2] / p[0, 0], p[1, 2] / p[1, 1]
    else:
        cx, cy = -p[0, 3] / p[0, 0], -p[1, 3] / p[1, 1]
        # Parallel rays: start them far behind the view point so nothing in front of the
        # view plane is cut away (the image does not change).
        eye_w = eye_w + rot[:, 2] * (1.0 / abs(p[2, 2]))
    place = placement(np.eye(4) if matrix_world is None else matrix_world)
    eye, center, up = _to_volume(eye_w, -rot[:, 2], rot[:, 1], place)
    kw = dict(eye=tuple(eye), center=tuple(center), up=tuple(up), width=int(width), height=int(height),
              shift=(cx / side, cy / side), mirror=place.mirrored)
    if is_perspective:
        return hyvol.Camera(projection="perspective", fovy_deg=math.degrees(2 * math.atan(half_h)), **kw)
    return hyvol.Camera(projection="orthographic", ortho_height=2 * half_h, **kw)
