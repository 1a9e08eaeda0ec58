"""The work and memory budget a frame is checked against before anything is allocated.

Per frame, ``check_frame`` refuses in one line, naming the number and the limit:

- **samples per ray**: a ray crosses at most the box diagonal, so it takes at most
  ``diagonal / dt`` lattice samples. The limit is ``MAX_RAY_SAMPLES`` = 2**24, where
  float32 lattice indices stop being exact; it cannot be raised.
- **lattice resolution**: ``dt`` must stay above float32's resolution at the farthest
  distance from the camera, or ``t + dt == t`` and a ray would never advance.
- **samples per frame**: pixels × samples per ray, at most ``budget.max_samples``
  (default 2**36, about 7·10**10: a second of an H100's plain march, minutes on two CPU
  cores; a 2160² frame of a 2048³ volume at step 1 may take 1.7·10**10);
- **host memory of the frame** (image and counters): at most ``budget.max_host_bytes``
  (default: half the memory available when the check runs).

Per upload to the card (volume, index, the frame's buffers), ``check_device`` refuses what
would take the CUDA engine past ``budget.max_device_bytes`` (default: what the card has free,
plus what the upload replaces), so an oversized volume is a one-line error before
``cudaMalloc`` and the volume already on the card stays usable.

Raise them with ``hyvol.limits.budget.max_samples = ...`` (or ``max_host_bytes``,
``max_device_bytes``), for a
block of code with ``with hyvol.limits.overridden(max_samples=...)``, or on the command line
with ``--max-samples N`` and ``--max-memory 16G`` (which hold for that command only).
"""
from __future__ import annotations

import contextlib
import dataclasses
import math
import os
from dataclasses import dataclass

import numpy as np

from .errors import BudgetError, DeviceError

MAX_RAY_SAMPLES = 2**24
#: Bytes per pixel of the frame's host arrays: RGBA float32, and the three int32 counters.
IMAGE_BYTES_PER_PIXEL = 16
COUNTER_BYTES_PER_PIXEL = 12


@dataclass
class Budget:
    max_samples: int = 2**36
    max_host_bytes: int | None = None      # None: half the memory available now
    max_device_bytes: int | None = None    # None: what the card has free now

    def host_bytes(self) -> int:
        return int(self.max_host_bytes) if self.max_host_bytes is not None else available_memory() // 2


budget = Budget()


@contextlib.contextmanager
def overridden(**changes):
    """``budget`` with ``changes`` (None values ignored) inside the block, as it was after."""
    saved = dataclasses.replace(budget)
    try:
        for name, value in changes.items():
            if value is not None:
                setattr(budget, name, value)
        yield budget
    finally:
        for f in dataclasses.fields(budget):
            setattr(budget, f.name, getattr(saved, f.name))


def available_memory() -> int:
    """Memory the system can give this process now (MemAvailable), or all of it where unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError):
        return 1 << 40


def parse_bytes(text: str) -> int:
    """``16G``, ``512M``, ``1.5T`` or a plain number of bytes."""
    units = {"": 1, "K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}
    t = str(text).strip().upper().removesuffix("B").removesuffix("I")
    unit = t[-1] if t and t[-1] in units else ""
    try:
        value = float(t[:-1] if unit else t) * units[unit]
    except ValueError:
        raise BudgetError(f"a memory size looks like 16G or 512M, got {text!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise BudgetError(f"a memory size must be positive, got {text!r}")
    return int(value)


def box_fits(dims, itemsize: int) -> bool:
    """Whether a dense box of ``dims`` items of ``itemsize`` bytes fits the host budget."""
    return int(np.prod([int(d) for d in dims], dtype=object)) * int(itemsize) <= budget.host_bytes()


def check_box(what: str, dims, itemsize: int, unit: str = "voxels", hint: str = "") -> None:
    """Refuse a dense box of ``dims`` voxels (or other ``unit``) of ``itemsize`` bytes past the
    host budget; ``what`` names it ("VDB grid 'density' of smoke.vdb"), ``hint`` what else serves."""
    need = int(np.prod([int(d) for d in dims], dtype=object)) * int(itemsize)
    have = budget.host_bytes()
    if need > have:
        raise BudgetError(f"{what} spans {'x'.join(str(int(d)) for d in dims)} {unit}: as a dense box it needs "
                          f"{need / 2**30:.3g} GiB, more than the budget of {have / 2**30:.3g} GiB "
                          f"({hint + '; or ' if hint else ''}raise it with --max-memory or "
                          "hyvol.limits.budget.max_host_bytes)")


def check_frame(fp, counters: bool) -> None:
    """Refuse a frame (``render.frame.FrameParams``) beyond the budget, before it starts."""
    h, w = fp.shape
    diag = float(np.linalg.norm(fp.extent))
    per_ray = diag / fp.dt + 1.0
    if not per_ray <= MAX_RAY_SAMPLES:
        raise BudgetError(f"step {fp.step:g} takes up to {per_ray:.3g} samples per ray across this volume, "
                          f"more than the {MAX_RAY_SAMPLES} a ray may take: use a larger step")
    if not fp.dt <= np.finfo(np.float32).max:
        raise BudgetError(f"step {fp.step:g} makes the sample distance {fp.dt:.3g}, beyond float32's range: "
                          "use a smaller step")
    if not abs(fp.t_far) <= np.finfo(np.float32).max:
        raise BudgetError(f"the camera is {fp.t_far:.3g} from the far side of the volume, beyond float32's range: "
                          "bring it closer")
    t_far = np.float32(fp.t_far)
    if not np.float32(t_far + np.float32(fp.dt)) > t_far:
        raise BudgetError(f"the sample distance {fp.dt:.3g} is below float32's resolution at the camera's distance "
                          f"{fp.t_far:.3g}: use a larger step or spacing, or bring the camera closer")
    samples = per_ray * w * h
    if samples > budget.max_samples:
        raise BudgetError(f"this {w}x{h} frame may take {samples:.3g} samples, more than the budget of "
                          f"{budget.max_samples:.3g} (raise it with --max-samples or hyvol.limits.budget.max_samples)")
    need = w * h * (IMAGE_BYTES_PER_PIXEL + (COUNTER_BYTES_PER_PIXEL if counters else 0))
    have = budget.host_bytes()
    if need > have:
        raise BudgetError(f"this {w}x{h} frame needs {need / 2**30:.3g} GiB of host memory, more than the budget of "
                          f"{have / 2**30:.3g} GiB (raise it with --max-memory or hyvol.limits.budget.max_host_bytes)")


def check_device(what: str, need: int, replaced: int, in_use: int, card) -> None:
    """Refuse an upload of ``need`` bytes to the card that frees ``replaced`` bytes first.

    ``in_use`` is what the engine holds now; ``card`` is ``(free, total)`` bytes of the device,
    or None where it cannot say (then only an explicit ``max_device_bytes`` is checked).
    Past the stated budget is a BudgetError; past the card's free memory a DeviceError, as the
    card's own out-of-memory is, so ``backend="auto"`` moves that work to the CPU.
    """
    grow = int(need) - int(replaced)
    if grow <= 0:
        return
    if budget.max_device_bytes is not None:
        after = int(in_use) + grow
        if after > budget.max_device_bytes:
            raise BudgetError(f"the {what} would take the card's share to {after / 2**30:.3g} GiB, more than the "
                              f"budget of {budget.max_device_bytes / 2**30:.3g} GiB "
                              f"(raise it with --max-device-memory or hyvol.limits.budget.max_device_bytes)")
    elif card is not None and grow > card[0]:
        raise DeviceError(f"the {what} needs {grow / 2**30:.3g} GiB more on the card, which has "
                          f"{card[0] / 2**30:.3g} GiB of {card[1] / 2**30:.3g} GiB free: use a smaller volume or "
                          f"frame, or the CPU backend")
