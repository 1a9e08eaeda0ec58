"""Long operators and renders report progress and stop on Esc, leaving the scene as it was.

Background Blender runs no modal operators, so the modal side is driven by hand: the
operators' ModalWork.modal with stand-in events, over the same BackgroundWork the UI uses.
"""
import threading
import types

import bpy
import numpy as np

import _boot

_boot.enable()
import hyvol  # noqa: E402  (the extension's engine)

api, hscene, frame, hcam = (_boot.sub(n) for n in ("api", "scene", "frame", "camera"))
bg_mod = _boot.sub("ops._background")
R = _boot.RESULT

scene = _boot.new_scene()
scene.render.engine = "HYVOL"
scene.hyvol.device = "CPU"
vol = api.add_volume("gen:nbody:192:4")
vol.hyvol.method = "hybrid-pc"


class FakeOp:
    def __init__(self):
        self.reports = []

    def report(self, level, msg):
        self.reports.append((sorted(level)[0], msg))


def gated(work):
    """``work`` held until the gate opens, so a cancel lands before its first check."""
    gate = threading.Event()
    return gate, (lambda: (gate.wait(30), work())[1])


def drive(bg, finish, esc_after=None):
    """ModalWork.modal with TIMER events (ESC after ``esc_after`` of them) until it ends."""
    wm = types.SimpleNamespace(progress_update=lambda v: shown.append(v), event_timer_remove=lambda t: None,
                               progress_end=lambda: None)
    shown = []
    op = FakeOp()
    op._bg, op._finish, op._timer = bg, finish, None
    op._status = lambda context, text: statuses.append(text)
    statuses = []
    ctx = types.SimpleNamespace(window_manager=wm)
    for i in range(2000):
        if esc_after is not None and i == esc_after:
            bg_mod.ModalWork.modal(op, ctx, types.SimpleNamespace(type="ESC", value="PRESS"))
        out = bg_mod.ModalWork.modal(op, ctx, types.SimpleNamespace(type="TIMER", value="NOTHING"))
        if out != {"RUNNING_MODAL"}:
            return out, op.reports, shown, statuses
        bg.wait(0.02)
    return None, op.reports, shown, statuses


# 1. the Build Index work on the worker: progress rises to 100 %, the stats land on the object.
work, store = api.index_build(vol)
out, reports, shown, _ = drive(bg_mod.BackgroundWork(work), lambda idx: (store(idx), {"FINISHED"})[1])
R["build_out"] = sorted(out)
R["build_shown_last"] = shown[-1] if shown else None
R["build_stats"] = bool(vol.hyvol.stats)

# 2. Esc during a cold build: CANCELLED, an info report, no index cached, stats unchanged.
hscene.data_cache().clear()
vol.hyvol.stats = ""
vol.hyvol.method = "hybrid-mm"
work, store = api.index_build(vol)
gate, held = gated(work)
bg = bg_mod.BackgroundWork(held)
bg.cancel()
gate.set()
out, reports, _, statuses = drive(bg, lambda idx: (store(idx), {"FINISHED"})[1])
R["cancel_out"] = sorted(out) if out else None
R["cancel_reports"] = reports
R["cancel_index_cached"] = hscene.cached_index(vol) is not None
R["cancel_stats"] = vol.hyvol.stats
R["cancel_error"] = repr(bg.error)

# 3. Esc while a raw file is read: no object is added, the file is untouched.
raw = _boot.WORK / "big_128x128x128_uint8.raw"
data = (np.arange(128 ** 3) % 253).astype(np.uint8)
data.tofile(raw)
hyvol.io.READ_CHUNK = 1 << 12           # many pieces, so the read is stopped between two
before = _boot.snapshot()
load, add = api.volume_import(str(raw))
gate, held = gated(load)
bg = bg_mod.BackgroundWork(held)
bg.cancel()
gate.set()
out, reports, _, _ = drive(bg, lambda v: {"FINISHED"} if add(v) else {"CANCELLED"})
R["import_cancel_out"] = sorted(out) if out else None
R["import_cancel_same_scene"] = _boot.snapshot() == before
R["import_file_same"] = raw.read_bytes() == data.tobytes()

# 4. the same import not cancelled: progress per piece, then the object.
load, add = api.volume_import(str(raw))
bg = bg_mod.BackgroundWork(load)
out, reports, shown, _ = drive(bg, lambda v: {"FINISHED"} if add(v) else {"CANCELLED"})
R["import_out"] = sorted(out)
R["import_fraction"] = bg.fraction
R["import_shown_last"] = shown[-1] if shown else None
R["import_added"] = sorted(set(_boot.snapshot()["objects"]) - set(before["objects"]))

# 5. an error on the worker is one error report, not a traceback.
missing = _boot.WORK / "gone_8x8x8_uint8.raw"
np.zeros(512, np.uint8).tofile(missing)
load, add = api.volume_import(str(missing))
missing.unlink()
out, reports, _, _ = drive(bg_mod.BackgroundWork(load), lambda v: {"FINISHED"})
R["error_out"] = sorted(out)
R["error_reports"] = reports

# 6. the operators from a script run in place (EXEC) and still end as before.
R["exec_build"] = sorted(bpy.ops.hyvol.build_index())
R["exec_generated"] = sorted(bpy.ops.hyvol.add_generated(kind="box", size=16))

# 7. F12's path stops inside a cold index build (test_break answering True after a while).
hscene.data_cache().clear()
vol.hyvol.method = "kd-deep"
cam = _boot.add_camera(scene)
api.look_at(cam, vol)
bpy.context.view_layer.update()
esc = []         # Esc is pressed once the brick pass of the index build begins
try:
    with hyvol.progress.watch(cancelled=lambda: bool(esc),
                              stage=lambda s: esc.append(s) if s == "classifying bricks" else None):
        frame.render([hscene.volume_job(vol)], hcam.scene_camera(scene, cam), bands=True)
    R["f12_cancelled"] = False
except frame.Cancelled:
    R["f12_cancelled"] = True
R["f12_index_cached"] = hscene.cached_index(vol) is not None

# 8. a frame keeps the TF it was started with while another thread edits the same renderer's
# TF between its bands (the viewport and F12 share one renderer per volume).
hscene.data_cache().clear()
vol.hyvol.method = "hybrid-pc"
scene.render.resolution_x, scene.render.resolution_y = 96, 256     # four bands of 64 rows
scene.render.resolution_percentage = 100
job_a = hscene.volume_job(vol)
ramp = vol.hyvol.tf_texture.color_ramp
ramp.elements.new(0.5).color = (0.0, 1.0, 0.2, 1.0)
job_b = hscene.volume_job(vol)                 # the edited ramp, as the viewport would read it
cam_w = hcam.scene_camera(scene, cam)
ref_a = frame.render([job_a], cam_w, bands=True)[0]
ref_b = frame.render([job_b], cam_w, bands=True)[0]
stop = threading.Event()


def edit_all_the_time():
    r = _boot.sub("job").renderer(job_b)
    while not stop.is_set():
        for tf in (job_b.tf, job_a.tf):
            with r.lock:
                r.set_tf(tf)


editor = threading.Thread(target=edit_all_the_time)
editor.start()
try:
    got = [frame.render([job_a], cam_w, bands=True)[0] for _ in range(3)]
finally:
    stop.set()
    editor.join()
R["tf_race_alpha"] = float(ref_a[..., 3].max())
R["tf_race_a_vs_b"] = float(np.abs(ref_a - ref_b).max())
R["tf_race_max_diff"] = max(float(np.abs(g - ref_a).max()) for g in got)
