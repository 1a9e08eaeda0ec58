"""Properties stored in the .blend: a hyvol volume object's source and settings, the scene's device.

The voxel data is never stored here (see cache.py); a saved scene keeps only where the
volume came from, how to read it, and how to render it. A file's path lives in a Blender
Volume datablock (``source_file``) that no object shows, so Blender treats it as it treats
its own Volume objects' paths: relative to the .blend when wanted, remapped on Save As,
converted by File > External Data and found by Find Missing Files.

No property has an ``update=`` callback (see watch.py): the viewport learns of changes
through the message bus.
"""
import bpy
import hyvol
from hyvol.volume import DTYPES

SOURCE_KINDS = [("RAW", "Raw", "A raw voxel file"), ("VDB", "OpenVDB", "A grid of an OpenVDB (.vdb) or NanoVDB (.nvdb) file"),
                ("NPY", "NumPy", "A 3-D .npy array"), ("GENERATED", "Generated", "A generated volume (gen:KIND:N:SEED)")]
METHOD_DESCRIPTIONS = {
    "naive": "Ray marching without skipping (the reference every method equals)",
    "grid": "Min-max grid of 16-voxel cells with a range tree over the transfer function",
    "kd-shallow": "Shallow k-d tree: every ray walks its few sorted leaves",
    "kd-deep": "Deep k-d tree (leaves down to 8 voxels): every ray traverses the tree",
    "hybrid-mm": "Shallow k-d tree plus the min-max grid",
    "hybrid-pc": "Shallow k-d tree plus pre-classified occupancy bits of 16-voxel cells (fastest on sparse data)",
    "auto": "Pick a method from the volume, its occupancy and the transfer function",
}
METHOD_ITEMS = [(m, m, METHOD_DESCRIPTIONS[m]) for m in hyvol.METHODS]
DTYPE_ITEMS = [(t, t, f"{t} voxels") for t in DTYPES]
FILTER_ITEMS = [("hw", "Hardware", "3-D texture hardware trilinear filtering (CUDA)"),
                ("sw", "Software", "Trilinear filtering in float32 arithmetic (CUDA and CPU)")]
DEVICE_ITEMS = [("PREFS", "From Preferences", "The add-on preferences' default device"),
                ("AUTO", "Auto", "CUDA where a CUDA device is present, else the CPU"),
                ("CUDA", "CUDA", "The GPU (CUDA engine); the CPU where no CUDA device works, with a warning"),
                ("CPU", "CPU", "The CPU (Warp)")]


class HyvolVolumeSettings(bpy.types.PropertyGroup):
    is_volume: bpy.props.BoolProperty(name="HyVol Volume", default=False,
                                      description="This object is a volume the HyVol engine renders")
    kind: bpy.props.EnumProperty(name="Kind", items=SOURCE_KINDS, default="RAW",
                                 description="What the voxels are read from")
    source_file: bpy.props.PointerProperty(
        name="File", type=bpy.types.Volume,
        description="The Volume datablock whose file path names the volume's file (no object shows it)")
    source: bpy.props.StringProperty(
        name="Source", description="The generated volume (gen:KIND:N:SEED); files saved by older versions keep "
                                   "their path here")
    dims: bpy.props.IntVectorProperty(name="Dims", size=3, min=1, default=(1, 1, 1),
                                      description="Voxels along x, y, z (raw files)")
    dtype: bpy.props.EnumProperty(name="Type", items=DTYPE_ITEMS, default="uint8",
                                  description="The voxel type of a raw file")
    spacing: bpy.props.FloatVectorProperty(name="Spacing", size=3, min=1e-9, default=(1.0, 1.0, 1.0),
                                           precision=4, description="Voxel size along x, y, z")
    grid: bpy.props.StringProperty(name="Grid", description="The OpenVDB grid read")
    placed: bpy.props.FloatVectorProperty(
        name="Placed Frame", size=16, default=(0.0,) * 16,
        description="Where the volume read at import sits in its file's world (origin and rotation, "
                    "row-major 4x4): a sequence's later frames are placed relative to it")

    method: bpy.props.EnumProperty(name="Method", items=METHOD_ITEMS, default="hybrid-pc",
                                   description="Empty-space skipping method (every one renders the same picture)")
    step: bpy.props.FloatProperty(name="Step", default=1.0, min=0.01, soft_max=4.0, precision=3,
                                  description="Sampling step in voxels")
    ert: bpy.props.FloatProperty(name="Early Termination", default=0.99, min=0.0, max=1.0, precision=3,
                                 description="Stop a ray once its opacity reaches this (1 turns it off)")
    filter: bpy.props.EnumProperty(name="Filter", items=FILTER_ITEMS, default="hw",
                                   description="How the CUDA engine interpolates voxels (the CPU always uses Software)")

    tf_texture: bpy.props.PointerProperty(name="Transfer Function", type=bpy.types.Texture,
                                          description="The color ramp with alpha that classifies the volume")
    tf_range: bpy.props.FloatVectorProperty(name="Value Range", size=2, default=(0.0, 1.0), precision=4,
                                            description="Values mapped to the ramp's left and right ends")
    stats: bpy.props.StringProperty(name="Last Build Stats", description="JSON stats of the last index build")
    leaves_object: bpy.props.PointerProperty(name="Leaves", type=bpy.types.Object,
                                             description="The wireframe object that shows the index's leaves")


class HyvolSceneSettings(bpy.types.PropertyGroup):
    device: bpy.props.EnumProperty(name="Device", items=DEVICE_ITEMS, default="PREFS",
                                   description="Where the scene's HyVol volumes render")
    viewport_scale: bpy.props.FloatProperty(
        name="Viewport Resolution", default=0.5, min=0.1, max=1.0, subtype="FACTOR",
        description="Fraction of the viewport's pixels rendered interactively")


CLASSES = (HyvolVolumeSettings, HyvolSceneSettings)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Object.hyvol = bpy.props.PointerProperty(type=HyvolVolumeSettings, name="HyVol",
                                                       description="HyVol volume settings of this object")
    bpy.types.Scene.hyvol = bpy.props.PointerProperty(type=HyvolSceneSettings, name="HyVol",
                                                      description="HyVol render settings of this scene")


def unregister():
    del bpy.types.Scene.hyvol
    del bpy.types.Object.hyvol
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
