"""The HYVOL render engine: F12 and animation renders, and interactive viewport rendering."""
from __future__ import annotations

import numpy as np
import bpy
import gpu
import hyvol
from gpu_extras.presets import draw_texture_2d

from . import camera as hcamera, frame, scene as hscene

SAMPLES_PASS = "HyVol Samples"


def world_color(scene):
    """The world's background colour: its Background node's colour times strength, else its colour."""
    world = scene.world
    if world is None:
        return (0.0, 0.0, 0.0)
    if world.use_nodes and world.node_tree is not None:
        for node in world.node_tree.nodes:
            if node.type == "BACKGROUND" and not node.inputs["Color"].is_linked:
                c = node.inputs["Color"].default_value
                k = node.inputs["Strength"].default_value
                return (c[0] * k, c[1] * k, c[2] * k)
    return tuple(world.color)


def final_pixels(engine, depsgraph):
    """The scene camera's frame: ``(rgba, samples)`` with row 0 on top, background applied."""
    scene = depsgraph.scene
    cam_obj = scene.camera
    if cam_obj is None:
        raise hyvol.errors.CameraError("the scene has no camera: add one or set Scene > Camera")
    cam_eval = cam_obj.evaluated_get(depsgraph)
    objects = hscene.render_volumes(depsgraph)
    W, H = hcamera.frame_size(scene.render)
    crop = hcamera.border_crop(scene.render, W, H) or [0, 0, W, H]
    h, w = crop[3] - crop[1], crop[2] - crop[0]
    if objects:
        rgba, samples, _ = frame.render(
            objects, lambda m: hcamera.scene_camera(scene, cam_eval, m),
            np.array(cam_eval.matrix_world)[:3, 3], hscene.resolved_backend(scene), bands=True,
            progress=engine.update_progress if engine else None,
            cancelled=engine.test_break if engine else None)
    else:
        rgba, samples = np.zeros((h, w, 4), np.float32), np.zeros((h, w), np.float32)
    if not scene.render.film_transparent:
        rgba = frame.over_background(rgba, world_color(scene))
    return rgba, samples


class HyvolRenderEngine(bpy.types.RenderEngine):
    bl_idname = "HYVOL"
    bl_label = "HyVol"
    bl_use_preview = False
    bl_use_postprocess = True

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._view_key = None
        self._view_pixels = None
        self._texture = None

    # ----- final render ------------------------------------------------------------------
    def render(self, depsgraph):
        self.add_pass(SAMPLES_PASS, 1, "X")
        try:
            rgba, samples = final_pixels(self, depsgraph)
        except frame.Cancelled:
            return
        except hyvol.HyvolError as e:
            self.report({"ERROR"}, f"HyVol: {e}")
            return
        except (OSError, MemoryError) as e:
            self.report({"ERROR"}, f"HyVol: {e}")
            return
        h, w = samples.shape
        result = self.begin_result(0, 0, w, h)
        layer = result.layers[0]
        # Render passes run bottom row first; foreach_set copies the buffer in one go.
        layer.passes["Combined"].rect.foreach_set(np.ascontiguousarray(rgba[::-1], dtype=np.float32).ravel())
        layer.passes[SAMPLES_PASS].rect.foreach_set(np.ascontiguousarray(samples[::-1], dtype=np.float32).ravel())
        self.end_result(result)

    def update_render_passes(self, scene=None, renderlayer=None):
        self.register_pass(scene, renderlayer, "Combined", 4, "RGBA", "COLOR")
        self.register_pass(scene, renderlayer, SAMPLES_PASS, 1, "X", "VALUE")

    # ----- viewport --------------------------------------------------------------------
    def view_update(self, context, depsgraph):
        # Any change (TF ramp, settings, objects) may change the picture.
        self._view_key = None
        self.tag_redraw()

    def view_draw(self, context, depsgraph):
        region, rv3d = context.region, context.region_data
        scale = context.scene.hyvol.viewport_scale
        w, h = max(1, int(region.width * scale)), max(1, int(region.height * scale))
        key = (tuple(map(tuple, rv3d.view_matrix)), tuple(map(tuple, rv3d.window_matrix)), w, h)
        if key != self._view_key:
            try:
                self._view_pixels = viewport_pixels(depsgraph, rv3d.view_matrix, rv3d.window_matrix,
                                                    rv3d.is_perspective, w, h)
            except (hyvol.HyvolError, OSError) as e:
                self._view_pixels = None
                self.report({"WARNING"}, f"HyVol: {e}")
            self._view_key = key
            self._texture = None
        if self._view_pixels is None:
            return
        # Textures exist only with a GPU context (never in background mode), so the pixels
        # above stay separate from this upload.
        if self._texture is None:
            pix = np.ascontiguousarray(self._view_pixels[::-1], dtype=np.float32)
            buf = gpu.types.Buffer("FLOAT", pix.size, pix.ravel())
            self._texture = gpu.types.GPUTexture((w, h), format="RGBA16F", data=buf)
        gpu.state.blend_set("ALPHA_PREMULT")
        self.bind_display_space_shader(context.scene)
        draw_texture_2d(self._texture, (0, 0), region.width, region.height)
        self.unbind_display_space_shader()
        gpu.state.blend_set("NONE")


def viewport_pixels(depsgraph, view_matrix, window_matrix, is_perspective, width, height):
    """The viewport's picture (premultiplied RGBA, row 0 on top) for its view and projection."""
    scene = depsgraph.scene
    objects = hscene.render_volumes(depsgraph)
    if objects:
        eye = np.linalg.inv(np.array(view_matrix, dtype=np.float64))[:3, 3]
        rgba, _, _ = frame.render(
            objects, lambda m: hcamera.view_camera(view_matrix, window_matrix, width, height, m, is_perspective),
            eye, hscene.resolved_backend(scene))
    else:
        rgba = np.zeros((height, width, 4), np.float32)
    if not scene.render.film_transparent:
        rgba = frame.over_background(rgba, world_color(scene))
    return rgba


def _compat_panels():
    # Blender's own panels (dimensions, output, camera lens, colour management) show for
    # an engine only when it is in their COMPAT_ENGINES.
    skip = {"VIEWLAYER_PT_filter", "VIEWLAYER_PT_layer_passes"}
    return [p for p in bpy.types.Panel.__subclasses__()
            if "BLENDER_RENDER" in getattr(p, "COMPAT_ENGINES", ()) and p.__name__ not in skip]


def register():
    bpy.utils.register_class(HyvolRenderEngine)
    for p in _compat_panels():
        p.COMPAT_ENGINES.add(HyvolRenderEngine.bl_idname)


def unregister():
    for p in _compat_panels():
        p.COMPAT_ENGINES.discard(HyvolRenderEngine.bl_idname)
    bpy.utils.unregister_class(HyvolRenderEngine)
