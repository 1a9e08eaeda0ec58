"""What one hyvol object contributes to a frame, as plain data, and the work it takes (no bpy).

Blender's data may be read only on the main thread, while reading a volume, building its
index and marching its rays take from milliseconds to minutes. So the main thread reads an
object's settings once into a ``VolumeJob`` (``scene.volume_job``) and everything heavy
runs from the job, on whichever thread: the viewport's worker, the F12 render thread, an
operator. A job holds one TF and one placement, so a frame rendered from it never mixes
two states, whatever the user edits meanwhile.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import hyvol
from hyvol import sequence

from . import cache

#: The next frames of playing sequences, read and indexed while this one renders.
READ_AHEAD = sequence.ReadAhead(keep=2)
#: The renderer of each playing sequence, by (object, method, backend, filter).
PLAYING: dict = {}


@dataclasses.dataclass(frozen=True, eq=False)
class VolumeJob:
    name: str                 # the object's full name (sequences keep one renderer per object)
    key: tuple                # the cache key of its voxels at this frame (scene.cache_key)
    path: str                 # the file to read, or a ``gen:`` recipe
    settings: dict            # the arguments of ``hyvol.load``
    kind: str                 # RAW, VDB, GENERATED, ...
    placed: np.ndarray        # (4, 4) the placement the object was made with (zeros: none kept)
    matrix_world: np.ndarray  # (4, 4) the object's (or instance's) world matrix
    method: str
    filter: str               # the object's filter; the CPU backend filters in software only
    backend: str              # cuda or cpu
    tf: hyvol.TransferFunction
    step: float
    ert: float
    sequence: bool            # one file per frame

    @property
    def renderer_filter(self) -> str:
        return self.filter if self.backend == "cuda" else "sw"


def volume(job: VolumeJob) -> hyvol.Volume:
    """The job's volume from the cache, read on the first use after a (re)load or taken from
    the read-ahead."""
    data = cache.CACHE
    if data.peek_volume(job.key) is None:
        _from_read_ahead(job.key)
    return data.volume(job.key, lambda: hyvol.load(job.path, **job.settings))


def _from_read_ahead(key) -> None:
    ahead = READ_AHEAD.take(key)     # waits for a read still under way
    if ahead is not None:
        vol, idx, method = ahead
        cache.CACHE.volume(key, lambda: vol)
        if idx is not None:
            cache.CACHE.index(key, idx.tf, method, lambda: idx)


def index(job: VolumeJob, build=None):
    """The job's index for its method, built or brought up to date with its TF."""
    vol = volume(job)
    return cache.CACHE.index(job.key, job.tf, job.method,
                             build or (lambda: hyvol.build(vol, job.tf, job.method)))


def renderer(job: VolumeJob):
    """The job's renderer; a new one starts with the job's TF (a kept one gets it from the
    caller, under its lock: see frame.render)."""
    # naive skips nothing and needs no index; auto renders with the method its index chose.
    src = volume(job) if job.method == "naive" else index(job)
    filt = job.renderer_filter
    make = lambda: hyvol.Renderer(src, job.tf, getattr(src, "method", job.method), job.backend, filt)
    if job.sequence:
        # One renderer per playing object, handed each frame's volume: its device buffers
        # carry over instead of one set per frame.
        rkey = (job.name, job.method, job.backend, filt)
        r = PLAYING.get(rkey)
        if r is None:
            r = PLAYING[rkey] = make()
        elif src is not r.index and src is not r.volume:
            with r.lock:
                r.set_tf(job.tf)
                r.set_source(src, getattr(src, "method", job.method))
        return r
    return cache.CACHE.renderer(job.key, job.method, job.backend, filt, make)


#: Blender before 5.0 draws VDB voxel i as the cell [i, i + 1], half a voxel from OpenVDB's
#: convention, [i - 0.5, i + 0.5], which hyvol reads VDBs in and Blender 5 draws them in.
VDB_CELLS_START_AT_INDEX = False    # set by scene.py from bpy.app.version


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


def world_matrix(job: VolumeJob) -> np.ndarray:
    """The world matrix of the job's volume space: a sequence's frames differ in box (a
    simulation grows), so each is placed by its own origin relative to the one the object
    was made with."""
    m = np.asarray(job.matrix_world, dtype=np.float64)
    if not job.placed.any():        # saved before placements were kept: the object's matrix holds
        return m
    here = placement_matrix(job.kind, volume(job))
    if np.array_equal(job.placed, here):
        return m
    return m @ (np.linalg.inv(job.placed) @ here)
