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

from . import cache, preferences, tframp

#: The next frames of playing sequences, read and indexed while this one renders.
READ_AHEAD = sequence.ReadAhead(keep=2)
#: The renderer of each playing sequence, by (object, method, backend, filter).
PLAYING: dict = {}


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


def volume(obj, frame=None) -> hyvol.Volume:
    """The object's volume (at ``frame``, for a sequence) from the cache, read from its source
    on the first use after a (re)load, or taken from the read-ahead."""
    obj = getattr(obj, "original", obj)
    key = cache_key(obj, frame)
    cache = data_cache()
    if cache.peek_volume(key) is None:
        _from_read_ahead(key)
    return cache.volume(key, lambda: hyvol.load(source_path(obj, frame), **load_settings(obj)))


def _from_read_ahead(key) -> None:
    ahead = READ_AHEAD.take(key)     # waits for a read still under way
    if ahead is not None:
        vol, idx, method = ahead
        data_cache().volume(key, lambda: vol)
        if idx is not None:
            data_cache().index(key, idx.tf, method, lambda: idx)


def transfer_function(obj) -> hyvol.TransferFunction:
    return tframp.to_tf(getattr(obj, "original", obj))


def index(obj, tf=None, build=None, frame=None):
    """The object's index for its method, built or brought up to date with ``tf``."""
    obj = getattr(obj, "original", obj)
    vol = volume(obj, frame)
    tf = tf or transfer_function(obj)
    method = obj.hyvol.method
    return data_cache().index(cache_key(obj, frame), tf, method, build or (lambda: hyvol.build(vol, tf, method)))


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

    READ_AHEAD.submit(key, work)


#: Blender before 5.0 draws VDB voxel i as the cell [i, i + 1], half a voxel from OpenVDB's
#: convention, [i - 0.5, i + 0.5], which hyvol reads VDBs in and Blender 5 draws them in.
VDB_CELLS_START_AT_INDEX = bpy.app.version < (5, 0)


def placement_matrix(kind: str, vol) -> np.ndarray:
    """The 4x4 matrix that places the volume's space where this Blender draws the file's
    voxels: its origin and rotation, half a voxel further on Blender 4 for a VDB."""
    m = np.eye(4)
    if vol.rotation is not None:
        m[:3, :3] = vol.rotation
    m[:3, 3] = vol.origin
    if kind == "VDB" and VDB_CELLS_START_AT_INDEX:
        m[:3, 3] += m[:3, :3] @ (0.5 * np.asarray(vol.spacing))
    return m


def frame_matrix(obj, matrix_world, frame=None):
    """The world matrix of the object's volume space at ``frame``: a sequence's frames differ
    in box (a simulation grows), so each is placed by its own origin relative to the first's."""
    vol = volume(obj, frame)
    placed = np.array(obj.hyvol.placed, dtype=np.float64).reshape(4, 4)
    if not placed.any():        # saved before placements were kept: the object's matrix holds
        return matrix_world
    here = placement_matrix(obj.hyvol.kind, vol)
    if np.allclose(placed, here, rtol=0, atol=0):
        return matrix_world
    import mathutils
    return matrix_world @ mathutils.Matrix((np.linalg.inv(placed) @ here).tolist())


def resolved_backend(scene, warn=None) -> str:
    """``cuda`` or ``cpu`` for this render, decided once per call.

    ``auto`` takes CUDA where a device works. ``cuda`` where none works renders on the CPU
    too, as Cycles does with a missing GPU, and tells ``warn`` why (a farm's GPU-less
    workers render the frames instead of failing them)."""
    b = backend(scene)
    if b in ("auto", "cuda"):
        from hyvol.render import cuda_status
        ok, why = cuda_status()
        if ok:
            return "cuda"
        if b == "cuda" and warn is not None:
            warn(f"no usable CUDA device ({why}); rendering on the CPU")
        b = "cpu"
    return b


def renderer(obj, tf, backend: str, frame=None):
    """The object's renderer on ``backend`` (cuda or cpu); a new one starts with ``tf`` (a kept
    one gets it from the caller, under its lock: see frame.render).

    The CPU engine filters in software only, so the object's filter applies on CUDA.
    """
    obj = getattr(obj, "original", obj)
    method = obj.hyvol.method
    # naive skips nothing and needs no index; auto renders with the method its index chose.
    src = volume(obj, frame) if method == "naive" else index(obj, tf, frame=frame)
    filt = obj.hyvol.filter if backend == "cuda" else "sw"
    make = lambda: hyvol.Renderer(src, tf, getattr(src, "method", method), backend, filt)
    if is_sequence(obj):
        # One renderer per playing object, handed each frame's volume: its device buffers
        # carry over instead of one set per frame.
        rkey = (obj.name_full, method, backend, filt)
        r = PLAYING.get(rkey)
        if r is None:
            r = PLAYING[rkey] = make()
        elif src is not r.index and src is not r.volume:
            with r.lock:
                r.set_tf(tf)
                r.set_source(src, getattr(src, "method", method))
        return r
    return data_cache().renderer(cache_key(obj, frame), method, backend, filt, make)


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


def render_volumes(depsgraph, warn=None) -> list:
    """``(object, world matrix)`` of every hyvol volume the render shows at the scene's frame:
    the objects themselves and their instances (collection instances, geometry nodes,
    particles). A sequence that shows no file at this frame is left out, as Blender leaves
    out its own.

    An instance's evaluated object is a temporary copy that the next step of the iteration
    overwrites, so the original object and a copy of the matrix are taken while iterating.
    """
    frame = depsgraph.scene.frame_current
    found = [(inst.object.original, inst.matrix_world.copy()) for inst in depsgraph.object_instances
             if is_volume(inst.object.original) and inst.show_self]
    return [(obj, frame_matrix(obj, m, frame)) for obj, m in found if shows_file(obj, frame, warn)]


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
