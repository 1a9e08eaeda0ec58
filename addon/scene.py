"""Blender data to engine objects: a hyvol volume object's Volume, TF, Index and device.

An object is a hyvol volume when ``obj.hyvol.is_volume`` is set; its mesh is the volume
box in volume space and its world matrix places volume space in the scene.
"""
from __future__ import annotations

import os

import bpy
import hyvol

from . import cache, preferences, tframp


def data_cache() -> cache.DataCache:
    """The engine-side cache, sized as the preferences say now."""
    prefs = preferences.get()
    if prefs is not None:
        cache.CACHE.max_bytes = int(prefs.cache_mib) << 20
    return cache.CACHE


def is_volume(obj) -> bool:
    return obj is not None and getattr(obj, "hyvol", None) is not None and obj.hyvol.is_volume


def source_path(obj) -> str:
    """The absolute path of the object's file (its ``gen:`` recipe for a generated volume)."""
    s = obj.hyvol
    if s.kind == "GENERATED":
        return s.source
    data = s.source_file
    if data is not None:
        return os.path.normpath(bpy.path.abspath(data.filepath, library=data.library))
    return os.path.normpath(bpy.path.abspath(s.source, library=obj.library))   # saved before source_file existed


def cache_key(obj) -> tuple:
    """What identifies the object's voxels in the cache: its source, reading settings and file stamp."""
    s = obj.hyvol
    path = source_path(obj)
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


def volume(obj) -> hyvol.Volume:
    """The object's volume from the cache, read from its source on the first use after a (re)load."""
    obj = getattr(obj, "original", obj)
    return data_cache().volume(cache_key(obj), lambda: hyvol.load(source_path(obj), **load_settings(obj)))


def transfer_function(obj) -> hyvol.TransferFunction:
    return tframp.to_tf(getattr(obj, "original", obj))


def index(obj, tf=None, build=None):
    """The object's index for its method, built or brought up to date with ``tf``."""
    obj = getattr(obj, "original", obj)
    vol = volume(obj)
    tf = tf or transfer_function(obj)
    method = obj.hyvol.method
    return data_cache().index(cache_key(obj), tf, method, build or (lambda: hyvol.build(vol, tf, method)))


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


def renderer(obj, tf, backend: str):
    """The object's renderer on ``backend`` (cuda or cpu); a new one starts with ``tf`` (a kept
    one gets it from the caller, under its lock: see frame.render).

    The CPU engine filters in software only, so the object's filter applies on CUDA.
    """
    obj = getattr(obj, "original", obj)
    method = obj.hyvol.method
    # naive skips nothing and needs no index; auto renders with the method its index chose.
    src = volume(obj) if method == "naive" else index(obj, tf)
    filt = obj.hyvol.filter if backend == "cuda" else "sw"
    return data_cache().renderer(cache_key(obj), method, backend, filt,
                                 lambda: hyvol.Renderer(src, tf, getattr(src, "method", method), backend, filt))


def cached_index(obj):
    obj = getattr(obj, "original", obj)
    return data_cache().peek_index(cache_key(obj), obj.hyvol.method)


def index_is_current(obj) -> bool:
    """Whether the cached index matches the ramp as it is now (False when there is none)."""
    idx = cached_index(obj)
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


def render_volumes(depsgraph) -> list:
    """``(object, world matrix)`` of every hyvol volume the render shows: the objects themselves
    and their instances (collection instances, geometry nodes, particles).

    An instance's evaluated object is a temporary copy that the next step of the iteration
    overwrites, so the original object and a copy of the matrix are taken while iterating.
    """
    return [(inst.object.original, inst.matrix_world.copy()) for inst in depsgraph.object_instances
            if is_volume(inst.object.original) and inst.show_self]
