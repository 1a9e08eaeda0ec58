"""Progress and cancellation of long work: reading a volume, building an index, rendering.

Work a caller wants to follow runs inside ``watch``::

    with hyvol.progress.watch(progress=lambda f: print(f"{f:.0%}"), cancelled=esc_pressed):
        vol = hyvol.load(path)
        index = hyvol.build(vol, tf, "hybrid-pc")

``progress(fraction)`` hears how far the work is (0 to 1, never backwards within one
watch); ``cancelled()`` is asked at least every ``POLL_S`` seconds, and once it answers True
the work stops at its next check and raises ``hyvol.errors.Cancelled`` with nothing half
made kept. Both are called on the thread that opened the watch (Blender's render thread may
call ``update_progress`` and ``test_break``; other threads may not), so native calls that
take seconds run on a helper thread while this one watches them.

The watch belongs to its thread: work on other threads (the viewport's worker, a
read-ahead) opens its own or runs unwatched.
"""
from __future__ import annotations

import contextlib
import threading

from .errors import Cancelled

#: How often a watched native call is polled: Esc stops the work within about this.
POLL_S = 0.05


def bar(**kw):
    """A tqdm bar on stderr for a terminal (``tqdm(**kw)``), or None where stderr is not a
    terminal's or tqdm is not installed: the CLI's and the benchmarks' one kind of bar."""
    import sys
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(file=sys.stderr, disable=None, leave=False, dynamic_ncols=True, **kw)


class Task:
    """What long work reports to (see the module docstring); ``current()`` gives this
    thread's, a silent one outside any ``watch``."""

    def __init__(self, progress=None, cancelled=None, stage=None):
        self._progress, self._cancelled, self._stage = progress, cancelled, stage
        self._lo, self._hi = 0.0, 1.0
        self._stopped = False
        self._last = 0.0

    @property
    def watched(self) -> bool:
        return self._progress is not None or self._cancelled is not None

    def cancelled(self) -> bool:
        if not self._stopped and self._cancelled is not None and self._cancelled():
            self._stopped = True
        return self._stopped

    def check(self) -> None:
        """Raise Cancelled if the work was asked to stop."""
        if self.cancelled():
            raise Cancelled("cancelled")

    def report(self, fraction: float) -> None:
        """``fraction`` of the current span is done."""
        if self._progress is None:
            return
        f = self._lo + (self._hi - self._lo) * min(max(float(fraction), 0.0), 1.0)
        if f >= self._last:
            self._last = f
            self._progress(f)

    @contextlib.contextmanager
    def span(self, start: float, end: float, stage: str | None = None):
        """Work inside maps its 0..1 onto ``start``..``end`` of the enclosing span; ``stage``
        names it to whoever shows one (Blender's status text)."""
        outer = self._lo, self._hi
        w = outer[1] - outer[0]
        self._lo, self._hi = outer[0] + w * start, outer[0] + w * end
        if stage and self._stage is not None:
            self._stage(stage)
        try:
            self.check()
            yield self
            self.report(1.0)
        finally:
            self._lo, self._hi = outer

    def native(self, fn, *args, **kwargs):
        """``fn(*args, progress=..., **kwargs)``, a native call that counts its units of work in
        a ``_core.Progress`` and stops when asked; watched from this thread when anyone
        listens, called directly otherwise."""
        from ._native import core
        _core = core()
        p = _core.Progress()
        if not self.watched:
            return fn(*args, progress=p, **kwargs)
        out: dict = {}

        def run():
            try:
                out["value"] = fn(*args, progress=p, **kwargs)
            except BaseException as e:      # handed to the watching thread
                out["error"] = e

        helper = threading.Thread(target=run, name="hyvol-native", daemon=True)
        helper.start()
        try:
            while helper.is_alive():
                helper.join(POLL_S)
                if p.total:
                    self.report(p.done / p.total)
                if not p.stopped and self.cancelled():
                    p.stop()
        except BaseException:       # Ctrl-C while watching: the native call stops too
            p.stop()
            helper.join()
            raise
        err = out.get("error")
        if isinstance(err, _core.Cancelled):
            raise Cancelled("cancelled") from None
        if err is not None:
            raise err
        return out["value"]


_SILENT = Task()
_local = threading.local()


def current() -> Task:
    """This thread's task: the innermost ``watch``, or a silent one."""
    return getattr(_local, "task", _SILENT)


@contextlib.contextmanager
def watch(progress=None, cancelled=None, stage=None):
    """Follow (``progress``, ``stage``) and stop (``cancelled``) the hyvol work run inside."""
    outer = current()
    task = Task(progress, cancelled, stage)
    _local.task = task
    try:
        yield task
    finally:
        _local.task = outer
