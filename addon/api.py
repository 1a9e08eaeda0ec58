"""HyVol's Python API for scripted scenes; the operators (``bpy.ops.hyvol.*``) call these.

From a script, with the extension installed from the user repository::

    from bl_ext.user_default.hyvol import api
    obj = api.add_volume("gen:nbody:128")                 # or a .raw/.vdb/.npy path
    api.set_tf_preset(obj, "sparse-simulation")
    api.build_index(obj, "hybrid-pc")                     # optional: F12 builds on demand
    api.look_at(bpy.context.scene.camera, obj)
    bpy.context.scene.render.engine = "HYVOL"
    bpy.ops.render.render(write_still=True)

Every function raises a ``hyvol.HyvolError`` subclass with a one-line message on bad
input and leaves the scene as it was.
"""
from __future__ import annotations

import json
import math
import os

import numpy as np
import bpy
import mathutils
import hyvol
import hyvol.files
import hyvol.sequence
from hyvol import vdb

from . import job as hjob, leaves, scene as hscene, tframp


def _kind(source: str) -> str:
    if source.startswith("gen:"):
        return "GENERATED"
    ext = os.path.splitext(source)[1].lower()
    return {".raw": "RAW", ".vdb": "VDB", ".nvdb": "VDB", ".npy": "NPY"}.get(ext, "RAW")


def add_volume(source, *, dims=None, dtype=None, spacing=None, grid=None, name=None,
               parent=None, relative=None, context=None, file_data=None, sequence=None) -> bpy.types.Object:
    """Load a volume and add it to the scene as a hyvol volume object (made active).

    ``source`` is a .raw, .vdb, .nvdb or .npy path or ``gen:KIND[:N[:SEED]]``. The volume is
    read before anything in the scene changes, so a bad file leaves the scene untouched. The
    object's world matrix maps volume space into the scene; a VDB's transform becomes its
    location and rotation (relative to ``parent`` when given).

    A numbered file plays as a sequence, one file per frame, when ``source`` names it with
    ``#`` (``smoke_####.vdb``: the files found) or ``sequence`` is true (the consecutive
    files from this one on) or a count (that many of them). As Blender's own Volume import
    does, frame 1 shows the first, and the datablock's sequence settings can change that.

    A file's path is kept as Blender keeps its own: relative to the saved .blend (``//``)
    when ``relative`` is true (default: the Relative Paths preference), else absolute;
    ``file_data`` names an existing Volume datablock to read the path from instead.
    """
    load, add = volume_import(source, dims=dims, dtype=dtype, spacing=spacing, grid=grid, name=name,
                              parent=parent, relative=relative, context=context, file_data=file_data,
                              sequence=sequence)
    return add(load())


def volume_import(source, *, dims=None, dtype=None, spacing=None, grid=None, name=None,
                  parent=None, relative=None, context=None, file_data=None, sequence=None):
    """``add_volume`` in two steps, ``(load, add)``: ``load()`` reads the volume and touches no
    Blender data (any thread: the import operators run it on a worker with progress and
    Esc); ``add(volume)`` then puts it in the scene (main thread) and returns the object.
    Arguments as ``add_volume``'s; they are checked here, before anything is read."""
    context = context or bpy.context
    hscene.data_cache()         # the preferences' memory budget, before anything is read
    source = str(source)
    kind = _kind(source)
    path = source if kind == "GENERATED" else os.path.normpath(bpy.path.abspath(source))
    run = None if kind == "GENERATED" or file_data is not None else _sequence_run(path, sequence)
    if run is not None:
        seq, first, count = run
        path = source = seq.path(first)
    if kind == "VDB" and not grid and path.lower().endswith(".vdb"):
        grid = default_grid(path)
    load = lambda: hyvol.load(path, dims=dims, dtype=dtype, spacing=spacing, grid=grid)
    return load, lambda vol: _add_loaded(vol, context, source, kind, path, run, grid, name, parent, relative, file_data)


def _add_loaded(vol, context, source, kind, path, run, grid, name, parent, relative, file_data):
    obj = _new_volume_object(context, name or vol.name or "HyVol", vol, parent, hscene.placement_matrix(kind, vol))
    s = obj.hyvol
    s.is_volume, s.kind = True, kind
    if kind == "GENERATED":
        s.source = source
    else:
        s.source_file = file_data or _file_datablock(source, relative, context)
        if run is not None:
            _, first, count = run
            data = s.source_file
            data.is_sequence = True
            data.frame_start, data.frame_offset, data.frame_duration = 1, first - 1, count
    s.dims, s.dtype, s.spacing = vol.dims, vol.dtype, vol.spacing
    s.grid = grid or ""
    s.placed = [x for row in hscene.placement_matrix(kind, vol) for x in row]
    if hscene.source_path(obj) == path:
        hscene.data_cache().volume(hscene.cache_key(obj), lambda: vol)
    s.tf_range = hyvol.tf.value_range_for(vol)
    tframp.set_preset(obj, hyvol.tf.preset_for(vol))
    return obj


def _sequence_run(path, sequence):
    """``(Sequence, first number, count)`` of the files ``path`` plays, or None for one file.

    ``smoke_####.vdb``: the run of consecutive numbers from the first file found. A numbered
    file with ``sequence`` true: the run from it on; with ``sequence`` a number: that many
    files from it (Blender's importer plays the selected files this way)."""
    named = "#" in os.path.basename(path)
    if not (named or sequence):
        return None
    seq = hyvol.sequence.Sequence.parse(path)
    if seq is None:
        raise hyvol.errors.VolumeError(f"{os.path.basename(path)} has no frame number to play as a sequence "
                                       "(name the files like smoke_0001.vdb)")
    numbers = set(seq.numbers())
    if not numbers:
        raise hyvol.errors.VolumeError(f"no file of the sequence {seq.pattern} exists")
    if named:
        start = min(numbers)
    else:
        start = next(n for n in sorted(numbers) if os.path.samefile(seq.path(n), path))
    count = 1
    while start + count in numbers and (sequence is True or named or count < int(sequence)):
        count += 1
    return seq, start, count


def blend_path(path: str, relative=None, context=None) -> str:
    """``path`` as Blender stores a file path: ``//`` + relative to the .blend when the file is
    saved and ``relative`` (default: the Relative Paths preference), else absolute. An
    unsaved file's paths stay absolute until the first save makes them relative."""
    if path.startswith("//"):
        return path
    path = os.path.abspath(path)
    if relative is None:
        relative = (context or bpy.context).preferences.filepaths.use_relative_paths
    if relative and bpy.data.is_saved:
        try:
            return bpy.path.relpath(path)
        except ValueError:   # another drive than the .blend's
            return path
    return path


def _file_datablock(source, relative, context) -> bpy.types.Volume:
    data = bpy.data.volumes.new(os.path.basename(source))
    data.filepath = blend_path(source, relative, context)
    return data


def default_grid(path) -> str:
    """The grid of a VDB file read by default: the first float grid, else the first that
    converts (integers to float, vectors to their length)."""
    return vdb.default_grid(path)


def readable_grids(path) -> list[tuple[str, str]]:
    """``(name, value type)`` of the grids of a VDB file that hyvol renders or converts."""
    return [(n, k) for n, k in vdb.grids(path) if k in vdb.FLOAT_TYPES or k in vdb.CONVERTED]


def _new_volume_object(context, name, vol, parent, placement):
    mesh = leaves.wire_mesh(name, [[0, 0, 0, *vol.dims]], vol.spacing)
    obj = bpy.data.objects.new(name, mesh)
    context.collection.objects.link(obj)
    obj.display_type = "WIRE"
    if parent is not None:
        obj.parent = parent
        obj.matrix_parent_inverse.identity()
    obj.matrix_basis = mathutils.Matrix(placement.tolist())
    for o in list(context.view_layer.objects.selected):
        if o is not None:       # an object removed since the view layer last updated
            o.select_set(False)
    context.view_layer.objects.active = obj
    obj.select_set(True)
    return obj


def from_volume_object(vobj, grid=None, context=None) -> bpy.types.Object:
    """A hyvol volume for a Blender Volume object's .vdb, parented to it so it follows it.

    It reads the path from the Volume's own datablock, so the two share one path.
    """
    if vobj is None or vobj.type != "VOLUME":
        raise hyvol.errors.VolumeError("select a Blender Volume object (one that shows a .vdb file)")
    vdata = vobj.data
    if not vdata.filepath:
        raise hyvol.errors.VolumeError(f"{vobj.name} has no .vdb file")
    path = bpy.path.abspath(vdata.filepath, library=vdata.library)
    if vdata.is_sequence:
        # The file this frame shows (the first one where it shows none): the two play in step.
        seq = hyvol.sequence.Sequence.parse(os.path.normpath(path))
        if seq is not None:
            number = hyvol.sequence.blender_file_number(
                (context or bpy.context).scene.frame_current, vdata.frame_start, vdata.frame_offset,
                vdata.frame_duration, vdata.sequence_mode)
            path = seq.path(vdata.frame_offset + 1 if number is None else number)
    return add_volume(path, grid=grid, name=f"{vobj.name} hyvol", parent=vobj, context=context, file_data=vdata)


def data_range(obj) -> tuple[float, float]:
    """The smallest and largest voxel value of the object's volume."""
    _check(obj)
    return hscene.volume(obj).value_range


def set_tf_preset(obj, name: str, value_range=None) -> None:
    _check(obj)
    tframp.set_preset(obj, name, value_range)


def set_tf(obj, tf: hyvol.TransferFunction) -> float:
    """Show ``tf`` in the object's ramp; returns the ramp's largest deviation (0 when exact)."""
    _check(obj)
    return tframp.set_tf(obj, tf)


def get_tf(obj) -> hyvol.TransferFunction:
    _check(obj)
    return tframp.to_tf(obj)


def build_index(obj, method=None, progress=None):
    """Build (or bring up to date) the object's index; its stats are stored on the object.
    ``progress(fraction)`` hears how far the reading and the build are."""
    work, store = index_build(obj, method)
    with hyvol.progress.watch(progress=progress):
        return store(work())


def index_build(obj, method=None):
    """``build_index`` in two steps, ``(work, store)``: ``work()`` reads the volume and builds
    the index without Blender's data (any thread, under a ``hyvol.progress`` watch);
    ``store(index)`` keeps its stats on the object (main thread)."""
    _check(obj)
    if method is not None:
        if method not in hyvol.METHODS:
            raise hyvol.errors.MethodError(f"unknown method {method!r} (choose from {', '.join(hyvol.METHODS)})")
        obj.hyvol.method = method
    if obj.hyvol.method == "naive":
        raise hyvol.errors.MethodError("method naive skips nothing and has no index to build")
    vjob = hscene.volume_job(obj)
    name = obj.name

    def work():
        task = hyvol.progress.current()
        with task.span(0.0, 0.3, "reading"):
            hjob.volume(vjob)
        with task.span(0.3, 1.0, "building the index"):
            return hjob.index(vjob)

    def store(idx):
        target = bpy.data.objects.get(name)
        if target is None:            # deleted while the index was built
            return idx
        vol = hjob.volume(vjob)
        stats = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in dict(idx.stats).items()}
        stats.setdefault("method", idx.method)
        stats["volume"] = vol.name
        target.hyvol.stats = json.dumps(stats)
        if target.hyvol.leaves_object is not None and target.hyvol.leaves_object.name in bpy.data.objects:
            # Leaves already on show follow the rebuilt index.
            leaves.show(target, np.asarray(idx.leaves), vol.spacing)
        return idx

    return work, store


def show_leaves(obj) -> bpy.types.Object:
    """The index's leaf boxes as one wireframe mesh object parented to ``obj``."""
    _check(obj)
    idx = hscene.cached_index(obj) if hscene.index_is_current(obj) else build_index(obj)
    if idx.method == "grid":
        raise hyvol.errors.MethodError("method grid builds no k-d tree: there are no leaves to show")
    return leaves.show(obj, np.asarray(idx.leaves), hscene.volume(obj).spacing)


def export_stats(obj, filepath) -> dict:
    _check(obj)
    if not obj.hyvol.stats:
        build_index(obj)
    stats = json.loads(obj.hyvol.stats)
    try:
        hyvol.files.write_json(filepath, stats)    # whole or not at all
    except OSError as e:
        raise hyvol.errors.HyvolError(f"cannot write stats to {filepath}: {e.strerror or e}") from None
    return stats


def look_at(cam_obj, target, distance=None, direction=(1.0, -0.8, 0.6)) -> None:
    """Point ``cam_obj`` at a hyvol volume's centre from ``direction`` (scene units)."""
    _check(target)
    m = target.matrix_world
    ext = mathutils.Vector(hscene.volume(target).extent)
    centre = m @ (0.5 * ext)
    radius = 0.5 * (m.to_3x3() @ ext).length
    d = mathutils.Vector(direction).normalized()
    if distance is None:
        fov = cam_obj.data.angle if cam_obj.data.type == "PERSP" else math.radians(40)
        distance = radius / math.sin(0.5 * fov) * 1.05
    cam_obj.location = centre + d * distance
    cam_obj.rotation_euler = (-d).to_track_quat("-Z", "Y").to_euler()
    if cam_obj.data.type == "ORTHO":
        cam_obj.data.ortho_scale = 2.1 * radius


def _check(obj):
    if not hscene.is_volume(obj):
        name = getattr(obj, "name", None)
        raise hyvol.errors.VolumeError(f"{name!r} is not a HyVol volume object" if name else "no HyVol volume object")
