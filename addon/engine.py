"""The HYVOL render engine: F12 and animation renders, and interactive viewport rendering."""
from __future__ import annotations

import numpy as np
import bpy
import gpu
import hyvol
from gpu_extras.batch import batch_for_shader

from . import camera as hcamera, frame, scene as hscene, viewport
from .viewport import ViewRequest, view_pixels

SAMPLES_PASS = "HyVol Samples"


def world_uses_nodes(world) -> bool:
    # Blender 5 worlds always use nodes (``World.use_nodes`` is deprecated there).
    return world.node_tree is not None and (bpy.app.version >= (5, 0) or world.use_nodes)


def background_node(world):
    """The Background node that feeds the world's active output with a plain colour, or None."""
    if not world_uses_nodes(world):
        return None
    outputs = [n for n in world.node_tree.nodes if n.type == "OUTPUT_WORLD"]
    out = next((n for n in outputs if n.is_active_output), outputs[0] if outputs else None)
    links = out.inputs["Surface"].links if out is not None else ()
    node = links[0].from_node if links else None
    if node is None or node.type != "BACKGROUND" or node.inputs["Color"].is_linked or node.inputs["Strength"].is_linked:
        return None
    return node


def world_color(scene):
    """The colour put under the volume: a plain Background's colour times strength, else the
    world's viewport colour (a world surface HyVol cannot evaluate), black without a world."""
    world = scene.world
    if world is None:
        return (0.0, 0.0, 0.0)
    node = background_node(world)
    if node is not None:
        c = node.inputs["Color"].default_value
        k = node.inputs["Strength"].default_value
        return (c[0] * k, c[1] * k, c[2] * k)
    return tuple(world.color)


def final_pixels(depsgraph, warn=None):
    """The scene camera's frame: ``(rgba, samples)`` with row 0 on top, background applied.

    ``warn(message)`` hears of a CUDA device asked for and missing (the CPU renders then)."""
    scene = depsgraph.scene
    cam_obj = scene.camera
    if cam_obj is None:
        raise hyvol.errors.CameraError("the scene has no camera: add one or set Scene > Camera")
    cam_eval = cam_obj.evaluated_get(depsgraph)
    backend = hscene.resolved_backend(scene, warn)
    jobs = hscene.render_jobs(depsgraph, backend, warn)
    camera = hcamera.scene_camera(scene, cam_eval)
    W, H = hcamera.frame_size(scene.render)
    crop = hcamera.border_crop(scene.render, W, H) or [0, 0, W, H]
    h, w = crop[3] - crop[1], crop[2] - crop[0]
    if jobs:
        now = scene.frame_current
        for obj, _ in hscene.shown_volumes(depsgraph):   # an animation's next frame reads while this one renders
            hscene.read_ahead(obj, now + scene.frame_step)
        rgba, samples, _ = frame.render(jobs, camera, bands=True)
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
        self._view_key = None       # the view last read (None: read it again)
        self._view_print = None     # what the picture shows (ViewRequest.fingerprint)
        self._worker = None         # viewport.ViewportWorker, made on the first draw
        self._texture = None
        self._texture_of = None     # the picture the texture holds

    def __del__(self):
        worker = getattr(self, "_worker", None)
        if worker is not None:
            worker.close(timeout=1.0)

    # ----- final render ------------------------------------------------------------------
    def render(self, depsgraph):
        self.add_pass(SAMPLES_PASS, 1, "X")
        try:
            # Reading, the index build and every band report here and stop on Esc.
            with hyvol.progress.watch(progress=self.update_progress, cancelled=self.test_break,
                                      stage=lambda s: self.update_stats("", f"HyVol: {s}")):
                rgba, samples = final_pixels(depsgraph, lambda msg: self.report({"WARNING"}, f"HyVol: {msg}"))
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
    # Both callbacks run on Blender's UI thread and only read Blender's data; the frames render
    # on the worker (viewport.py), so neither waits for a volume, an index or a march.
    def view_update(self, context, depsgraph):
        # Any change (TF ramp, settings, objects) may change the picture: the next draw reads
        # the scene again, and renders only if what the picture shows differs.
        self._view_key = None
        self.tag_redraw()

    def view_draw(self, context, depsgraph):
        region, rv3d = context.region, context.region_data
        scale = context.scene.hyvol.viewport_scale
        w, h = max(1, int(region.width * scale)), max(1, int(region.height * scale))
        key = (tuple(map(tuple, rv3d.view_matrix)), tuple(map(tuple, rv3d.window_matrix)), w, h)
        if self._worker is None:
            self._worker = viewport.ViewportWorker(view_pixels)
        warn = lambda msg: self.report({"WARNING"}, f"HyVol: {msg}")
        if key != self._view_key:
            self._view_key = key
            try:
                req = view_request(depsgraph, rv3d.view_matrix, rv3d.window_matrix, rv3d.is_perspective, w, h, warn)
            except (hyvol.HyvolError, OSError) as e:
                self._worker.cancel()
                self._view_print = None
                warn(str(e))
            else:
                # A change elsewhere in the scene (another object moved) leaves this picture as it is.
                shows = req.fingerprint()
                if shows != self._view_print:
                    self._view_print = shows
                    self._worker.submit(key, req)
        err = self._worker.take_error()
        if err is not None:
            warn(str(err) if isinstance(err, (hyvol.HyvolError, OSError, MemoryError)) else repr(err))
        if self._worker.busy:
            self.tag_redraw()       # come back for the next pass
        pic = self._worker.picture()
        if pic is not None:
            self._draw(context, pic)

    def _draw(self, context, pic):
        # Textures exist only with a GPU context (never in background mode), so the pixels
        # stay testable apart from this upload.
        if self._texture_of is not pic:
            h, w = pic.rgba.shape[:2]
            buf = gpu.types.Buffer("FLOAT", pic.rgba.size, pic.rgba.reshape(-1))
            self._texture = gpu.types.GPUTexture((w, h), format="RGBA16F", data=buf)
            self._texture_of = pic
        region = context.region
        gpu.state.blend_set("ALPHA_PREMULT")
        self.bind_display_space_shader(context.scene)
        _draw_rows_top_first(self._texture, region.width, region.height)
        self.unbind_display_space_shader()
        gpu.state.blend_set("NONE")


_QUAD = ((0, 0), (1, 0), (1, 1), (0, 1))
#: The picture's row 0 is its top row, a texture's is its bottom one: the texture is read upside
#: down instead of the rows being turned over on the host (a copy of the whole picture).
_TOP_FIRST = ((0, 1), (1, 1), (1, 0), (0, 0))


def _draw_rows_top_first(texture, width, height):
    """``draw_texture_2d`` (gpu_extras) for a texture uploaded with row 0 on top."""
    shader = gpu.shader.from_builtin("IMAGE")
    batch = batch_for_shader(shader, "TRIS", {"pos": _QUAD, "texCoord": _TOP_FIRST}, indices=((0, 1, 2), (2, 3, 0)))
    with gpu.matrix.push_pop():
        gpu.matrix.scale((width, height))
        shader.uniform_sampler("image", texture)
        batch.draw(shader)


def view_request(depsgraph, view_matrix, window_matrix, is_perspective, width, height, warn=None) -> ViewRequest:
    """Read what the view needs from Blender (the main thread's part: milliseconds)."""
    scene = depsgraph.scene
    jobs = hscene.render_jobs(depsgraph, hscene.resolved_backend(scene, warn), warn)
    return ViewRequest(jobs, np.array(view_matrix, dtype=np.float64), np.array(window_matrix, dtype=np.float64),
                       bool(is_perspective), int(width), int(height),
                       None if scene.render.film_transparent else tuple(world_color(scene)))


def viewport_pixels(depsgraph, view_matrix, window_matrix, is_perspective, width, height, warn=None):
    """The viewport's full picture (premultiplied RGBA, row 0 on top) for its view and
    projection, rendered here and now (what the worker's last pass draws)."""
    req = view_request(depsgraph, view_matrix, window_matrix, is_perspective, width, height, warn)
    return view_pixels(req)


# Blender's panels for what HyVol does not use: lights and light probes, materials, Freestyle,
# Grease Pencil, stereoscopy, Simplify, the Cycles/EEVEE settings of Blender's own volumes.
# Custom-property panels stay everywhere.
_NOT_FOR_HYVOL = ("DATA_PT_context_light", "DATA_PT_light", "DATA_PT_spot", "DATA_PT_preview",
                  "NODE_DATA_PT_light", "DATA_PT_context_lightprobe", "DATA_PT_lightprobe",
                  "DATA_PT_camera_stereoscopy", "RENDER_PT_stereoscopy", "RENDER_PT_output_views",
                  "RENDER_PT_freestyle", "VIEWLAYER_PT_freestyle", "RENDER_PT_gpencil", "RENDER_PT_grease_pencil",
                  "RENDER_PT_simplify", "DATA_PT_volume_render", "OBJECT_PT_shading", "EEVEE_")
_added_to = []   # the panels register() made HyVol-compatible, for unregister()


def applies_to_hyvol(panel) -> bool:
    name = panel.__name__
    if "_PT_custom_props" in name:
        return True
    if getattr(panel, "bl_context", "") == "material":
        return False     # HyVol renders no surfaces
    return not name.startswith(_NOT_FOR_HYVOL)


def _blender_panels():
    # Blender's own panels show for an engine only when it is in their COMPAT_ENGINES;
    # those open to Blender's built-in engines are the candidates.
    stack, seen = list(bpy.types.Panel.__subclasses__()), set()
    while stack:
        p = stack.pop()
        if p in seen:
            continue
        seen.add(p)
        stack.extend(p.__subclasses__())
        if "BLENDER_RENDER" in getattr(p, "COMPAT_ENGINES", ()):
            yield p


def kernel_cache_dir():
    """The extension's own user folder for the CPU kernels Warp compiles (None outside an
    extension, e.g. the add-on registered from a checkout): never $HOME, which a farm
    worker may not have writable."""
    try:
        return bpy.utils.extension_path_user(__package__, path="warp-kernels", create=True)
    except (ValueError, OSError):
        return None


def register():
    from hyvol.rendering.warp_backend import set_kernel_cache_dir
    cache_dir = kernel_cache_dir()
    if cache_dir:
        set_kernel_cache_dir(cache_dir)
    bpy.utils.register_class(HyvolRenderEngine)
    for p in _blender_panels():
        if applies_to_hyvol(p) and HyvolRenderEngine.bl_idname not in p.COMPAT_ENGINES:
            p.COMPAT_ENGINES.add(HyvolRenderEngine.bl_idname)
            _added_to.append(p)


def unregister():
    for p in _added_to:
        p.COMPAT_ENGINES.discard(HyvolRenderEngine.bl_idname)
    _added_to.clear()
    bpy.utils.unregister_class(HyvolRenderEngine)
