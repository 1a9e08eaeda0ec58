"""One frame of the scene's hyvol volumes as linear float pixels (no drawing, no render result).

The F12 render, the viewport and the tests share this path; only how the pixels are
shown differs (render passes or a GPU texture), so background tests check it directly.
"""
from __future__ import annotations

import numpy as np
import hyvol

from . import camera as hcam, scene as hscene

# Rows per engine call in a final render: progress and cancellation between bands. Each
# pixel samples through its centre in the full image, so bands join seamlessly.
BAND_ROWS = 64

LAST_STATS: dict = {}   # object name -> stats of its last render


class Cancelled(Exception):
    pass


def _order(items, eye_world, frame):
    """Volumes nearest the camera first (their box centres), for front-to-back compositing."""
    def dist(item):
        obj, matrix = item
        c = np.array(matrix, dtype=np.float64) @ np.r_[0.5 * np.asarray(hscene.volume(obj, frame).extent), 1.0]
        return float(np.linalg.norm(c[:3] - eye_world))
    return sorted(items, key=dist)


def render(items, camera_for, eye_world, backend: str, bands: bool = False, progress=None, cancelled=None,
           frame=None):
    """Render hyvol volumes and composite them front to back.

    ``items`` are ``(object, world matrix)`` pairs, one per instance (the depsgraph's
    object instances: an object, its collection instances, geometry-node instances).
    ``camera_for(matrix_world)`` gives the hyvol Camera in that placement's space; the
    placement's scale folds into the renderer's spacing. ``backend`` is ``cuda`` or
    ``cpu``. Returns premultiplied linear RGBA ``(h, w, 4)`` float32 with row 0 on top,
    the per-pixel sample counts ``(h, w)`` and the stats of each volume. ``frame`` picks
    each sequence's file (default: the scene's current frame).
    """
    rgba = samples = None
    stats = {}
    items = _order(items, np.asarray(eye_world, dtype=np.float64), frame)
    for i, (obj, matrix) in enumerate(items):
        orig = getattr(obj, "original", obj)
        s = orig.hyvol
        cam = camera_for(matrix)
        tf = hscene.transfer_function(orig)
        r = hscene.renderer(orig, tf, backend, frame)
        # Renderers are shared (F12, the viewport, operators): one TF and one placement for
        # every band of this frame, whatever another thread asks of the renderer meanwhile.
        with r.lock:
            r.set_tf(tf)
            r.set_spacing(np.asarray(hscene.volume(orig, frame).spacing) * hcam.placement(matrix).scale)
            img, cnt, st = _render_one(r, cam, s.step, s.ert, bands, progress, cancelled, i, len(items))
        if rgba is None:
            rgba, samples = img, cnt
        else:
            rgba = rgba + (1.0 - rgba[..., 3:4]) * img   # the nearer volume lies over the farther one
            samples = samples + cnt
        stats[orig.name] = st
        LAST_STATS[orig.name] = st
    return rgba, samples, stats


def _render_one(r, cam, step_voxels, ert, bands, progress, cancelled, i, n):
    x0, y0, x1, y1 = cam.window
    step = BAND_ROWS if bands else (y1 - y0)
    parts, counts, stats = [], [], None
    for y in range(y0, y1, step):
        if cancelled is not None and cancelled():
            raise Cancelled()
        band = hyvol.Camera.from_dict({**cam.to_dict(), "crop": [x0, y, x1, min(y + step, y1)]})
        img, st, cnt = r.render(band, step=step_voxels, ert=ert, counters=True)
        parts.append(np.asarray(img, dtype=np.float32))
        counts.append(np.asarray(cnt["samples"]))
        stats = st if stats is None else _merge(stats, st)
        if progress is not None:
            progress((i + (min(y + step, y1) - y0) / (y1 - y0)) / n)
    stats = {**stats, "width": x1 - x0, "height": y1 - y0}
    return np.concatenate(parts, axis=0), np.concatenate(counts, axis=0), stats


def _merge(a: dict, b: dict) -> dict:
    out = dict(a)
    for k in ("samples", "steps", "render_ms"):
        if k in a and k in b:
            out[k] = a[k] + b[k]
    return out


def over_background(rgba: np.ndarray, color) -> np.ndarray:
    """Premultiplied pixels over an opaque background colour."""
    out = rgba.copy()
    out[..., :3] += (1.0 - rgba[..., 3:4]) * np.asarray(color, dtype=np.float32)[:3]
    out[..., 3] = 1.0
    return out
