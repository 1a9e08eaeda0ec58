"""One frame of the scene's hyvol volumes as linear float pixels (no bpy, no drawing).

The F12 render, the viewport and the tests share this path; only how the pixels are
shown differs (render passes or a GPU texture), so background tests check it directly.
It works from jobs (job.VolumeJob) read from Blender beforehand, so it runs on any thread.
"""
from __future__ import annotations

import numpy as np
import hyvol

from . import camera as hcam, job as hjob

# Rows per engine call in a final render: progress and cancellation between bands. Each
# pixel samples through its centre in the full image, so bands join seamlessly.
BAND_ROWS = 64

LAST_STATS: dict = {}   # object full name -> stats of its last render


Cancelled = hyvol.errors.Cancelled


def _placed(jobs, eye_world):
    """``(job, world matrix)`` nearest the camera first (their box centres), for front-to-back
    compositing."""
    out = []
    for j in jobs:
        m = hjob.world_matrix(j)
        c = m @ np.r_[0.5 * np.asarray(hjob.volume(j).extent), 1.0]
        out.append((float(np.linalg.norm(c[:3] - eye_world)), j, m))
    out.sort(key=lambda t: t[0])
    return [(j, m) for _, j, m in out]


def render(jobs, camera: hyvol.Camera, bands: bool = False):
    """Render hyvol volumes and composite them front to back.

    ``jobs`` are volume jobs, one per object instance (the depsgraph's object instances: an
    object, its collection instances, geometry-node instances); ``camera`` is in world space
    (camera.scene_camera / view_camera without a matrix) and is carried into each placement's
    space, whose scale folds into the renderer's spacing. Returns premultiplied linear RGBA
    ``(h, w, 4)`` float32 with row 0 on top, the per-pixel sample counts ``(h, w)`` and the
    stats of each volume.

    Progress and cancellation go to this thread's ``hyvol.progress`` watch: each volume's
    reading comes first (the first 30 %), then each volume's index and bands in turn
    (both done at once when cached; ``Cancelled`` is raised between bands).
    """
    task = hyvol.progress.current()
    rgba = samples = None
    stats = {}
    n = max(1, len(jobs))
    share = lambda i, a, b: (0.3 + 0.7 * (i + a) / n, 0.3 + 0.7 * (i + b) / n)
    with task.span(0.0, 0.3, "reading"):
        placed = _placed(jobs, np.asarray(camera.eye, dtype=np.float64))
    for i, (j, matrix) in enumerate(placed):
        cam = hcam.in_placement(camera, matrix)
        with task.span(*share(i, 0.0, 0.4), "building the index"):
            r = hjob.renderer(j)
        spacing = np.asarray(hjob.volume(j).spacing) * hcam.placement(matrix).scale
        # Renderers are shared (F12, the viewport, operators): one TF and one placement for
        # every band of this frame, whatever another thread asks of the renderer meanwhile.
        with r.lock, task.span(*share(i, 0.4, 1.0), "rendering"):
            r.set_tf(j.tf)
            r.set_spacing(spacing)
            img, cnt, st = _render_one(r, cam, j.step, j.ert, bands, task)
        if rgba is None:
            rgba, samples = img, cnt
        else:
            rgba = rgba + (1.0 - rgba[..., 3:4]) * img   # the nearer volume lies over the farther one
            samples = samples + cnt
        stats[j.name] = st
        LAST_STATS[j.name] = st
    return rgba, samples, stats


def _render_one(r, cam, step_voxels, ert, bands, task):
    x0, y0, x1, y1 = cam.window
    step = (BAND_ROWS if bands is True else int(bands)) if bands else (y1 - y0)
    parts, counts, stats = [], [], None
    for y in range(y0, y1, step):
        task.check()
        band = hyvol.Camera.from_dict({**cam.to_dict(), "crop": [x0, y, x1, min(y + step, y1)]})
        with task.span((y - y0) / (y1 - y0), (min(y + step, y1) - y0) / (y1 - y0)):
            img, st, cnt = r.render(band, step=step_voxels, ert=ert, counters=True)
        parts.append(np.asarray(img, dtype=np.float32))
        counts.append(np.asarray(cnt["samples"]))
        stats = st if stats is None else _merge(stats, st)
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
