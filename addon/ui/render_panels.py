"""Properties-editor panels shown while the HyVol engine is selected: render and world."""
import bpy

from .. import engine


class _HyvolProperties:
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    COMPAT_ENGINES = {engine.HyvolRenderEngine.bl_idname}

    @classmethod
    def poll(cls, context):
        return context.engine in cls.COMPAT_ENGINES


class HYVOL_PT_render(_HyvolProperties, bpy.types.Panel):
    bl_label = "HyVol"
    bl_context = "render"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.prop(context.scene.hyvol, "device")
        layout.prop(context.scene.render, "film_transparent", text="Transparent Film")
        layout.prop(context.scene.hyvol, "viewport_scale")
        layout.label(text=f"Passes: Combined, {engine.SAMPLES_PASS}", icon="RENDERLAYERS")


class HYVOL_PT_world(_HyvolProperties, bpy.types.Panel):
    """What HyVol puts behind the volumes when the film is not transparent."""
    bl_label = "Background"
    bl_context = "world"

    @classmethod
    def poll(cls, context):
        return context.world is not None and super().poll(context)

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        world = context.world
        node = engine.background_node(world)
        if node is not None:
            layout.prop(node.inputs["Color"], "default_value", text="Color")
            layout.prop(node.inputs["Strength"], "default_value", text="Strength")
        else:
            layout.prop(world, "color")
            if engine.world_uses_nodes(world):
                layout.label(text="The world's surface is not a plain Background: its viewport colour shows",
                             icon="INFO")
        if context.scene.render.film_transparent:
            layout.label(text="Transparent film: no background is rendered", icon="INFO")


CLASSES = (HYVOL_PT_render, HYVOL_PT_world)
