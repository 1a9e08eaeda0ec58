"""The CUDA kernels' traversal pieces against the brute-force float64 oracles the CPU kernels
meet (tests/traversal_oracles.py): ray-box (``box_hit``, run on its own through a test hook),
the cell DDA (every cell a ray crosses, through the ``grid`` method's ``steps`` counter), and
the range-tree query (``range_max``) against a brute-force maximum over the TF entries and
against the host's build of the same header (native/src/range_tree.h)."""
import numpy as np
import pytest
from traversal_oracles import HI, LO, check_box_hits, check_cell_dda, range_cases, range_max_brute, rays


def cuda():
    from hyvol import _cuda
    return _cuda


def test_ray_box_against_the_float64_slabs():
    o, d = rays()
    out = np.zeros((len(o), 2), np.float32)
    cuda().box_hits(np.ascontiguousarray(o), np.ascontiguousarray(d), tuple(LO), tuple(HI), out)
    check_box_hits(out, o, d)


@pytest.mark.parametrize("kind", ["persp", "axis", "axis-walls", "tiny", "tiny-walls"])
def test_the_cell_dda_steps_through_every_cell_a_ray_crosses(kind):
    check_cell_dda("cuda", kind)


@pytest.mark.parametrize("kind", ["persp", "axis", "axis-walls", "tiny", "tiny-walls"])
def test_the_sub_cell_dda_steps_through_every_sub_cell_a_ray_crosses(kind):
    check_cell_dda("cuda", kind, "hybrid-pc")


@pytest.mark.parametrize("n", [1, 7, 256, 1000])
def test_range_max_on_the_card_is_the_brute_force_maximum_and_the_hosts(n):
    from hyvol import _core
    for alpha, vmin, vmax, tree, lo, hi in range_cases(n):
        out = np.zeros(len(lo), np.float32)
        cuda().range_maxes(tree, n, vmin, vmax, lo, hi, out)
        want = range_max_brute(alpha, vmin, vmax, lo, hi)
        assert np.array_equal(out, want), np.flatnonzero(out != want)[:10]
        # the host's build of the same header (grid_cells_empty) calls the same spans empty
        mm = np.ascontiguousarray(np.stack([lo, hi], axis=1).reshape(len(lo), 1, 1, 2))
        empty = _core.grid_cells_empty(mm, tree, vmin, vmax, n).ravel().astype(bool)
        assert np.array_equal(empty, out == 0.0)
        assert n == 1 or ((out == 0).any() and (out > 0).any())
