"""The HyVol tab of the 3D viewport's sidebar: load, transfer function, method, build, stats."""
import json

import bpy

from .. import frame, scene as hscene


class _HyvolTab:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "HyVol"


def _volume(context):
    obj = context.active_object
    return obj if hscene.is_volume(obj) else None


class HYVOL_PT_load(_HyvolTab, bpy.types.Panel):
    bl_label = "HyVol"
    bl_idname = "HYVOL_PT_load"

    def draw(self, context):
        col = self.layout.column(align=True)
        col.operator("hyvol.import_raw", icon="FILE_VOLUME")
        col.operator("hyvol.import_vdb", icon="FILE_VOLUME")
        col.operator("hyvol.from_volume_object", icon="VOLUME_DATA")
        col.operator("hyvol.add_generated", icon="ADD")
        obj = _volume(context)
        if obj is None:
            self.layout.label(text="Select a HyVol volume to edit it")
            return
        s = obj.hyvol
        box = self.layout.box()
        box.label(text=obj.name, icon="OUTLINER_OB_VOLUME")
        if s.source_file is not None:
            box.prop(s.source_file, "filepath", text="")
        else:
            box.prop(s, "source", text="")
        if s.kind == "RAW":
            box.prop(s, "dims")
            box.prop(s, "dtype")
        elif s.kind == "VDB":
            box.label(text=f"Grid: {s.grid}")
        box.prop(s, "spacing")


class HYVOL_PT_tf(_HyvolTab, bpy.types.Panel):
    bl_label = "Transfer Function"
    bl_parent_id = "HYVOL_PT_load"

    @classmethod
    def poll(cls, context):
        return _volume(context) is not None

    def draw(self, context):
        obj = _volume(context)
        s, layout = obj.hyvol, self.layout
        if s.tf_texture is not None:
            layout.template_color_ramp(s.tf_texture, "color_ramp", expand=True)
        row = layout.row(align=True)
        row.prop(s, "tf_range", text="")
        row.operator("hyvol.tf_range_from_data", text="", icon="FILE_REFRESH")
        layout.operator_menu_enum("hyvol.tf_preset", "preset", text="Preset", icon="PRESET")
        row = layout.row(align=True)
        row.operator("hyvol.tf_import", text="Import", icon="IMPORT")
        row.operator("hyvol.tf_export", text="Export", icon="EXPORT")


class HYVOL_PT_method(_HyvolTab, bpy.types.Panel):
    bl_label = "Rendering"
    bl_parent_id = "HYVOL_PT_load"

    @classmethod
    def poll(cls, context):
        return _volume(context) is not None

    def draw(self, context):
        obj = _volume(context)
        s, layout = obj.hyvol, self.layout
        layout.use_property_split = True
        layout.prop(s, "method")
        layout.prop(s, "step")
        layout.prop(s, "ert")
        layout.prop(s, "filter")
        layout.prop(context.scene.hyvol, "device")
        row = layout.row(align=True)
        row.operator("hyvol.build_index", icon="MOD_BUILD")
        row.operator("hyvol.show_leaves", icon="MOD_WIREFRAME")
        if s.method != "naive":
            current = hscene.index_is_current(obj)
            layout.label(text="Index up to date" if current else "Index not built for this TF yet",
                         icon="CHECKMARK" if current else "INFO")


def _ms(v):
    return f"{v / 1000:.2f} s" if v >= 1000 else f"{v:.1f} ms"


def _bytes(v):
    return f"{v / 2**20:.1f} MiB" if v >= 2**20 else f"{v / 2**10:.1f} KiB"


# (key, label, format); build keys come from the index, the others from the last render.
STATS_ROWS = (
    ("method", "Method", str), ("backend", "Device", str.upper), ("leaves", "Leaves", str),
    ("nodes", "Tree Nodes", str), ("height_tree", "Tree Height", str), ("index_bytes", "Index Size", _bytes),
    ("build_ms", "Build Time", _ms), ("render_ms", "Render Time", _ms), ("samples", "Samples", "{:,}".format),
    ("steps", "Steps", "{:,}".format),
)
BUILD_KEYS = ("leaves", "nodes", "height_tree", "index_bytes", "build_ms")


def stats_rows(build: dict, render: dict) -> list[tuple[str, str]]:
    """``(label, value)`` rows of the Last Stats panel.

    A render made from a cached index reports build_ms 0 and no tree: those come from the
    index's own stats, so the panel shows what the build really took.
    """
    shown = {**{k: v for k, v in render.items() if k not in BUILD_KEYS}, **{k: build[k] for k in BUILD_KEYS if k in build}}
    if "method" not in shown and "method" in build:
        shown["method"] = build["method"]
    return [(label, fmt(shown[key])) for key, label, fmt in STATS_ROWS if shown.get(key) is not None]


def build_stats(obj) -> dict:
    """The stats of the object's index: the cached index's (also one an F12 render built),
    else the last ones stored on the object."""
    idx = hscene.cached_index(obj)
    if idx is not None:
        return dict(idx.stats)
    return json.loads(obj.hyvol.stats) if obj.hyvol.stats else {}


class HYVOL_PT_stats(_HyvolTab, bpy.types.Panel):
    bl_label = "Last Stats"
    bl_parent_id = "HYVOL_PT_load"
    bl_options = {"DEFAULT_CLOSED"}

    @classmethod
    def poll(cls, context):
        return _volume(context) is not None

    def draw(self, context):
        obj = _volume(context)
        layout = self.layout
        rows = stats_rows(build_stats(obj), frame.LAST_STATS.get(obj.name_full, {}))
        if not rows:
            layout.label(text="No build or render yet")
        col = layout.column(align=True)
        for label, value in rows:
            row = col.row()
            row.label(text=label)
            row.label(text=value)
        layout.operator("hyvol.export_stats", icon="EXPORT")


CLASSES = (HYVOL_PT_load, HYVOL_PT_tf, HYVOL_PT_method, HYVOL_PT_stats)
