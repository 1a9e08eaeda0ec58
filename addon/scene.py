"""Blender data to engine objects: a hyvol volume object's Volume, TF, Index and device.

An object is a hyvol volume when ``obj.hyvol.is_volume`` is set; its mesh is the volume
box in volume space and its world matrix places volume space in the scene.
"""
from __future__ import annotations

import os

import bpy
import numpy as np
import hyvol
import hyvol.limits
from hyvol import sequence

from . import cache, job, preferences, tframp

def data_cache() -> cache.DataCache:
    """The engine-side cache, sized as the preferences say now; the engine's memory budget
    (``hyvol.limits.budget``) follows them too."""
    prefs = preferences.get()
    if prefs is not None:
        cache.CACHE.max_bytes = int(prefs.cache_mib) << 20
        hyvol.limits.budget.max_host_bytes = (int(prefs.max_memory_mib) << 20) or None
    return cache.CACHE


def is_volume(obj) -> bool:
    return obj is not None and getattr(obj, "hyvol", None) is not None and obj.hyvol.is_volume


def current_frame() -> int:
    try:
        return int(bpy.context.scene.frame_current)
    except AttributeError:      # no scene in this context
        return 1


def is_sequence(obj) -> bool:
    data = obj.hyvol.source_file
    return obj.hyvol.kind != "GENERATED" and data is not None and data.is_sequence


def source_path(obj, frame=None) -> str | None:
    """The absolute path of the object's file at ``frame`` (default: the scene's current frame)
    — for a sequence the file that frame shows, None where it shows none — or the ``gen:``
    recipe of a generated volume.

    A sequence plays as its Volume datablock says (frame start, offset, duration and mode),
    so a hyvol volume made from a Blender Volume object plays in step with it.
    """
    s = obj.hyvol
    if s.kind == "GENERATED":
        return s.source
    data = s.source_file
    if data is None:
        return os.path.normpath(bpy.path.abspath(s.source, library=obj.library))   # saved before source_file existed
    path = os.path.normpath(bpy.path.abspath(data.filepath, library=data.library))
    if not data.is_sequence:
        return path
    seq = sequence.Sequence.parse(path)
    if seq is None:
        return path
    number = sequence.blender_file_number(current_frame() if frame is None else frame, data.frame_start,
                                          data.frame_offset, data.frame_duration, data.sequence_mode)
    return None if number is None else seq.path(number)


def _no_file(obj, frame):
    return hyvol.errors.VolumeError(f"{obj.name} shows no file of its sequence at frame "
                                    f"{current_frame() if frame is None else frame}")


def cache_key(obj, frame=None) -> tuple:
    """What identifies the object's voxels in the cache: its source, reading settings and file stamp."""
    s = obj.hyvol
    path = source_path(obj, frame)
    if path is None:
        raise _no_file(obj, frame)
    if s.kind == "RAW":
        return ("RAW", path, cache.file_stamp(path), tuple(s.dims), s.dtype, tuple(round(x, 9) for x in s.spacing))
    if s.kind == "VDB":
        return ("VDB", path, cache.file_stamp(path), s.grid, tuple(round(x, 9) for x in s.spacing))
    return (s.kind, path, cache.file_stamp(path), tuple(round(x, 9) for x in s.spacing))


def load_settings(obj) -> dict:
    """The arguments of ``hyvol.load`` that reproduce this object's volume."""
    s = obj.hyvol
    if s.kind == "RAW":
        return dict(dims=tuple(s.dims), dtype=s.dtype, spacing=tuple(s.spacing))
    if s.kind == "VDB":
        return dict(grid=s.grid or None, spacing=tuple(s.spacing))
    return dict(spacing=tuple(s.spacing))


def volume_job(obj, matrix_world=None, frame=None, backend: str = "cpu", tf=None,
               need_tf: bool = True) -> job.VolumeJob:
    """The object's settings at ``frame`` read into a job (main thread only): what the heavy
    work then needs, without Blender. ``tf`` defaults to the object's ramp (none is read
    without ``need_tf``: the voxels alone need none)."""
    obj = getattr(obj, "original", obj)
    s = obj.hyvol
    data_cache()
    path = source_path(obj, frame)
    if path is None:
        raise _no_file(obj, frame)
    return job.VolumeJob(
        name=obj.name_full, key=cache_key(obj, frame), path=path, settings=load_settings(obj), kind=s.kind,
        placed=np.array(s.placed, dtype=np.float64).reshape(4, 4),
        matrix_world=np.array(obj.matrix_world if matrix_world is None else matrix_world, dtype=np.float64),
        method=s.method, filter=s.filter, backend=backend,
        tf=tf or (transfer_function(obj) if need_tf else None),
        step=float(s.step), ert=float(s.ert), sequence=is_sequence(obj))


def volume(obj, frame=None) -> hyvol.Volume:
    """The object's volume (at ``frame``, for a sequence) from the cache, read from its source
    on the first use after a (re)load, or taken from the read-ahead."""
    return job.volume(volume_job(obj, frame=frame, need_tf=False))


def transfer_function(obj) -> hyvol.TransferFunction:
    return tframp.to_tf(getattr(obj, "original", obj))


def index(obj, tf=None, build=None, frame=None):
    """The object's index for its method, built or brought up to date with ``tf``."""
    return job.index(volume_job(obj, frame=frame, tf=tf), build)


def read_ahead(obj, frame) -> None:
    """Start reading and indexing the file ``obj`` shows at ``frame`` on the read-ahead thread
    (nothing for a single file, a frame showing no file, or one already cached)."""
    obj = getattr(obj, "original", obj)
    if not is_sequence(obj):
        return
    path = source_path(obj, frame)
    if path is None or not os.path.isfile(path):
        return
    key = cache_key(obj, frame)
    if data_cache().peek_volume(key) is not None:
        return
    settings, tf, method = load_settings(obj), transfer_function(obj), obj.hyvol.method

    def work():
        vol = hyvol.load(path, **settings)
        return vol, (None if method == "naive" else hyvol.build(vol, tf, method)), method

    job.READ_AHEAD.submit(key, work)


job.VDB_CELLS_START_AT_INDEX = bpy.app.version < (5, 0)
placement_matrix = job.placement_matrix


def frame_matrix(obj, matrix_world, frame=None) -> np.ndarray:
    """The world matrix of the object's volume space at ``frame`` (see job.world_matrix)."""
    return job.world_matrix(volume_job(obj, matrix_world, frame, need_tf=False))


def resolved_backend(scene, warn=None) -> str:
    """``cuda`` or ``cpu`` for this render, decided once per call.

    ``auto`` takes CUDA where a device works. ``cuda`` where none works renders on the CPU
    too, as Cycles does with a missing GPU, and tells ``warn`` why (a farm's GPU-less
    workers render the frames instead of failing them)."""
    b = backend(scene)
    if b in ("auto", "cuda"):
        from hyvol.rendering import cuda_status
        ok, why = cuda_status()
        if ok:
            return "cuda"
        if b == "cuda" and warn is not None:
            warn(f"no usable CUDA device ({why}); rendering on the CPU")
        b = "cpu"
    return b


def renderer(obj, tf, backend: str, frame=None):
    """The object's renderer on ``backend`` (cuda or cpu); see job.renderer."""
    return job.renderer(volume_job(obj, frame=frame, backend=backend, tf=tf))


def cached_index(obj, frame=None):
    obj = getattr(obj, "original", obj)
    try:
        key = cache_key(obj, frame)
    except hyvol.HyvolError:
        return None
    return data_cache().peek_index(key, obj.hyvol.method)


def index_is_current(obj, frame=None) -> bool:
    """Whether the cached index matches the ramp as it is now (False when there is none)."""
    idx = cached_index(obj, frame)
    if idx is None:
        return False
    try:
        return idx.tf.fingerprint() == transfer_function(obj).fingerprint()
    except hyvol.HyvolError:
        return False


def backend(scene) -> str:
    """The scene's device as the engine's backend name (auto, cuda, cpu)."""
    dev = scene.hyvol.device
    if dev == "PREFS":
        prefs = preferences.get()
        dev = prefs.device if prefs is not None else "AUTO"
    return dev.lower()


def shown_volumes(depsgraph, warn=None) -> list:
    """``(object, instance matrix)`` of every hyvol volume the render shows at the scene's
    frame: the objects themselves and their instances (collection instances, geometry nodes,
    particles). A sequence that shows no file at this frame is left out, as Blender leaves
    out its own.

    An instance's evaluated object is a temporary copy that the next step of the iteration
    overwrites, so the original object and a copy of the matrix are taken while iterating.
    """
    frame = depsgraph.scene.frame_current
    found = [(inst.object.original, np.array(inst.matrix_world, dtype=np.float64))
             for inst in depsgraph.object_instances if is_volume(inst.object.original) and inst.show_self]
    return [(obj, m) for obj, m in found if shows_file(obj, frame, warn)]


def render_jobs(depsgraph, backend: str, warn=None) -> list:
    """One job per volume (and instance) the render shows: everything a frame needs from
    Blender, read now, on the main thread."""
    frame = depsgraph.scene.frame_current
    return [volume_job(obj, m, frame, backend) for obj, m in shown_volumes(depsgraph, warn)]


def render_volumes(depsgraph, warn=None) -> list:
    """``(object, world matrix of its volume space)`` of every volume the render shows."""
    frame = depsgraph.scene.frame_current
    return [(obj, frame_matrix(obj, m, frame)) for obj, m in shown_volumes(depsgraph, warn)]


def shows_file(obj, frame, warn=None) -> bool:
    """Whether the object shows a volume at ``frame``. A sequence shows none outside its frames
    and, as Blender's Volume objects do, none where its file is missing (``warn`` hears why);
    a single file that is missing stays an error."""
    path = source_path(obj, frame)
    if path is None:
        return False
    if is_sequence(obj) and not os.path.isfile(path):
        if warn is not None:
            warn(f"{obj.name} shows nothing at frame {frame}: {os.path.basename(path)} not found")
        return False
    return True
