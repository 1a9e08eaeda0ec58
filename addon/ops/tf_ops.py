"""Operators on a volume's transfer function: presets, JSON import/export, range from data."""
import bpy
import hyvol
from bpy_extras.io_utils import ExportHelper, ImportHelper

from .. import api, scene as hscene
from ._report import guarded
from .index_ops import _OnVolume, _volume

PRESET_ITEMS = [(p, p, f"The transfer function preset {p!r}") for p in hyvol.tf.preset_names()]


class HYVOL_OT_tf_preset(_OnVolume, bpy.types.Operator):
    """Replace the transfer function's ramp with a hyvol preset (the value range stays)"""
    bl_idname = "hyvol.tf_preset"
    bl_label = "TF Preset"
    bl_options = {"REGISTER", "UNDO"}

    preset: bpy.props.EnumProperty(name="Preset", items=PRESET_ITEMS, description="The preset that replaces the ramp")

    def execute(self, context):
        obj = _volume(context)
        if guarded(self, lambda: api.set_tf_preset(obj, self.preset) or True) is None:
            return {"CANCELLED"}
        self.report({"INFO"}, f"HyVol: TF preset {self.preset}")
        return {"FINISHED"}


class HYVOL_OT_tf_import(_OnVolume, bpy.types.Operator, ImportHelper):
    """Load a transfer function JSON ({"range": [...], "rgba": [...]}) into the ramp"""
    bl_idname = "hyvol.tf_import"
    bl_label = "Import TF"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".json"
    filter_glob: bpy.props.StringProperty(default="*.json", options={"HIDDEN"})

    def execute(self, context):
        obj = _volume(context)
        err = guarded(self, lambda: api.set_tf(obj, hyvol.TransferFunction.load(self.filepath)))
        if err is None:
            return {"CANCELLED"}
        if err > 0:
            self.report({"WARNING"}, f"HyVol: the TF has more points than a ramp holds; fitted with "
                                     f"32, largest deviation {err:.4f}")
        else:
            self.report({"INFO"}, f"HyVol: TF loaded from {self.filepath}")
        return {"FINISHED"}


class HYVOL_OT_tf_export(_OnVolume, bpy.types.Operator, ExportHelper):
    """Write the ramp as a transfer function JSON (256 entries)"""
    bl_idname = "hyvol.tf_export"
    bl_label = "Export TF"

    filename_ext = ".json"
    filter_glob: bpy.props.StringProperty(default="*.json", options={"HIDDEN"})

    def execute(self, context):
        obj = _volume(context)
        ok = guarded(self, lambda: api.get_tf(obj).save(self.filepath) or True)
        if ok is None:
            return {"CANCELLED"}
        self.report({"INFO"}, f"HyVol: TF written to {self.filepath}")
        return {"FINISHED"}


class HYVOL_OT_tf_range_from_data(_OnVolume, bpy.types.Operator):
    """Set the value range to the volume's data range (the type's range for 8-bit data)"""
    bl_idname = "hyvol.tf_range_from_data"
    bl_label = "Range from Data"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        obj = _volume(context)
        rng = guarded(self, lambda: hyvol.tf.value_range_for(hscene.volume(obj)))
        if rng is None:
            return {"CANCELLED"}
        obj.hyvol.tf_range = rng
        self.report({"INFO"}, f"HyVol: value range [{rng[0]:g}, {rng[1]:g}]")
        return {"FINISHED"}


CLASSES = (HYVOL_OT_tf_preset, HYVOL_OT_tf_import, HYVOL_OT_tf_export, HYVOL_OT_tf_range_from_data)
