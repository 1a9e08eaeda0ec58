"""Where Blender users look for new data: File > Import and the 3D viewport's Add menu."""
import bpy


class VIEW3D_MT_hyvol_add(bpy.types.Menu):
    """Add a HyVol volume: from a file, from a Blender Volume object, or generated"""
    bl_idname = "VIEW3D_MT_hyvol_add"
    bl_label = "HyVol Volume"

    def draw(self, context):
        layout = self.layout
        layout.operator_context = "INVOKE_DEFAULT"
        layout.operator("hyvol.import_raw", text="Raw Volume (.raw)", icon="FILE_VOLUME")
        layout.operator("hyvol.import_vdb", text="OpenVDB Volume (.vdb)", icon="FILE_VOLUME")
        layout.operator("hyvol.from_volume_object", text="From Active Volume Object", icon="VOLUME_DATA")
        layout.operator_menu_enum("hyvol.add_generated", "kind", text="Generated", icon="ADD")


def _import_entries(self, context):
    self.layout.operator("hyvol.import_raw", text="HyVol Raw Volume (.raw)")
    self.layout.operator("hyvol.import_vdb", text="HyVol OpenVDB Volume (.vdb)")


def _add_entry(self, context):
    self.layout.menu(VIEW3D_MT_hyvol_add.bl_idname, icon="OUTLINER_OB_VOLUME")


CLASSES = (VIEW3D_MT_hyvol_add,)
# (menu, entry): appended at register, removed at unregister.
ENTRIES = ((bpy.types.TOPBAR_MT_file_import, _import_entries), (bpy.types.VIEW3D_MT_add, _add_entry))


def register():
    for menu, entry in ENTRIES:
        menu.append(entry)


def unregister():
    for menu, entry in ENTRIES:
        menu.remove(entry)
