"""The traversal pieces of the CPU kernels against brute-force oracles in float64: ray-box
(``box_hit``) on generic rays, axis-parallel rays with +0 and -0 components, components of
1e-31 (taken as parallel), rays lying in a face and rays through an edge or a corner; the
cell DDA (every cell a ray crosses, counted through the ``steps`` counter of ``grid``); the
k-d tree's child order and height; the front-to-back order of the leaves. The oracles are
traversal_oracles.py's, which the CUDA twins of these tests use too."""
import numpy as np
import pytest
from traversal_oracles import HI, LO, check_box_hits, check_cell_dda, rays

import hyvol
from hyvol import contract

wp = pytest.importorskip("warp")
from hyvol.rendering import warp_kernels as K  # noqa: E402


@wp.kernel
def _box_hits(o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3), lo: wp.vec3, hi: wp.vec3,
              out: wp.array(dtype=wp.vec2)):
    i = wp.tid()
    r = K.Ray()
    r.o = o[i]
    r.d = d[i]
    r.t0 = 0.0
    r.t1 = 1.0e30
    r.inv = wp.vec3(0.0, 0.0, 0.0)
    for ax in range(3):
        if wp.abs(r.d[ax]) >= 1.0e-30:   # make_ray's rule: below this a direction is parallel
            r.inv[ax] = 1.0 / r.d[ax]
    out[i] = K.box_hit(r, lo, hi)


def test_ray_box_against_the_float64_slabs():
    o, d = rays()
    out = wp.zeros(len(o), dtype=wp.vec2, device="cpu")
    wp.launch(_box_hits, dim=len(o), inputs=[wp.array(o, dtype=wp.vec3, device="cpu"),
                                             wp.array(d, dtype=wp.vec3, device="cpu"),
                                             wp.vec3(*LO), wp.vec3(*HI), out], device="cpu")
    check_box_hits(out.numpy(), o, d)


@pytest.mark.parametrize("kind", ["persp", "axis", "axis-walls", "tiny", "tiny-walls"])
def test_the_cell_dda_steps_through_every_cell_a_ray_crosses(kind):
    check_cell_dda("cpu", kind)


@pytest.mark.parametrize("kind", ["persp", "axis", "axis-walls", "tiny", "tiny-walls"])
def test_the_sub_cell_dda_steps_through_every_sub_cell_a_ray_crosses(kind):
    check_cell_dda("cpu", kind, "hybrid-pc")


def test_k_d_tree_children_are_consecutive_low_side_first_and_within_the_stack():
    vol = hyvol.load("gen:clusters-many:96:3")
    tf = hyvol.tf.default_for(vol)
    idx = hyvol.build(vol, tf, "kd-deep")
    nodes = np.asarray(idx.nodes)
    assert idx.stats["height_tree"] <= contract.STACK
    inner = np.flatnonzero(nodes[:, 7] >= 0)
    assert inner.size > 10
    for n in inner:
        ax, c = nodes[n, 7], nodes[n, 6]
        lo_child, hi_child = nodes[c], nodes[c + 1]
        # the kernels take child c as the low side along the axis and c + 1 as the high side
        assert lo_child[3 + ax] <= hi_child[ax]
        for child in (lo_child, hi_child):          # children lie inside their parent
            assert np.all(child[:3] >= nodes[n, :3]) and np.all(child[3:6] <= nodes[n, 3:6])


def test_leaves_come_front_to_back_for_every_ray():
    vol = hyvol.load("gen:clusters-many:96:4")
    tf = hyvol.tf.default_for(vol)
    idx = hyvol.build(vol, tf, "kd-shallow")
    rng = np.random.default_rng(2)
    ext = np.asarray(vol.extent, np.float64)
    for _ in range(4):
        eye = ext * rng.uniform(-1.0, 2.0, 3)
        boxes = np.asarray(idx.sorted_leaves(eye), np.float64).reshape(-1, 6)   # voxel units: spacing 1
        for _ in range(200):
            d = rng.uniform(0, 1, 3) * ext - eye
            d /= np.linalg.norm(d)
            entries = []
            for k, b in enumerate(boxes):
                with np.errstate(divide="ignore", invalid="ignore"):
                    ta, tb = (b[:3] - eye) / d, (b[3:] - eye) / d
                t0, t1 = max(0.0, np.max(np.minimum(ta, tb))), np.min(np.maximum(ta, tb))
                if t1 - t0 > 1e-6:
                    entries.append((k, t0))
            order = [t for _, t in sorted(entries)]
            assert order == sorted(order), "a leaf further along the ray comes first"
