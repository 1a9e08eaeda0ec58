"""Operators whose work takes more than a moment: the work on a thread, Blender's UI alive.

Invoked from the UI, such an operator runs modal: its work (bpy-free: reading a volume,
building an index) runs on a worker thread under a ``hyvol.progress`` watch, a timer shows
the progress on the cursor and in the status bar, Esc stops the work at its next check (a
fraction of a second) and the scene stays as it was; the result reaches the scene on the
main thread. Run from a script or in background mode (EXEC), the same work runs in place.
"""
import threading

import bpy
import hyvol

from ._report import EXPECTED, guarded, report

#: How often the modal operator looks at its work (the progress it shows lags by this).
POLL_S = 0.05


class BackgroundWork:
    """``work()`` on its own thread, watched: ``fraction``, ``stage``, ``cancel()``, ``done``."""

    def __init__(self, work):
        self.fraction, self.stage = 0.0, None
        self.result = self.error = None
        self._work = work
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="hyvol-operator", daemon=True)
        self._thread.start()

    def _run(self):
        try:
            with hyvol.progress.watch(progress=self._progress, cancelled=self._stop.is_set, stage=self._stage):
                self.result = self._work()
        except BaseException as e:      # handed to the main thread, which reports it
            self.error = e

    def _progress(self, f):
        self.fraction = f

    def _stage(self, s):
        self.stage = s

    def cancel(self) -> None:
        self._stop.set()

    @property
    def done(self) -> bool:
        return not self._thread.is_alive()

    def wait(self, timeout=None) -> bool:
        self._thread.join(timeout)
        return self.done

    def outcome(self, op):
        """The result, or None after an error report on ``op`` (as ``guarded`` reports) or a
        cancellation (an info report)."""
        if isinstance(self.error, hyvol.errors.Cancelled):
            op.report({"INFO"}, "HyVol: cancelled; nothing changed")
            return None
        if self.error is not None:
            if not isinstance(self.error, EXPECTED):
                raise self.error
            report(op, self.error)
            return None
        return self.result


class ModalWork:
    """For operators: ``begin(context)`` returns ``(work, finish)`` — the bpy-free work and
    what puts its result into the scene (returning the operator's set) — or None after a
    report. Invoked from the UI (``run_modal``, which ``invoke`` sets) the work runs on a
    thread; executed from a script, in place."""

    work_label = "working"
    run_modal: bpy.props.BoolProperty(options={"HIDDEN", "SKIP_SAVE"})

    def invoke(self, context, event):
        self.run_modal = True
        return self.execute(context)

    def execute(self, context):
        plan = self.begin(context)
        if plan is None:
            return {"CANCELLED"}
        if self.run_modal and not bpy.app.background and context.window is not None:
            self.run_modal = False      # a redo from the Adjust Last Operation panel runs in place
            return self.start_modal(context, *plan)
        work, finish = plan
        wm = context.window_manager
        wm.progress_begin(0, 100)
        try:
            with hyvol.progress.watch(progress=lambda f: wm.progress_update(int(100 * f))):
                result = guarded(self, work)
        finally:
            wm.progress_end()
        return {"CANCELLED"} if result is None else finish(result)

    def start_modal(self, context, work, finish):
        self._finish = finish
        self._bg = BackgroundWork(work)
        wm = context.window_manager
        wm.progress_begin(0, 100)
        self._timer = wm.event_timer_add(POLL_S, window=context.window)
        wm.modal_handler_add(self)
        self._status(context, f"HyVol: {self.work_label} (Esc to cancel)")
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        bg = self._bg
        if event.type == "ESC" and event.value == "PRESS":
            bg.cancel()
            self._status(context, "HyVol: cancelling")
            return {"RUNNING_MODAL"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        context.window_manager.progress_update(int(100 * bg.fraction))
        if bg.stage:
            self._status(context, f"HyVol: {bg.stage} {100 * bg.fraction:.0f} % (Esc to cancel)")
        if not bg.done:
            return {"RUNNING_MODAL"}
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        self._status(context, None)
        result = bg.outcome(self)
        return {"CANCELLED"} if result is None else self._finish(result)

    @staticmethod
    def _status(context, text):
        ws = getattr(context, "workspace", None)
        if ws is not None:
            ws.status_text_set(text)
