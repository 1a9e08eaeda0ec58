"""hyvol.cpu_threads caps the CPU backend's band threads for the renders started inside the
block (the viewport leaves a core to Blender's UI that way); the image stays the same."""
import threading

import numpy as np
import pytest

import hyvol


@pytest.fixture(scope="module")
def setup():
    pytest.importorskip("warp")
    vol = hyvol.generate.nbody(64, seed=3)
    tf = hyvol.tf.default_for(vol)
    r = hyvol.Renderer(vol, tf, "hybrid-pc", backend="cpu")
    if r.backend.threads < 2:
        pytest.skip("one core: nothing to cap")
    cam = hyvol.Camera.orbit(vol, width=96, height=80)
    r.render(cam)          # the first launch (one row, maybe compiling) out of the way
    return r, cam


def _launches(monkeypatch, r):
    """Record, per Warp launch, its thread and how many launches were running at once."""
    seen, lock, running = [], threading.Lock(), [0]
    real = r.backend.wp.launch

    def launch(*a, **k):
        with lock:
            running[0] += 1
            seen.append((threading.current_thread().name, running[0]))
        try:
            return real(*a, **k)
        finally:
            with lock:
                running[0] -= 1
    monkeypatch.setattr(r.backend.wp, "launch", launch)
    return seen


def test_a_cap_of_one_marches_on_the_calling_thread(setup, monkeypatch):
    from hyvol.rendering import warp_backend
    r, cam = setup
    monkeypatch.setattr(warp_backend, "BAND_PIXELS", 512)   # a frame of several bands
    whole, _, _ = r.render(cam)
    seen = _launches(monkeypatch, r)
    with hyvol.cpu_threads(1):
        capped, _, _ = r.render(cam)
    assert len(seen) > 1
    assert {name for name, _ in seen} == {threading.current_thread().name}
    assert max(n for _, n in seen) == 1
    assert np.array_equal(capped, whole)
    seen.clear()
    r.render(cam)                                  # outside the block the pool marches again
    assert any(name.startswith("hyvol-band") for name, _ in seen)


def test_the_cap_holds_per_thread_and_ends_with_the_block(setup, monkeypatch):
    r, cam = setup
    seen = _launches(monkeypatch, r)
    out = {}

    def other():
        out["img"] = r.render(cam)[0]             # another thread: not capped
        out["names"] = {name for name, _ in seen}

    with hyvol.cpu_threads(1):
        t = threading.Thread(target=other, name="other")
        t.start()
        t.join()
    assert any(name.startswith("hyvol-band") for name in out["names"])
    with pytest.raises(ValueError):
        with hyvol.cpu_threads(1):
            raise ValueError("leaves the block")
    seen.clear()
    r.render(cam)
    assert any(name.startswith("hyvol-band") for name, _ in seen)
