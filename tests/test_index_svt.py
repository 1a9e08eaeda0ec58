"""Partial SVTs: count and tight-box queries against numpy on random boxes."""
import numpy as np
import pytest

from hyvol import _core, generate, index
from hyvol import tf as tfmod
from hyvol.tf import from_points
from hyvol.volume import Volume
from test_index_classify import STEP_TF, load
from test_index_oracle import blobs, brute_mask


def numpy_tight(mask, box):
    x0, y0, z0, x1, y1, z1 = box
    sub = mask[z0:z1, y0:y1, x0:x1]
    if not sub.any():
        return [0, 0, 0, 0, 0, 0]
    out = []
    for ax_np in (2, 1, 0):      # x, y, z
        other = tuple(a for a in range(3) if a != ax_np)
        nz = np.nonzero(sub.any(axis=other))[0]
        out.append((nz[0], nz[-1] + 1))
    (ax0, ax1), (ay0, ay1), (az0, az1) = out
    return [x0 + ax0, y0 + ay0, z0 + az0, x0 + ax1, y0 + ay1, z0 + az1]


def random_boxes(rng, dims, k):
    boxes = []
    for _ in range(k):
        lo = [int(rng.integers(0, d)) for d in dims]
        hi = [int(rng.integers(l + 1, d + 1)) for l, d in zip(lo, dims)]
        boxes.append(lo + hi)
    return boxes


def check_queries(vol, tf, k, seed):
    mask = brute_mask(vol.data, tf)
    bricks = _core.BrickSet(vol.data, index.classifier(vol, tf))
    assert bricks.total == np.count_nonzero(mask)
    assert list(bricks.bounds()) == numpy_tight(mask, [0, 0, 0, *vol.dims])
    rng = np.random.default_rng(seed)
    for box in random_boxes(rng, vol.dims, k):
        x0, y0, z0, x1, y1, z1 = box
        assert bricks.count(box) == np.count_nonzero(mask[z0:z1, y0:y1, x0:x1]), box
        assert list(bricks.tight(box)) == numpy_tight(mask, box), box
    return bricks


@pytest.mark.parametrize("name", ["bonsai", "aneurism"])
def test_queries_on_real_data(data_dir, name):
    vol = load(data_dir, name)
    bricks = check_queries(vol, tfmod.default_for(vol), 300, seed=1)
    assert bricks.mixed_bricks > 0


@pytest.mark.parametrize("shape", [(37, 45, 70), (64, 64, 64), (1, 33, 5)])
def test_queries_on_generated_volumes(shape):
    data = blobs(shape, seed=11)
    check_queries(Volume(data), from_points(STEP_TF, (0, 255)), 400, seed=2)


@pytest.mark.parametrize("kind", ["nbody", "holes"])
def test_queries_on_hyvol_generate_volumes(kind):
    vol = generate.by_name(kind, 80)
    check_queries(vol, tfmod.default_for(vol), 300, seed=4)


def test_full_and_empty_bricks_need_no_table():
    data = np.zeros((64, 64, 96), np.uint8)
    data[:32, :32, :32] = 250                        # one brick full (with its neighbours' apron)
    tf = from_points(STEP_TF, (0, 255))
    bricks = check_queries(Volume(data), tf, 200, seed=3)
    assert bricks.bricks == 2 * 2 * 3
    assert bricks.full_bricks == 1
    # the neighbours see the full brick through the apron: one cell deep, so they are mixed
    assert bricks.mixed_bricks == 7
