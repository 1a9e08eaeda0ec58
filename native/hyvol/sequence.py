"""Numbered volume files as an animation: one file per frame, as simulation caches are written.

A sequence is named by one of its files (``smoke_0012.vdb``: the last group of digits in the
file's stem is the frame number) or by a pattern (``smoke_####.vdb``: the last run of ``#``).
Numbers are written as Blender writes them: zero-padded to the width of the name
(``smoke_0003``), a minus sign ahead of the digits (``smoke_-0003``), wider when they need it
(``smoke_12345``).

Which file a Blender frame shows follows a Volume datablock's sequence settings
(``blender_file_number``). ``frames`` reads and indexes the next frame on a worker thread
while the caller renders the current one: the native index build and the renderers release
the GIL, so the two overlap.
"""
from __future__ import annotations

import os
import re
import threading
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from .errors import VolumeError

#: Sequence modes as Blender names them (``Volume.sequence_mode``).
MODES = ("CLIP", "EXTEND", "REPEAT", "PING_PONG")
_HASHES = re.compile(r"#+")
_DIGITS = re.compile(r"-?\d+")


@dataclass(frozen=True)
class Sequence:
    """Files ``head + number + tail``, the number zero-padded to ``width`` digits."""

    head: str
    width: int
    tail: str

    @classmethod
    def parse(cls, path) -> "Sequence | None":
        """The sequence ``path`` names, or None when its name holds no number and no ``#``."""
        text = os.fspath(path)
        folder, name = os.path.split(text)
        runs = list(_HASHES.finditer(name))
        if runs:
            m = runs[-1]
        else:
            stem = os.path.splitext(name)[0]
            groups = list(_DIGITS.finditer(stem))
            if not groups:
                return None
            m = groups[-1]
            if m.group().startswith("-") and m.start() > 0 and stem[m.start() - 1].isalnum():
                # "shot2-0005": the minus separates, it is no sign
                return cls(os.path.join(folder, name[:m.start() + 1]), len(m.group()) - 1, name[m.end():])
        width = len(m.group().lstrip("-"))
        return cls(os.path.join(folder, name[:m.start()]), width, name[m.end():])

    def path(self, number: int) -> str:
        n = int(number)
        return f"{self.head}{'-' if n < 0 else ''}{abs(n):0{self.width}d}{self.tail}"

    @property
    def pattern(self) -> str:
        return f"{self.head}{'#' * self.width}{self.tail}"

    def numbers(self) -> list[int]:
        """The frame numbers whose files exist, in order."""
        folder, head = os.path.split(self.head)
        try:
            names = os.listdir(folder or ".")
        except OSError:
            return []
        found = []
        for name in names:
            if not (name.startswith(head) and name.endswith(self.tail)) or len(name) <= len(head) + len(self.tail):
                continue
            middle = name[len(head):len(name) - len(self.tail)]
            if _DIGITS.fullmatch(middle) and os.path.basename(self.path(int(middle))) == name:
                found.append(int(middle))
        return sorted(found)

    def check(self, numbers) -> list[str]:
        """The files of ``numbers``, or a VolumeError naming the first missing one."""
        paths = [self.path(n) for n in numbers]
        missing = [p for p in paths if not os.path.isfile(p)]
        if missing:
            have = self.numbers()
            there = f"files {have[0]} to {have[-1]} exist" if have else "no file of it exists"
            more = f" and {len(missing) - 1} more" if len(missing) > 1 else ""
            raise VolumeError(f"sequence {self.pattern}: {missing[0]} not found{more} ({there})")
        return paths


def blender_file_number(frame: int, start: int, offset: int, duration: int, mode: str) -> int | None:
    """The file number a Blender Volume datablock shows at scene frame ``frame``, or None
    where it shows none (before or after a clipped sequence, or a duration of 0).

    As Blender counts: frame ``start`` shows file ``1 + offset``; ``duration`` files play,
    then ``mode`` clips, holds the ends (EXTEND), loops (REPEAT) or plays back and forth
    (PING_PONG).
    """
    if mode not in MODES:
        raise VolumeError(f"unknown sequence mode {mode!r} (one of {', '.join(MODES)})")
    duration = int(duration)
    if duration <= 0:
        return None
    t = int(frame) - int(start)
    if mode == "CLIP":
        if not 0 <= t < duration:
            return None
    elif mode == "EXTEND":
        t = min(max(t, 0), duration - 1)
    elif mode == "REPEAT":
        t %= duration
    else:
        period = 2 * (duration - 1)
        if period == 0:
            t = 0
        else:
            t %= period
            if t >= duration:
                t = period - t
    return t + 1 + int(offset)


def _frame(volume):
    rot = np.eye(3) if volume.rotation is None else np.asarray(volume.rotation, dtype=np.float64)
    return np.asarray(volume.origin, dtype=np.float64), rot


def camera_between(camera, source, target):
    """``camera``, given in ``source``'s volume space, in ``target``'s: the same place in the
    world. A sequence's frames differ in box (a simulation grows), and so in origin."""
    (o_s, r_s), (o_t, r_t) = _frame(source), _frame(target)
    if np.array_equal(o_s, o_t) and np.array_equal(r_s, r_t):
        return camera
    move = r_t.T @ r_s

    def point(p):
        return (r_t.T @ (o_s + r_s @ np.asarray(p, dtype=np.float64) - o_t)).tolist()

    d = camera.to_dict()
    d.update(eye=point(camera.eye), center=point(camera.center), up=(move @ np.asarray(camera.up)).tolist())
    return type(camera).from_dict(d)


def parse_frames(text: str) -> list[int]:
    """``"1-100"``, ``"1-100:5"`` (every fifth), ``"7"`` or a comma list of those."""
    out = []
    for part in str(text).split(","):
        m = re.fullmatch(r"\s*(-?\d+)\s*(?:-\s*(-?\d+)\s*(?::\s*(\d+)\s*)?)?", part)
        if not m:
            raise VolumeError(f"--frames looks like 1-100, 1-100:2 or 1,5,9, got {text!r}")
        a = int(m[1])
        b = int(m[2]) if m[2] is not None else a
        step = int(m[3]) if m[3] is not None else 1
        if b < a or step < 1:
            raise VolumeError(f"--frames {part.strip()!r}: the range must run upwards in steps of 1 or more")
        if (b - a) // step + 1 + len(out) > 1_000_000:
            raise VolumeError(f"--frames {text!r} names more than a million frames")
        out.extend(range(a, b + 1, step))
    return out


class ReadAhead:
    """One worker thread that prepares what the next frame needs while this one renders.

    ``submit(key, work)`` starts ``work()`` unless it is already started; ``take(key)`` waits
    for it and returns its result (raising what it raised), or None for a key never
    submitted. At most ``keep`` results wait: older ones are dropped, so read-ahead holds at
    most that many frames beyond the caller's.
    """

    def __init__(self, keep: int = 1):
        self.keep = int(keep)
        self._pool: ThreadPoolExecutor | None = None
        self._jobs: dict = {}
        self._lock = threading.Lock()

    def submit(self, key, work) -> None:
        with self._lock:
            if key in self._jobs:
                return
            if self._pool is None:
                self._pool = ThreadPoolExecutor(1, thread_name_prefix="hyvol-read-ahead")
            while len(self._jobs) >= self.keep:
                old = next(iter(self._jobs))
                self._jobs.pop(old).cancel()
            self._jobs[key] = self._pool.submit(work)

    def take(self, key):
        with self._lock:
            job: Future | None = self._jobs.pop(key, None)
        return job.result() if job is not None else None

    def pending(self) -> list:
        with self._lock:
            return list(self._jobs)

    def clear(self) -> None:
        with self._lock:
            for job in self._jobs.values():
                job.cancel()
            self._jobs.clear()

    def close(self) -> None:
        self.clear()
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None


def frames(paths, prepare):
    """``(path, prepare(path))`` for each path in turn, the next one prepared on a worker thread
    while the caller uses the current one. An error in preparing a frame is raised when that
    frame's turn comes, so the frames before it are still delivered."""
    paths = list(paths)
    ahead = ReadAhead(keep=1)
    try:
        for i, path in enumerate(paths):
            ahead.submit(i, lambda p=path: prepare(p))
            item = ahead.take(i)
            if i + 1 < len(paths):
                ahead.submit(i + 1, lambda p=paths[i + 1]: prepare(p))
            yield path, item
    finally:
        ahead.close()


def render_frames(paths, camera, tf=None, method: str = "hybrid-pc", backend: str = "auto", filter: str = "sw",
                  step: float = 1.0, ert: float = 0.99, counters: bool = False, load=None):
    """Render one file per frame: ``(path, rgba, stats, counts)`` per frame, in order.

    ``camera`` is in the first frame's volume space and follows each frame's box (see
    ``camera_between``); ``tf`` defaults to the first frame's default. ``load(path)`` reads
    a frame (default ``hyvol.io.load``). Each next frame is read and indexed on the
    read-ahead thread while this one renders; one renderer serves every frame, so device
    buffers carry over. ``stats`` add ``source``, ``load_ms`` and ``build_ms`` (the
    read-ahead's, which overlapped the frame before).
    """
    import time
    from . import io
    from .index import build
    from .rendering import NEEDS, Renderer
    from .tf import default_for
    load = load or io.load
    paths = list(paths)
    first = load(paths[0])
    tf = tf or default_for(first)

    def prepare(path):
        t0 = time.perf_counter()
        vol = first if path is paths[0] else load(path)
        t1 = time.perf_counter()
        src = build(vol, tf, method) if method == "auto" or NEEDS[method] else vol
        return src, (t1 - t0) * 1e3, (time.perf_counter() - t1) * 1e3

    renderer = None
    for path, (src, load_ms, build_ms) in frames(paths, prepare):
        how = getattr(src, "method", method)
        if renderer is None:
            renderer = Renderer(src, tf, how, backend=backend, filter=filter)
        else:
            renderer.set_source(src, how)
        rgba, stats, counts = renderer.render(camera_between(camera, first, getattr(src, "volume", src)),
                                              step=step, ert=ert, counters=counters)
        yield path, rgba, {**stats, "source": str(path), "load_ms": load_ms, "build_ms": build_ms}, counts


__all__ = ["MODES", "Sequence", "blender_file_number", "parse_frames", "ReadAhead", "frames", "render_frames", "camera_between"]
