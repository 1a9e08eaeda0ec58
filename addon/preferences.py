"""Add-on preferences: the default device and the size of the engine-side data cache."""
import bpy

from . import cache


def _cache_size_changed(self, context):
    cache.CACHE.max_bytes = int(self.cache_mib) << 20


class HYVOL_AP_preferences(bpy.types.AddonPreferences):
    bl_idname = __package__

    device: bpy.props.EnumProperty(
        name="Default Device",
        items=[("AUTO", "Auto", "CUDA where a CUDA device is present, else the CPU"),
               ("CUDA", "CUDA", "Render on the GPU with the CUDA engine"),
               ("CPU", "CPU", "Render on the CPU (Warp)")],
        default="AUTO",
        description="Device a scene renders on when its own device is 'From Preferences'")
    cache_mib: bpy.props.IntProperty(
        name="Cache Size (MiB)", default=4096, min=64, soft_max=65536,
        description="Memory the loaded volumes and their indexes may hold before the least recently "
                    "used ones are dropped (they reload from their files on demand)",
        update=_cache_size_changed)

    def draw(self, context):
        col = self.layout.column()
        col.prop(self, "device")
        col.prop(self, "cache_mib")


def get(context=None):
    context = context or bpy.context
    addon = context.preferences.addons.get(__package__)
    return addon.preferences if addon else None


def register():
    bpy.utils.register_class(HYVOL_AP_preferences)
    prefs = get()
    if prefs is not None:
        cache.CACHE.max_bytes = int(prefs.cache_mib) << 20


def unregister():
    bpy.utils.unregister_class(HYVOL_AP_preferences)
