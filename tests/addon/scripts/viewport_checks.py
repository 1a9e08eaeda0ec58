"""The viewport renders off Blender's UI thread: driven through the engine's own view_draw /
view_update (tools/bench_viewport.Driver; background mode never draws), it shows a coarse
picture and then the exact one, a newer view cancels the frame in flight, a TF edit
re-renders, and errors arrive as one-line reports."""
import os
import sys
import threading

import bpy
import numpy as np

import _boot

addon = _boot.enable()
engine, api = _boot.sub("engine"), _boot.sub("api")
sys.path.insert(0, str(_boot.ROOT / "tools"))
from bench_viewport import Driver  # noqa: E402

R = _boot.RESULT
W, H = 64, 48

scene = _boot.new_scene()
scene.render.engine = "HYVOL"
scene.hyvol.device = "CPU"
scene.hyvol.viewport_scale = 1.0
bpy.ops.hyvol.add_generated(kind="nbody", size=48, seed=2)
vol = bpy.context.active_object
vol.hyvol.tf_range = (0.0, 60.0)
bpy.context.view_layer.update()
A, B, CENTRE = (110.0, -60.0, 70.0), (-40.0, -110.0, 60.0), (24.0, 24.0, 24.0)

calls = []          # (thread, factor) of every render the viewport asked for
real = engine.view_pixels


def recording(req, factor=1, cancelled=None):
    calls.append((threading.current_thread().name, factor))
    return real(req, factor, cancelled)


def direct(d):
    """The full picture of the driver's view, rendered here (row 0 on top)."""
    return real(engine.view_request(bpy.context.evaluated_depsgraph_get(), d.rv3d.view_matrix,
                                    d.rv3d.window_matrix, True, W, H))


# 1. a view: the picture arrives from the worker, coarse first, and ends as the exact one.
engine.view_pixels = recording
d = Driver(addon, scene, W, H)
d.look(A, CENTRE)
d.draw()
R["settled"] = d.settle(120)
R["render_threads"] = sorted({t for t, _ in calls})
R["factors"] = [f for _, f in calls]
R["drawn_factors"] = sorted({p.factor for p in d.drawn})
final = d.drawn[-1]
ref = direct(d)
R["final_factor"] = final.factor
R["final_key_is_view"] = final.key == d.engine._view_key
R["final_vs_direct"] = float(np.abs(final.rgba - ref).max())
R["alpha"] = float(ref[..., 3].max())
R["redraws_asked"] = d.redraws

# 2. a TF edit (view_update) renders the same view again with the new TF.
el = vol.hyvol.tf_texture.color_ramp.elements.new(0.3)
el.color = (1.0, 0.1, 0.1, 0.9)
d.update()
d.settle(120)
ref2 = direct(d)
R["tf_edit_vs_direct"] = float(np.abs(d.drawn[-1].rgba - ref2).max())
R["tf_edit_changed"] = float(np.abs(ref2 - ref).max())

# 2b. a change elsewhere in the scene (another object added and moved) renders nothing anew.
started = d.worker.frames["started"]
cube = bpy.data.objects.new("Other", None)
scene.collection.objects.link(cube)
cube.location = (5.0, 0.0, 0.0)
bpy.context.view_layer.update()
d.update()
d.settle(60)
R["unrelated_frames"] = d.worker.frames["started"] - started
vol.location = (1.0, 0.0, 0.0)          # while moving the volume itself does
bpy.context.view_layer.update()
d.update()
d.settle(60)
R["moved_frames"] = d.worker.frames["started"] - started
vol.location = (0.0, 0.0, 0.0)
bpy.context.view_layer.update()
d.close()

# 3. a newer view cancels the frame in flight: view A's full pass is held until view B
# has been handed over, then finds itself stale at its first band.
gate, entered = threading.Event(), threading.Event()


def gated(req, factor=1, cancelled=None):
    if factor == 1 and not gate.is_set():
        entered.set()
        gate.wait(60)
    return real(req, factor, cancelled)


engine.view_pixels = gated
d = Driver(addon, scene, W, H)
d.look(A, CENTRE)
d.draw()
R["a_in_flight"] = entered.wait(60)
d.look(B, CENTRE)
d.draw()
gate.set()
d.settle(120)
R["cancel_frames"] = dict(d.worker.frames)
R["cancel_final_factor"] = d.drawn[-1].factor
R["cancel_final_vs_b"] = float(np.abs(d.drawn[-1].rgba - direct(d)).max())
d.close()
engine.view_pixels = real

# 4. a volume whose file went missing: the worker's error is reported in one line on the
# next draw; nothing raises out of view_draw.
raw = _boot.WORK / "viewport.raw"
np.full((16, 16, 16), 200, np.uint8).tofile(raw)
gone = api.add_volume(str(raw), dims=(16, 16, 16), dtype="uint8", name="Gone")
os.remove(raw)
bpy.context.view_layer.update()
d = Driver(addon, scene, W, H)
d.look(A, CENTRE)
try:
    d.draw()
    d.settle(60)
    R["missing_raised"] = None
except Exception as e:         # what must not happen
    R["missing_raised"] = repr(e)
R["missing_reports"] = d.reports
d.close()

# 5. the colour path: the engine's own _draw with `gpu` replaced by a recorder (background
# mode has no GPU context). The picture goes up as linear half floats, untouched, and is drawn
# between one bind and one unbind of Blender's display-space shader, so the view transform
# applies exactly once; the texture is read top row first.
import types  # noqa: E402

log = []


class _Shader:
    def uniform_sampler(self, name, tex):
        log.append(("sampler", name, tex is rec_engine._texture))


class _Batch:
    def draw(self, shader):
        log.append(("draw",))


class _Matrix:
    def push_pop(self):
        class _Ctx:
            def __enter__(self_):
                log.append(("push",))

            def __exit__(self_, *exc):
                log.append(("pop",))
        return _Ctx()

    def scale(self, s):
        log.append(("scale", tuple(s)))


uploads = []
fake_gpu = types.SimpleNamespace(
    types=types.SimpleNamespace(Buffer=lambda fmt, n, data: ("buffer", fmt, n, np.array(data, copy=True)),
                                GPUTexture=lambda size, format, data: uploads.append((size, format, data)) or "texture"),
    state=types.SimpleNamespace(blend_set=lambda mode: log.append(("blend", mode))),
    shader=types.SimpleNamespace(from_builtin=lambda name: log.append(("shader", name)) or _Shader()),
    matrix=_Matrix())
coords = {}


def fake_batch(shader, kind, attrs, indices=None):
    coords.update(attrs)
    return _Batch()


saved = engine.gpu, engine.batch_for_shader
engine.gpu, engine.batch_for_shader = fake_gpu, fake_batch
rec_engine = types.SimpleNamespace(_texture=None, _texture_of=None,
                                   bind_display_space_shader=lambda sc: log.append(("bind", sc == scene)),
                                   unbind_display_space_shader=lambda: log.append(("unbind",)))
pic_rgba = np.random.default_rng(3).random((H, W, 4), dtype=np.float32)
pic = types.SimpleNamespace(rgba=pic_rgba)
ctx = types.SimpleNamespace(region=types.SimpleNamespace(width=W * 2, height=H * 2), scene=scene)
try:
    engine.HyvolRenderEngine._draw(rec_engine, ctx, pic)
    engine.HyvolRenderEngine._draw(rec_engine, ctx, pic)   # the same picture: no second upload
finally:
    engine.gpu, engine.batch_for_shader = saved
R["colour_log"] = [list(map(str, e)) for e in log]
R["colour_uploads"] = len(uploads)
size, fmt, buf = uploads[0]
R["colour_texture"] = [list(size), fmt, buf[1]]
R["colour_upload_equals_picture"] = bool(np.array_equal(buf[3], pic_rgba.reshape(-1)))
R["colour_texcoords"] = [list(map(list, coords["texCoord"])), list(map(list, coords["pos"]))]
