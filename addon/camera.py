"""Blender cameras and viewports as hyvol cameras in a volume object's space.

A hyvol volume object's world matrix maps volume space into the scene, so a camera is
carried into volume space through its inverse. That keeps angles only when the matrix is
a rotation, translation and uniform scale; other matrices are refused with a clear error.
Blender's conventions followed here (as in its camera view-plane code): the sensor fits
the larger image side under AUTO; the fitted side spans ``sensor / lens`` (perspective) or
``ortho_scale`` (orthographic) and is the unit of lens shift; a render border is
``int(border * size)`` pixels from the bottom-left.
"""
from __future__ import annotations

import math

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


def _similarity(matrix_world) -> tuple[np.ndarray, float]:
    """The inverse of a volume object's world matrix and its uniform scale, or an error."""
    m = np.array(matrix_world, dtype=np.float64)
    if not np.allclose(m[3], (0, 0, 0, 1)):
        raise CameraError("the volume object's world matrix is projective")
    a = m[:3, :3]
    det = float(np.linalg.det(a))
    if not det > 0:
        raise CameraError("the volume object's world matrix is mirrored or degenerate (negative or zero scale)")
    s = det ** (1.0 / 3.0)
    if not np.allclose(a.T @ a, (s * s) * np.eye(3), rtol=0.0, atol=1e-5 * s * s):
        raise CameraError("the volume object must have a uniform scale and no shear to be rendered "
                          "(apply the scale to the volume's spacing instead)")
    return np.linalg.inv(m), s


def _to_volume(eye, forward, up, matrix_world):
    inv, s = _similarity(matrix_world)
    eye_v = inv[:3, :3] @ np.asarray(eye, np.float64) + inv[:3, 3]
    fwd = inv[:3, :3] @ np.asarray(forward, np.float64)
    up_v = inv[:3, :3] @ np.asarray(up, np.float64)
    fwd /= np.linalg.norm(fwd)
    return eye_v, eye_v + fwd, up_v / np.linalg.norm(up_v), s


def scene_camera(scene, cam_obj, matrix_world) -> hyvol.Camera:
    """The scene camera ``cam_obj`` as seen from a volume object with world matrix ``matrix_world``."""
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
    eye, center, up, s = _to_volume(cw[:3, 3], -rot[:, 2], rot[:, 1], matrix_world)
    # Half of the fitted side on the image plane (at distance 1 for perspective).
    if cam.type == "PERSP":
        sensor = cam.sensor_height if cam.sensor_fit == "VERTICAL" else cam.sensor_width
        half_fit = sensor / (2.0 * cam.lens)
    else:
        half_fit = cam.ortho_scale / 2.0 / s
    half_h = half_fit * H / fitted
    half_max = half_fit * max(W, H) / fitted
    shift = (cam.shift_x * half_fit / half_max, cam.shift_y * half_fit / half_max)
    kw = dict(eye=tuple(eye), center=tuple(center), up=tuple(up), width=W, height=H,
              shift=shift, crop=border_crop(render, W, H))
    if cam.type == "PERSP":
        return hyvol.Camera(projection="perspective", fovy_deg=math.degrees(2 * math.atan(half_h)), **kw)
    return hyvol.Camera(projection="orthographic", ortho_height=2 * half_h, **kw)


def view_camera(view_matrix, window_matrix, width: int, height: int, matrix_world,
                is_perspective: bool) -> hyvol.Camera:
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
    eye, center, up, s = _to_volume(eye_w, -rot[:, 2], rot[:, 1], matrix_world)
    kw = dict(eye=tuple(eye), center=tuple(center), up=tuple(up), width=int(width), height=int(height),
              shift=(cx / side, cy / side))
    if is_perspective:
        return hyvol.Camera(projection="perspective", fovy_deg=math.degrees(2 * math.atan(half_h)), **kw)
    return hyvol.Camera(projection="orthographic", ortho_height=2 * half_h / s, **kw)
