"""The TF's empty floor (native/src/range_tree.h, tf_floor): every value at or below it
classifies to alpha exactly 0 in the kernels' float32 arithmetic, with room for the texture
unit's 8-bit coordinate, and it is not much lower than it has to be. The kernels skip the TF
lookup for such samples, so a floor one ulp too high would drop a visible sample."""
import numpy as np
import pytest

import hyvol
from hyvol._native import core
from hyvol.tf import TransferFunction

F32_MAX = float(np.finfo(np.float32).max)


def classify_alpha(t, v):
    """The sw filter's alpha of values v, operation by operation in float32 (warp_kernels.classify)."""
    f = np.float32
    v = np.asarray(v, f)
    scale = f(t.n / (t.range[1] - t.range[0]))
    x = np.clip((v - f(t.range[0])) * scale - f(0.5), f(0), f(t.n - 1))
    i = np.minimum(np.floor(x).astype(np.int64), t.n - 2)
    w = x - i.astype(f)
    a = t.rgba[:, 3].astype(f)
    return a[i] + w * (a[i + 1] - a[i])


def floor_of(t):
    return core().tf_floor(np.ascontiguousarray(t.rgba, np.float32), float(t.range[0]), float(t.range[1]))


def tfs():
    rng = np.random.default_rng(7)
    out = []
    for n, lead, rng_ in ((256, 31, (0.0, 255.0)), (256, 1, (0.0, 1.0)), (64, 17, (-3.5, 1e4)),
                          (1024, 600, (1e-6, 2e-6)), (8, 3, (-1e30, 1e30))):
        rgba = rng.random((n, 4)).astype(np.float32)
        rgba[:lead, 3] = 0.0
        out.append(TransferFunction(rgba, rng_))
    spike = np.zeros((256, 4), np.float32)
    spike[200] = [1.0, 0.2, 0.1, 1e-7]   # one entry, a faint spike
    out.append(TransferFunction(spike, (0.0, 255.0)))
    return out


@pytest.mark.parametrize("t", tfs(), ids=lambda t: f"n{t.n}-{t.range[0]:g}-{t.range[1]:g}")
def test_values_at_or_below_the_floor_are_transparent_and_just_above_the_gap_are_not(t):
    F = floor_of(t)
    j = int(np.argmax(t.rgba[:, 3] > 0))
    below = np.array([F, np.nextafter(np.float32(F), np.float32(-np.inf)), F - abs(F) * 1e-3 - 1e-30,
                      float(t.range[0]) - 1.0], np.float32)
    below = np.concatenate([below, np.linspace(float(t.range[0]), F, 1001, dtype=np.float32)])
    assert np.all(classify_alpha(t, below[below <= F]) == 0.0)
    # a value an eighth of an entry past the last transparent one is visible: the floor gives
    # away at most a 64th of an entry
    scale = t.n / (t.range[1] - t.range[0])
    above = np.float32(t.range[0] + (j - 0.5 + 0.125) / scale)
    assert F < above and classify_alpha(t, above) > 0.0
    # the floor's own coordinate sits a 64th of an entry under the first visible entry's reach
    x = (np.float32(F) - np.float32(t.range[0])) * np.float32(scale) - np.float32(0.5)
    assert x <= j - 1 - 1 / 64 and x > j - 1 - 1 / 64 - 1e-3 * max(1.0, j)


def test_a_tf_visible_from_its_first_entry_has_no_floor_and_an_invisible_one_hides_everything():
    seen = TransferFunction(np.full((16, 4), 0.5, np.float32), (0.0, 1.0))
    assert floor_of(seen) == -F32_MAX
    dark = np.ones((16, 4), np.float32)
    dark[:, 3] = 0.0
    assert floor_of(TransferFunction(dark, (0.0, 1.0))) == F32_MAX


def test_the_renderer_takes_every_sample_of_a_volume_at_its_floor_as_empty_and_one_above_as_not():
    # A volume at the floor value everywhere but one voxel a little above the transparent gap:
    # the picture is that voxel's footprint only, and every method's equals naive's.
    rgba = np.zeros((256, 4), np.float32)
    rgba[40:] = [1.0, 0.5, 0.25, 0.05]
    t = TransferFunction(rgba, (0.0, 255.0))
    F = floor_of(t)
    data = np.full((24, 24, 24), F, np.float32)
    data[12, 12, 12] = 255.0
    vol = hyvol.Volume(data)
    cam = hyvol.Camera.orbit(vol, width=48, height=48)
    naive, _, c = hyvol.render(vol, t, cam, method="naive", backend="cpu", counters=True)
    assert naive[..., 3].max() > 0.01 and 0 < c["nonempty"].sum()
    # the lit pixels are the rays through the bright voxel's footprint, not the whole box
    assert (naive[..., 3] > 0).mean() < 0.2
    for m in ("grid", "kd-deep", "hybrid-pc"):
        img = hyvol.render(vol, t, cam, method=m, backend="cpu")[0]
        assert np.abs(img - naive).max() <= 1e-5, m
