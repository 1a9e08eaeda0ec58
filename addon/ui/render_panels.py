"""Render-properties panels shown while the HyVol engine is selected."""
import bpy

from .. import engine


class HYVOL_PT_render(bpy.types.Panel):
    bl_label = "HyVol"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "render"
    COMPAT_ENGINES = {engine.HyvolRenderEngine.bl_idname}

    @classmethod
    def poll(cls, context):
        return context.engine in cls.COMPAT_ENGINES

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.prop(context.scene.hyvol, "device")
        layout.prop(context.scene.render, "film_transparent", text="Transparent Film")
        layout.prop(context.scene.hyvol, "viewport_scale")
        layout.label(text=f"Passes: Combined, {engine.SAMPLES_PASS}", icon="RENDERLAYERS")


CLASSES = (HYVOL_PT_render,)
