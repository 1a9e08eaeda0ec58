"""The engine-side data cache: loaded volumes and their indexes (no bpy here).

A .blend keeps only where a volume came from and its settings; the voxels and the index
live here, keyed by that description (and the file's size and modification time, so an
edited file reloads). A reopened scene finds the cache empty and reloads on first use.
Least recently used entries are dropped once the cache holds more than ``max_bytes``.

The viewport's worker, the F12 render thread and operators share it: one lock guards the
entries (held only for moments, so a panel peeking at an index never waits on a read),
and one lock per key makes a volume, index or renderer once while its other users wait.
"""
from __future__ import annotations

import os
import threading
from collections import OrderedDict


class _Entry:
    __slots__ = ("volume", "indexes", "renderers")

    def __init__(self, volume):
        self.volume = volume
        self.indexes = {}     # method -> Index
        self.renderers = {}   # (method, backend, filter) -> Renderer (device state kept across frames)

    @property
    def nbytes(self) -> int:
        n = int(self.volume.nbytes)
        for idx in self.indexes.values():
            n += int(getattr(idx, "stats", {}).get("index_bytes", 0) or 0)
        return n


class DataCache:
    def __init__(self, max_bytes: int = 4 << 30):
        self.max_bytes = int(max_bytes)
        self._entries: OrderedDict = OrderedDict()
        self._lock = threading.RLock()
        self._making: dict = {}       # key -> the lock of whoever makes something for it

    def _key_lock(self, key) -> threading.RLock:
        with self._lock:
            return self._making.setdefault(key, threading.RLock())

    def _touch(self, key):
        with self._lock:
            self._entries.move_to_end(key)
            self._evict(keep=key)

    def volume(self, key, load):
        """The volume cached under ``key``, loaded with ``load()`` on a miss."""
        entry = self._entries.get(key)
        if entry is None:
            with self._key_lock(key):
                entry = self._entries.get(key)
                if entry is None:
                    entry = _Entry(load())
                    with self._lock:
                        self._entries[key] = entry
        self._touch(key)
        return entry.volume

    def index(self, key, tf, method: str, build):
        """The index of the volume under ``key`` for ``method``, brought up to date with ``tf``.

        ``build()`` makes a new one on a miss; a cached index whose TF differs is updated
        in place with ``update_tf`` (the engine's cheap path for TF edits; under the index's
        lock, so a renderer reading it meanwhile sees the one TF or the other).
        """
        entry = self._entries[key]
        idx = entry.indexes.get(method)
        if idx is None:
            with self._key_lock(key):
                idx = entry.indexes.get(method)
                if idx is None:
                    idx = entry.indexes[method] = build()
                    self._touch(key)
                    return idx
        if idx.tf.fingerprint() != tf.fingerprint():
            idx.update_tf(tf)
        self._touch(key)
        return idx

    def renderer(self, key, method: str, backend: str, filter: str, make):
        """A renderer of the volume under ``key`` kept across frames (device state included).
        ``make()`` builds one around the cached index of ``method``. The caller sets its TF
        under ``Renderer.lock`` for each frame (a TF change uploads only what changed).
        """
        entry = self._entries[key]
        rkey = (method, backend, filter)
        with self._key_lock(key):
            r = entry.renderers.get(rkey)
            if r is None or (entry.indexes.get(method) is not None and r.index is not entry.indexes[method]):
                r = entry.renderers[rkey] = make()
        return r

    def peek_volume(self, key):
        entry = self._entries.get(key)
        return entry.volume if entry else None

    def peek_index(self, key, method: str):
        entry = self._entries.get(key)
        return entry.indexes.get(method) if entry else None

    def forget(self, key) -> None:
        with self._lock:
            self._entries.pop(key, None)

    def clear(self) -> None:
        with self._lock:
            self._entries.clear()

    def __len__(self):
        return len(self._entries)

    def _evict(self, keep):
        with self._lock:
            total = sum(e.nbytes for e in list(self._entries.values()))
            for key in list(self._entries):
                if total <= self.max_bytes:
                    break
                if key == keep:
                    continue
                total -= self._entries.pop(key).nbytes
                self._making.pop(key, None)


def file_stamp(path: str) -> tuple:
    """What tells a changed file apart: size and modification time (``()`` for no file)."""
    try:
        st = os.stat(path)
    except OSError:
        return ()
    return (st.st_size, st.st_mtime_ns)


CACHE = DataCache()
