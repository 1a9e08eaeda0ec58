"""The viewport's pictures, rendered off the draw callback (no bpy here).

Blender calls ``view_draw`` on its UI thread, so a frame rendered there freezes the UI for
as long as the frame takes (a cold one reads the volume and builds its index first). As
Cycles does, the engine only hands each new view to a worker thread and draws the newest
picture the worker has finished; while work remains it asks Blender to draw again.

A view renders in passes, coarse pixels first (each ``f`` x ``f`` pixels one ray, ``f``
picked so the pass takes about ``COARSE_MS``; none where the full picture is that fast),
then the full picture, which is the exact one: the coarse pass only bridges the wait. A newer view cancels the frame in flight between bands of rows
of its full pass, so orbiting never queues work behind stale views, while each view's
coarse pass runs to its end, so the picture follows the orbit.
"""
from __future__ import annotations

import dataclasses
import math
import os
import threading
import time

import numpy as np
import hyvol

from . import camera as hcamera, frame
from .frame import Cancelled

#: The coarse pass's pixel size before any full picture was timed.
FIRST_COARSE = 4
#: What a coarse pass may take: its pixel size is picked from the last full pass's time so the
#: first picture of a new view comes within about one UI frame.
COARSE_MS = 8.0
MAX_COARSE = 16
#: Rows per engine call in the full pass: how long a newer view waits for the one in flight.
BAND_ROWS = 32


@dataclasses.dataclass
class Picture:
    key: object          # the view it shows (what ``submit`` was given)
    rgba: object         # (h, w, 4) float32, premultiplied, contiguous, row 0 on top
    factor: int          # pixel size: 1 for the full picture
    ms: float            # time from ``submit`` to this picture


class ViewportWorker:
    """Renders the newest view on its own thread.

    ``render(request, factor, cancelled)`` returns the pixels of ``request`` at ``1/factor``
    of its size, calling ``cancelled()`` between bands and raising ``Cancelled`` when it
    answers True (frame.Cancelled: frame.render raises it so). Errors reach the
    drawing thread through ``take_error``, never as a traceback on the worker.
    """

    def __init__(self, render):
        self._render = render
        self._full_ms = None          # how long the last full pass took
        self._cv = threading.Condition()
        self._serial = 0              # bumped by every submit: older work is stale
        self._pending = None          # (serial, key, request, submitted at)
        self._working = False
        self._closed = False
        self._picture: Picture | None = None
        self._error: BaseException | None = None
        self.frames = {"started": 0, "cancelled": 0, "finished": 0}
        self._thread = threading.Thread(target=self._run, name="hyvol-viewport", daemon=True)
        self._thread.start()

    # ----- the drawing thread's side -----------------------------------------------------
    def submit(self, key, request) -> None:
        """Render ``request`` (showing view ``key``) next; a frame in flight is cancelled."""
        with self._cv:
            self._serial += 1
            self._pending = (self._serial, key, request, time.perf_counter())
            self._cv.notify()

    def cancel(self) -> None:
        """Drop the pending view and stop the one in flight (its picture stays drawable)."""
        with self._cv:
            self._serial += 1
            self._pending = None

    def picture(self) -> Picture | None:
        """The newest finished picture (of the latest view, or of an older one while the
        latest renders)."""
        return self._picture

    def take_error(self) -> BaseException | None:
        with self._cv:
            err, self._error = self._error, None
        return err

    @property
    def busy(self) -> bool:
        """Work remains for the latest view (draw again soon to show it)."""
        with self._cv:
            return self._working or self._pending is not None

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the worker is idle (for scripts and tests); False on timeout."""
        end = None if timeout is None else time.perf_counter() + timeout
        with self._cv:
            while self._working or self._pending is not None:
                left = None if end is None else end - time.perf_counter()
                if left is not None and left <= 0:
                    return False
                self._cv.wait(left)
        return True

    def close(self, timeout: float = 5.0) -> None:
        with self._cv:
            self._closed = True
            self._serial += 1
            self._pending = None
            self._cv.notify_all()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout)

    # ----- the worker's side -------------------------------------------------------------
    def _run(self):
        while True:
            with self._cv:
                while self._pending is None and not self._closed:
                    self._cv.wait()
                if self._closed:
                    return
                serial, key, request, t0 = self._pending
                self._pending = None
                self._working = True
            try:
                self._render_view(serial, key, request, t0)
            finally:
                with self._cv:
                    self._working = False
                    self._cv.notify_all()

    def passes(self) -> tuple:
        """Pixel sizes of the next view's passes, coarse to full."""
        if self._full_ms is None:
            return (FIRST_COARSE, 1)
        f = math.ceil(math.sqrt(self._full_ms / COARSE_MS))
        return (1,) if f <= 1 else (min(MAX_COARSE, f), 1)

    def _render_view(self, serial, key, request, t0):
        stale = lambda: self._serial != serial
        self.frames["started"] += 1
        for i, factor in enumerate(self.passes()):
            t_pass = time.perf_counter()
            if i and stale():
                break
            try:
                # The first, coarse pass is never cancelled: it is what keeps the picture
                # moving while the view changes every UI frame.
                rgba = self._render(request, factor, (lambda: False) if i == 0 else stale)
            except Cancelled:
                break
            except Exception as e:       # shown on the drawing thread, which reports it
                with self._cv:
                    if not stale():
                        self._error = e
                return
            now = time.perf_counter()
            if factor == 1:
                self._full_ms = (now - t_pass) * 1e3
            self._picture = Picture(key, rgba, factor, (now - t0) * 1e3)
        else:
            self.frames["finished"] += 1
            return
        self.frames["cancelled"] += 1


@dataclasses.dataclass(eq=False)
class ViewRequest:
    """One viewport view as plain data: what the worker renders without touching Blender."""
    jobs: list
    view_matrix: np.ndarray
    window_matrix: np.ndarray
    is_perspective: bool
    width: int
    height: int
    background: tuple | None      # the world colour under the volume; None for a transparent film

    def fingerprint(self) -> tuple:
        """Everything the picture depends on: equal fingerprints, equal pictures."""
        jobs = tuple((j.key, j.matrix_world.tobytes(), j.tf.fingerprint(), j.method, j.filter, j.backend,
                      j.step, j.ert) for j in self.jobs)
        return (jobs, self.view_matrix.tobytes(), self.window_matrix.tobytes(), self.is_perspective,
                self.width, self.height, self.background)


def view_pixels(req: ViewRequest, factor: int = 1, cancelled=None) -> np.ndarray:
    """The view at ``1/factor`` of its size (premultiplied RGBA, row 0 on top, contiguous
    float32: the texture's data as it is), on any thread."""
    w, h = max(1, -(-req.width // factor)), max(1, -(-req.height // factor))
    if req.jobs:
        cam = hcamera.view_camera(req.view_matrix, req.window_matrix, w, h, None, req.is_perspective)
        # The full pass stops between bands (and inside a cold read or index build) for a newer
        # view. On the card a whole frame takes about a millisecond, less than a band's own
        # overhead on the host, so it goes in one call there.
        banded = factor == 1 and any(j.backend != "cuda" for j in req.jobs)
        with hyvol.progress.watch(cancelled=cancelled), hyvol.cpu_threads(max(1, (os.cpu_count() or 1) - 1)):
            rgba, _, _ = frame.render(req.jobs, cam, bands=BAND_ROWS if banded else False)
    else:
        rgba = np.zeros((h, w, 4), np.float32)
    if req.background is not None:
        rgba = frame.over_background(rgba, req.background)
    return np.ascontiguousarray(rgba, dtype=np.float32)
