"""Values at the ends of a type's range must not break the grid's TF query (exactness)."""
import numpy as np
import pytest

import hyvol
from hyvol import tf as T
from hyvol.camera import Camera
from hyvol.volume import Volume


def _ball(n, dtype):
    info = np.finfo(dtype) if np.dtype(dtype).kind == "f" else np.iinfo(dtype)
    c = (np.arange(n) + 0.5) / n - 0.5
    r = np.sqrt(c[:, None, None] ** 2 + c[None, :, None] ** 2 + c[None, None, :] ** 2)
    lo, hi = float(info.min), float(info.max)
    return Volume(np.where(r < 0.35, hi - (hi - lo) * (r / 0.35), lo).astype(dtype), name="extremes")


@pytest.mark.parametrize("dtype", [np.float32, np.int16, np.uint16])
@pytest.mark.parametrize("method", ["grid", "hybrid-mm", "hybrid-pc"])
def test_grid_methods_equal_naive_at_the_types_extremes(dtype, method):
    vol = _ball(24, dtype)
    tf = T.from_points([(0, 0, 0, 0, 0), (0.6, 1, 0.5, 0.2, 0), (1, 1, 1, 1, 0.5)], vol.value_range)
    cam = Camera.from_dict({"eye": [60, 40, 50], "center": [12, 12, 12], "up": [0, 0, 1],
                            "width": 32, "height": 32, "projection": "perspective", "fovy_deg": 30})
    ref, _, _ = hyvol.render(vol, tf, cam, method="naive", backend="cpu")
    img, _, _ = hyvol.render(vol, tf, cam, method=method, backend="cpu")
    assert ref[..., 3].max() > 0.1          # the ball is visible at all
    assert np.abs(img - ref).max() <= 1e-5
