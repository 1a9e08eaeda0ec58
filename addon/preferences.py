"""Add-on preferences: the default device, the size of the engine-side data cache and the
memory budget a volume or frame is checked against (``hyvol.limits``).

No property here has an ``update=`` callback: in Blender 4.2 one makes the process crash
at exit. The cache reads its size from here each time it is used (``scene.data_cache``).
"""
import bpy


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
                    "used ones are dropped (they reload from their files on demand)")

    max_memory_mib: bpy.props.IntProperty(
        name="Memory Budget (MiB)", default=0, min=0, soft_max=1 << 20,
        description="Most host memory one volume (as its dense box) or one frame may take; a VDB file "
                    "past it is refused before it is read. 0: half the memory free at the time")

    def draw(self, context):
        col = self.layout.column()
        col.prop(self, "device")
        col.prop(self, "cache_mib")
        col.prop(self, "max_memory_mib")


def get(context=None):
    context = context or bpy.context
    addon = context.preferences.addons.get(__package__)
    return addon.preferences if addon else None


def register():
    bpy.utils.register_class(HYVOL_AP_preferences)


def unregister():
    bpy.utils.unregister_class(HYVOL_AP_preferences)
