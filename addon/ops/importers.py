"""Operators that bring volumes into the scene: raw, VDB, a Blender Volume object, generated."""
import os

import bpy
import hyvol
import hyvol.sequence
from bpy_extras.io_utils import ImportHelper

from .. import api
from ..props import DTYPE_ITEMS
from ._background import ModalWork
from ._report import guarded


class _FileImport(ModalWork, ImportHelper):
    """A file browser import that keeps the path as Blender's own importers do; the file is
    read on a worker (progress, Esc) once picked in the browser."""
    work_label = "reading the volume"
    relative_path: bpy.props.BoolProperty(
        name="Relative Path", default=True,
        description="Keep the file's path relative to the .blend file (once the .blend is saved)")

    def invoke(self, context, event):
        if not self.properties.is_property_set("relative_path"):
            self.relative_path = context.preferences.filepaths.use_relative_paths
        self.run_modal = True
        return ImportHelper.invoke(self, context, event)

    def relative(self):
        """The operator's choice, or None (the preference) when a script did not set it."""
        return self.relative_path if self.properties.is_property_set("relative_path") else None


def _plan(op, source, **kw):
    """The import as ModalWork's ``(work, finish)``: read the volume, then add its object."""
    steps = guarded(op, lambda: api.volume_import(source, **kw))
    if steps is None:
        return None
    load, add = steps
    return load, lambda vol: _finish(op, guarded(op, lambda: add(vol)))


def _finish(op, obj):
    if obj is None:
        return {"CANCELLED"}
    nx, ny, nz = obj.hyvol.dims
    op.report({"INFO"}, f"HyVol: added {obj.name} ({nx}x{ny}x{nz} {obj.hyvol.dtype})")
    return {"FINISHED"}


class HYVOL_OT_import_raw(_FileImport, bpy.types.Operator):
    """Import a raw voxel file as a HyVol volume (dims and type from NAME_XxYxZ_TYPE.raw)"""
    bl_idname = "hyvol.import_raw"
    bl_label = "Import Raw Volume"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".raw"
    filter_glob: bpy.props.StringProperty(default="*.raw", options={"HIDDEN"})
    dims: bpy.props.IntVectorProperty(name="Dims", size=3, min=1, default=(256, 256, 256),
                                      description="Voxels along x, y, z")
    dtype: bpy.props.EnumProperty(name="Type", items=DTYPE_ITEMS, default="uint8",
                                  description="The type of each voxel in the file (little endian)")
    spacing: bpy.props.FloatVectorProperty(name="Spacing", size=3, min=1e-9, default=(1.0, 1.0, 1.0),
                                           precision=4, description="Voxel size along x, y, z")
    use_name: bpy.props.BoolProperty(
        name="Dims and Type from Name", default=True,
        description="Take dims and type from a NAME_XxYxZ_TYPE.raw file name when it has that form")

    def check(self, context):
        # Prefill from the name as the user picks files; the fields stay editable.
        parsed = hyvol.io.parse_raw_name(self.filepath)
        if self.use_name and parsed is not None:
            _, dims, dtype = parsed
            changed = tuple(self.dims) != dims or self.dtype != dtype
            self.dims = dims
            if dtype in {item[0] for item in DTYPE_ITEMS}:
                self.dtype = dtype
            return changed
        return False

    def begin(self, context):
        parsed = hyvol.io.parse_raw_name(self.filepath) if self.use_name else None
        given = self.properties
        # An explicitly set field beats the name; the name beats the defaults.
        dims = tuple(self.dims) if (given.is_property_set("dims") or parsed is None) else None
        dtype = self.dtype if (given.is_property_set("dtype") or parsed is None) else None
        return _plan(self, self.filepath, dims=dims, dtype=dtype, spacing=tuple(self.spacing),
                     relative=self.relative(), context=context)


_GRID_ITEMS = {}   # path -> enum items; Blender needs the item strings kept alive
_NO_GRID = "NONE"


def _grid_items(self, context):
    path = bpy.path.abspath(self.filepath)
    stamp = (path, os.path.getmtime(path)) if os.path.isfile(path) else (path, None)
    if stamp not in _GRID_ITEMS:
        why = "this file holds no grid hyvol can render"
        try:
            found = api.readable_grids(path) if stamp[1] is not None and path.lower().endswith(".vdb") else []
        except hyvol.HyvolError as e:
            found, why = [], str(e)
        _GRID_ITEMS[stamp] = [(g, g, f"{kind} grid {g!r}") for g, kind in found] or [(_NO_GRID, "No Grids", why)]
    return _GRID_ITEMS[stamp]


class HYVOL_OT_import_vdb(_FileImport, bpy.types.Operator):
    """Import a float grid of an OpenVDB file as a HyVol volume"""
    bl_idname = "hyvol.import_vdb"
    bl_label = "Import OpenVDB Volume"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".vdb"
    filter_glob: bpy.props.StringProperty(default="*.vdb;*.nvdb", options={"HIDDEN"})
    files: bpy.props.CollectionProperty(type=bpy.types.OperatorFileListElement, options={"HIDDEN", "SKIP_SAVE"})
    directory: bpy.props.StringProperty(subtype="DIR_PATH", options={"HIDDEN", "SKIP_SAVE"})
    grid: bpy.props.EnumProperty(name="Grid", items=_grid_items,
                                 description="The grid to read (float grids as they are, integer grids as float, "
                                             "vector grids as their length)")
    use_sequence: bpy.props.BoolProperty(
        name="Sequence", default=False,
        description="Play the numbered files beside this one (smoke_0001.vdb, smoke_0002.vdb, ...) as an "
                    "animation, one file per frame, as selecting several of them does")

    def begin(self, context):
        grid = None if self.grid == _NO_GRID else self.grid
        path, sequence = self.filepath, self.use_sequence
        picked = [f.name for f in self.files if f.name]
        if len(picked) > 1:
            # As Blender's Volume import: the selected files from the lowest number on, while consecutive.
            path, sequence = _selected_run(self.directory or os.path.dirname(self.filepath), picked)
        return _plan(self, path, grid=grid, relative=self.relative(), context=context, sequence=sequence)


def _selected_run(folder, names):
    """The first of the selected numbered files and how many consecutive ones follow it."""
    numbered = {}
    for name in names:
        seq = hyvol.sequence.Sequence.parse(os.path.join(folder, name))
        if seq is not None:
            number = int(name[len(os.path.basename(seq.head)):len(name) - len(seq.tail)])
            numbered[number] = os.path.join(folder, name)
    if not numbered:
        return os.path.join(folder, names[0]), False
    first = min(numbered)
    count = 1
    while first + count in numbered:
        count += 1
    return numbered[first], count


class HYVOL_OT_from_volume_object(bpy.types.Operator):
    """Render the active Blender Volume object's .vdb with HyVol (adds a HyVol volume that follows it)"""
    bl_idname = "hyvol.from_volume_object"
    bl_label = "HyVol from Volume Object"
    bl_options = {"REGISTER", "UNDO"}

    grid: bpy.props.StringProperty(name="Grid", description="The float grid to read (empty: the first one)")

    def execute(self, context):
        obj = guarded(self, lambda: api.from_volume_object(context.active_object, self.grid or None, context))
        return _finish(self, obj)


class HYVOL_OT_add_generated(ModalWork, bpy.types.Operator):
    """Add a generated volume (the benchmark scenes of hyvol.generate)"""
    work_label = "generating the volume"
    bl_idname = "hyvol.add_generated"
    bl_label = "Add Generated Volume"
    bl_options = {"REGISTER", "UNDO"}

    kind: bpy.props.EnumProperty(name="Kind", items=[
        ("nbody", "N-Body", "Sparse galaxies and filaments"),
        ("clusters-grow", "Clusters (growing)", "Clusters of growing size"),
        ("clusters-many", "Clusters (many)", "Many small clusters"),
        ("sphere-shell", "Sphere Shell", "A hollow sphere"),
        ("box", "Box", "A solid box"),
        ("holes", "Holes", "A block with holes")], default="nbody", description="The generated scene")
    size: bpy.props.IntProperty(name="Size", default=128, min=8, soft_max=1024, description="Voxels per side")
    seed: bpy.props.IntProperty(name="Seed", default=0, min=0, description="Seed of the random scene")

    def begin(self, context):
        return _plan(self, f"gen:{self.kind}:{self.size}:{self.seed}", context=context)


CLASSES = (HYVOL_OT_import_raw, HYVOL_OT_import_vdb, HYVOL_OT_from_volume_object, HYVOL_OT_add_generated)
