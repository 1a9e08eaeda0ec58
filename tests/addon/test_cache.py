"""The add-on's engine-side cache (bpy-free, loaded on its own without Blender)."""
import importlib.util
import pathlib

import numpy as np
import pytest

import hyvol

PATH = pathlib.Path(__file__).resolve().parents[2] / "addon" / "cache.py"


@pytest.fixture(scope="module")
def cache():
    spec = importlib.util.spec_from_file_location("hyvol_addon_cache", PATH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def vol(n):
    return hyvol.Volume(np.zeros((n, n, n), np.uint8))


def test_volumes_load_once_and_least_recently_used_go_first(cache):
    c = cache.DataCache(max_bytes=2 * 32**3)
    loads = []

    def loader(key, n=32):
        return lambda: loads.append(key) or vol(n)

    a = c.volume("a", loader("a"))
    assert c.volume("a", loader("a")) is a and loads == ["a"]
    c.volume("b", loader("b"))
    c.volume("a", loader("a"))          # a is now the most recent
    c.volume("c", loader("c"))          # over budget: b goes, a stays
    assert loads == ["a", "b", "c"]
    c.volume("a", loader("a"))
    assert loads == ["a", "b", "c"]
    c.volume("b", loader("b"))
    assert loads == ["a", "b", "c", "b"]


def test_the_entry_in_use_is_kept_even_over_budget(cache):
    c = cache.DataCache(max_bytes=10)
    v = c.volume("big", lambda: vol(16))
    assert c.volume("big", lambda: pytest.fail("reloaded")) is v and len(c) == 1


def test_index_is_updated_for_a_new_tf_not_rebuilt(cache):
    c = cache.DataCache()
    v = c.volume("g", lambda: hyvol.load("gen:nbody:32:1"))
    tf1 = hyvol.tf.preset("sparse-simulation", v)
    builds = []
    idx = c.index("g", tf1, "hybrid-pc", lambda: builds.append(1) or hyvol.build(v, tf1, "hybrid-pc"))
    tf2 = hyvol.tf.preset("smoke", v)
    again = c.index("g", tf2, "hybrid-pc", lambda: builds.append(1) or hyvol.build(v, tf2, "hybrid-pc"))
    assert again is idx and builds == [1]
    assert idx.tf.fingerprint() == tf2.fingerprint()
    fresh = hyvol.build(v, tf2, "hybrid-pc")
    assert np.array_equal(idx.leaves, fresh.leaves)
    assert c.peek_index("g", "hybrid-pc") is idx and c.peek_index("g", "kd-deep") is None


def test_file_stamp_changes_with_the_file(cache, tmp_path):
    f = tmp_path / "v.raw"
    f.write_bytes(b"\0" * 8)
    s1 = cache.file_stamp(str(f))
    f.write_bytes(b"\0" * 16)
    assert cache.file_stamp(str(f)) != s1
    assert cache.file_stamp(str(tmp_path / "missing.raw")) == ()
