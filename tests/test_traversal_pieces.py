"""The traversal pieces of the CPU kernels against brute-force oracles in float64: ray-box
(``box_hit``) on generic rays, axis-parallel rays with +0 and -0 components, components of
1e-31 (taken as parallel), rays lying in a face and rays through an edge or a corner; the
cell DDA (every cell a ray crosses, counted through the ``steps`` counter of ``grid``); the
k-d tree's child order and height; the front-to-back order of the leaves."""
import itertools

import numpy as np
import pytest

import hyvol
from hyvol import contract
from hyvol.camera import Camera

wp = pytest.importorskip("warp")
from hyvol.rendering import warp_kernels as K  # noqa: E402

LO, HI = np.array([16.0, 32.0, 0.0]), np.array([48.0, 40.0, 64.0])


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


def _oracle(o, d):
    """(t0, t1) of each ray in the closed box, float64; t1 < t0 where it misses."""
    o, d = o.astype(np.float64), d.astype(np.float64)
    t0, t1 = np.zeros(len(o)), np.full(len(o), 1e30)
    for ax in range(3):
        par = np.abs(d[:, ax]) < 1e-30
        out = par & ((o[:, ax] < LO[ax]) | (o[:, ax] > HI[ax]))
        with np.errstate(divide="ignore", invalid="ignore"):
            ta, tb = (LO[ax] - o[:, ax]) / d[:, ax], (HI[ax] - o[:, ax]) / d[:, ax]
        t0 = np.where(par, t0, np.maximum(t0, np.minimum(ta, tb)))
        t1 = np.where(par, t1, np.minimum(t1, np.maximum(ta, tb)))
        t1 = np.where(out, -1.0, t1)
    return t0, t1


def _rays():
    rng = np.random.default_rng(7)
    o, d = [], []
    # generic rays from all around aimed near the box
    for _ in range(400):
        src = rng.uniform(-40, 110, 3)
        aim = rng.uniform(LO - 4, HI + 4)
        v = aim - src
        o.append(src)
        d.append(v / np.linalg.norm(v))
    # axis-parallel rays with +0 and -0 components, inside, on each face plane and outside
    for ax, sign in itertools.product(range(3), (1.0, -1.0)):
        for zero in (0.0, -0.0):
            dv = np.array([zero, zero, zero])
            dv[ax] = sign
            others = [a for a in range(3) if a != ax]
            for u, v in itertools.product((LO[others[0]], 0.5 * (LO[others[0]] + HI[others[0]]), HI[others[0]],
                                           LO[others[0]] - 1.0),
                                          (LO[others[1]], HI[others[1]], HI[others[1]] + 0.5)):
                p = np.zeros(3)
                p[ax] = LO[ax] - 10.0 if sign > 0 else HI[ax] + 10.0
                p[others[0]], p[others[1]] = u, v
                o.append(p)
                d.append(dv.copy())
    # components of +-1e-31: parallel for the kernel, never crossing a face in range
    for tiny in (1e-31, -1e-31):
        o.append([20.0, 36.0, -5.0])
        d.append([tiny, tiny, 1.0])
        o.append([20.0, 41.0, -5.0])   # just outside in y, drifting by 1e-31 per unit
        d.append([0.0, -tiny, 1.0])
    # through a box edge and a corner exactly
    for corner in (HI, np.array([LO[0], HI[1], LO[2]])):
        for dv in ([1.0, 1.0, 1.0], [1.0, -1.0, 0.0], [0.0, 1.0, 1.0]):
            dv = np.array(dv) / np.linalg.norm(dv)
            o.append(corner - 20.0 * dv)
            d.append(dv)
    return np.asarray(o, np.float32), np.asarray(d, np.float32)


def test_ray_box_against_the_float64_slabs():
    o, d = _rays()
    out = wp.zeros(len(o), dtype=wp.vec2, device="cpu")
    wp.launch(_box_hits, dim=len(o), inputs=[wp.array(o, dtype=wp.vec3, device="cpu"),
                                             wp.array(d, dtype=wp.vec3, device="cpu"),
                                             wp.vec3(*LO), wp.vec3(*HI), out], device="cpu")
    got = out.numpy().astype(np.float64)
    t0, t1 = _oracle(o, d)
    long_hit = t1 - t0 > 1e-3
    miss = t1 < t0 - 1e-3
    edge = ~long_hit & ~miss
    assert long_hit.sum() > 100 and miss.sum() > 50 and edge.sum() >= 3
    tol = 1e-5 * np.maximum(1.0, np.abs(t1))
    assert np.all(np.abs(got[long_hit, 0] - t0[long_hit]) <= tol[long_hit])
    assert np.all(np.abs(got[long_hit, 1] - t1[long_hit]) <= tol[long_hit])
    assert np.all(got[miss, 1] < got[miss, 0])
    # a ray through an edge or a corner, or grazing a face: an interval of (almost) no length
    assert np.all(got[edge, 1] - got[edge, 0] <= 1e-3)


def _cells_crossed(o, d, t0, t1, dims):
    """Cells of 16^3 voxels whose box the ray's [t0, t1] crosses for a positive length, brute
    force. A coordinate the ray keeps (a zero direction component) belongs to the cell whose
    [lo, hi) holds it, the last cell for one on the volume's far face (the box is closed)."""
    n = 0
    for idx in itertools.product(*(range(g) for g in dims)):
        lo = np.array(idx, np.float64) * contract.CELL
        hi = lo + contract.CELL
        a, b = t0, t1
        for ax in range(3):
            if d[ax] == 0.0:
                if min(int(o[ax] // contract.CELL), dims[ax] - 1) != idx[ax]:
                    b = -1.0
            else:
                ta, tb = (lo[ax] - o[ax]) / d[ax], (hi[ax] - o[ax]) / d[ax]
                a, b = max(a, min(ta, tb)), min(b, max(ta, tb))
        n += b - a > 1e-6
    return n


@pytest.mark.parametrize("kind", ["persp", "axis", "axis-walls"])
def test_the_cell_dda_steps_through_every_cell_a_ray_crosses(kind):
    vol = hyvol.generate.nbody(64, seed=5)
    tf = hyvol.tf.default_for(vol)
    dims = [-(-n // contract.CELL) for n in vol.dims]
    ext = np.asarray(vol.extent, np.float64)
    if kind == "persp":
        cam = Camera.orbit(vol, width=24, height=20, azimuth_deg=23, elevation_deg=31)
    else:
        # along +y exactly: x and z components are +0 / -0; "axis-walls" puts pixel centres
        # on cell walls and the volume's faces (5 pixels 16 voxels apart: x, z = 0, 16, ..., 64),
        # "axis" between them
        n, height = (5, 80.0) if kind == "axis-walls" else (6, 57.6)
        cam = Camera.orthographic((ext[0] / 2, -50.0, ext[2] / 2), (ext[0] / 2, ext[1] / 2, ext[2] / 2), (0, 0, 1),
                                  n, n, ortho_height=height)
    r = hyvol.Renderer(hyvol.build(vol, tf, "grid"), tf, "grid", backend="cpu")
    _, _, counts = r.render(cam, ert=1.0, counters=True)
    origins, dirs = cam.rays()
    mism = []
    for (iy, ix), steps in np.ndenumerate(counts["steps"]):
        o = origins[iy, ix].astype(np.float32).astype(np.float64)
        d = dirs[iy, ix].astype(np.float32).astype(np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            ta = np.where(d != 0, (0.0 - o) / d, -np.inf)
            tb = np.where(d != 0, (ext - o) / d, np.inf)
        inside = np.all((d != 0) | ((o >= 0) & (o <= ext)))
        t0 = max(0.0, np.max(np.minimum(ta, tb)))
        t1 = np.min(np.maximum(ta, tb))
        want = _cells_crossed(o, d, t0, t1, dims) if inside and t1 > t0 else 0
        # The DDA may also pass a cell for no length where the ray crosses an edge or a
        # corner between cells; it never skips one the ray crosses.
        if not (want <= steps <= want + 2):
            mism.append((iy, ix, int(steps), want))
    assert counts["steps"].max() > 2
    assert not mism, mism[:10]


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
