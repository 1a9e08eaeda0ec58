"""Operators on a volume's index: build it, show its leaves, export its stats."""
import json

import bpy
from bpy_extras.io_utils import ExportHelper

from .. import api, scene as hscene
from ..props import METHOD_ITEMS
from ._background import ModalWork
from ._report import guarded


def _volume(context):
    obj = context.active_object
    return obj if hscene.is_volume(obj) else None


class _OnVolume:
    @classmethod
    def poll(cls, context):
        if _volume(context) is None:
            cls.poll_message_set("the active object is not a HyVol volume")
            return False
        return True


class HYVOL_OT_build_index(ModalWork, _OnVolume, bpy.types.Operator):
    """Build the active volume's empty-space skipping index for its transfer function (Esc cancels)"""
    bl_idname = "hyvol.build_index"
    bl_label = "Build Index"
    bl_options = {"REGISTER", "UNDO"}
    work_label = "building the index"

    method: bpy.props.EnumProperty(name="Method", items=METHOD_ITEMS, default="hybrid-pc",
                                   description="Method to build for (default: the volume's own)")

    def begin(self, context):
        obj = _volume(context)
        # Without an explicit method the volume keeps its own.
        method = self.method if self.properties.is_property_set("method") else obj.hyvol.method
        plan = guarded(self, lambda: api.index_build(obj, method))
        if plan is None:
            return None
        work, store = plan
        return work, lambda idx: self._stored(obj, store, idx)

    def _stored(self, obj, store, idx):
        store(idx)
        st = json.loads(obj.hyvol.stats)
        self.report({"INFO"}, "HyVol: {} index: {} leaves, {} nodes, {:.1f} MiB, built in {:.0f} ms".format(
            st.get("method"), st.get("leaves", 0), st.get("nodes", 0),
            st.get("index_bytes", 0) / 2**20, st.get("build_ms", 0.0)))
        return {"FINISHED"}


class HYVOL_OT_show_leaves(_OnVolume, bpy.types.Operator):
    """Show the index's k-d tree leaves as one wireframe object parented to the volume"""
    bl_idname = "hyvol.show_leaves"
    bl_label = "Show Leaves"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        obj = _volume(context)
        if obj.hyvol.method == "naive":
            self.report({"ERROR"}, "method naive has no index: pick a skipping method")
            return {"CANCELLED"}
        leaves_obj = guarded(self, lambda: api.show_leaves(obj))
        if leaves_obj is None:
            return {"CANCELLED"}
        self.report({"INFO"}, f"HyVol: {len(leaves_obj.data.edges) // 12} leaves in {leaves_obj.name}")
        return {"FINISHED"}


class HYVOL_OT_export_stats(_OnVolume, bpy.types.Operator, ExportHelper):
    """Write the active volume's index statistics as JSON"""
    bl_idname = "hyvol.export_stats"
    bl_label = "Export Stats"

    filename_ext = ".json"
    filter_glob: bpy.props.StringProperty(default="*.json", options={"HIDDEN"})

    def execute(self, context):
        stats = guarded(self, lambda: api.export_stats(_volume(context), self.filepath))
        if stats is None:
            return {"CANCELLED"}
        self.report({"INFO"}, f"HyVol: stats written to {self.filepath}")
        return {"FINISHED"}


CLASSES = (HYVOL_OT_build_index, HYVOL_OT_show_leaves, HYVOL_OT_export_stats)
