"""Brute-force float64 oracles of the kernels' traversal pieces, shared by the CPU (Warp) tests
(test_traversal_pieces.py) and the CUDA ones (gpu/test_traversal_pieces_cuda.py): rays at a
box with every awkward case, the box's exact slabs, and the cells a ray crosses."""
import itertools

import numpy as np

import hyvol
from hyvol import contract
from hyvol.camera import Camera

LO, HI = np.array([16.0, 32.0, 0.0]), np.array([48.0, 40.0, 64.0])


def slabs(o, d):
    """(t0, t1) of each ray in the closed box [LO, HI], float64; t1 < t0 where it misses."""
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


def rays():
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


def check_box_hits(got, o, d):
    """``got``: a backend's (t0, t1) per ray of ``rays()`` (the kernel's box_hit, t in [0, 1e30])."""
    got = np.asarray(got, np.float64)
    t0, t1 = slabs(o, d)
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


def cells_crossed(o, d, t0, t1, dims, edge=None):
    """Cells of ``edge``^3 voxels (default 16) whose box the ray's [t0, t1] crosses for a positive
    length, brute force. A coordinate the ray keeps (a zero direction component) belongs to the
    cell whose [lo, hi) holds it, the last cell for one on the volume's far face (the box is closed)."""
    edge = edge or contract.CELL
    n = 0
    for idx in itertools.product(*(range(g) for g in dims)):
        lo = np.array(idx, np.float64) * edge
        hi = lo + edge
        a, b = t0, t1
        for ax in range(3):
            if d[ax] == 0.0:
                if min(int(o[ax] // edge), dims[ax] - 1) != idx[ax]:
                    b = -1.0
            else:
                ta, tb = (lo[ax] - o[ax]) / d[ax], (hi[ax] - o[ax]) / d[ax]
                a, b = max(a, min(ta, tb)), min(b, max(ta, tb))
        n += b - a > 1e-6
    return n


def check_cell_dda(backend: str, kind: str, method: str = "grid"):
    """The ``grid`` method's ``steps`` counter on ``backend`` counts every cell each ray crosses
    (``kind``: a perspective orbit; rays along +y between cell walls, or on them; the same with
    x and z components of about 2e-33, "tiny" and "tiny-walls"). ``hybrid-pc`` under a TF that
    leaves nothing empty (one leaf, every cell and sub-cell occupied) counts its leaf, every cell
    and every 4^3 sub-cell the ray crosses."""
    vol = hyvol.generate.nbody(64, seed=5)
    tf = hyvol.tf.default_for(vol)
    if method == "hybrid-pc":
        rgba = tf.rgba.astype(np.float64)
        rgba[:, 3] = np.maximum(rgba[:, 3], 0.01)
        tf = hyvol.TransferFunction(rgba, tf.range)
    dims = [-(-n // contract.CELL) for n in vol.dims]
    sub_dims = [-(-n // contract.SUB_CELL) for n in vol.dims]
    ext = np.asarray(vol.extent, np.float64)
    if kind == "persp":
        cam = Camera.orbit(vol, width=24, height=20, azimuth_deg=23, elevation_deg=31)
    elif kind.startswith("tiny"):
        # along +y with x and z components of about +-2e-33 (below the kernels' 1e-30, so
        # taken as parallel): the eye at x = z = 0 keeps them exact; 9 pixels 16 or 14.2
        # voxels apart put ray origins on cell walls ("tiny-walls") or between them, half
        # of them outside the volume
        height = 144.0 if kind == "tiny-walls" else 128.0
        cam = Camera.orthographic((0.0, -50.0, 0.0), (1e-31, 0.0, -1e-31), (0, 0, 1), 9, 9, ortho_height=height)
    else:
        # along +y exactly: x and z components are +0 / -0; "axis-walls" puts pixel centres
        # on cell walls and the volume's faces (5 pixels 16 voxels apart: x, z = 0, 16, ..., 64),
        # "axis" between them
        n, height = (5, 80.0) if kind == "axis-walls" else (6, 57.6)
        cam = Camera.orthographic((ext[0] / 2, -50.0, ext[2] / 2), (ext[0] / 2, ext[1] / 2, ext[2] / 2), (0, 0, 1),
                                  n, n, ortho_height=height)
    index = hyvol.build(vol, tf, method)
    assert method == "grid" or len(index.leaves) == 1 and np.all(index.cell_submask == np.uint64(2 ** 64 - 1))
    r = hyvol.Renderer(index, tf, method, backend=backend)
    r.sub_cells = method == "hybrid-pc" or None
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
        want = cells_crossed(o, d, t0, t1, dims) if inside and t1 > t0 else 0
        slack = 2
        if method == "hybrid-pc" and want:
            subs = cells_crossed(o, d, t0, t1, sub_dims, contract.SUB_CELL)
            want, slack = 1 + want + subs, 2 + 2 * want   # each cell's walk may pass an edge too
        # The DDA may also pass a cell for no length where the ray crosses an edge or a
        # corner between cells; it never skips one the ray crosses.
        if not (want <= steps <= want + slack):
            mism.append((iy, ix, int(steps), want))
    assert counts["steps"].max() > 2
    assert not mism, mism[:10]


def spike_alphas(rng, n):
    """A mostly empty TF: a few spikes one to three entries wide."""
    a = np.zeros(n, np.float32)
    for c in rng.integers(0, n, 4):
        a[c:c + rng.integers(1, 4)] = rng.uniform(0.05, 1.0)
    return a


def range_max_brute(alpha, vmin, vmax, lo, hi):
    """The maximum over the entries [floor(x(lo)), ceil(x(hi))], clamped, with x in float32
    as the kernels compute it (x = (v - vmin) * scale - 0.5, scale = n / (vmax - vmin))."""
    n = alpha.size
    f32 = np.float32
    scale = f32(np.float64(n) / (np.float64(f32(vmax)) - np.float64(f32(vmin))))
    def x(v):
        return np.minimum(np.maximum((f32(v) - f32(vmin)) * scale - f32(0.5), f32(0.0)), f32(n - 1))
    a = np.floor(x(lo)).astype(int)
    b = np.ceil(x(hi)).astype(int)
    return np.array([alpha[i:j + 1].max() if j >= i else 0.0 for i, j in zip(a, b)], np.float32)


def range_cases(n: int):
    """(alpha, vmin, vmax, tree, lo, hi): TFs of ``n`` entries (spikes over 8-bit values, spikes
    over CT values, a ramp) and 4000 value spans each: random, single values, and spans that
    start and end exactly on entry boundaries."""
    from hyvol import index
    rng = np.random.default_rng(n)
    for trial in range(3):
        alpha = spike_alphas(rng, n) if trial < 2 else np.linspace(0, 1, n, dtype=np.float32)
        vmin, vmax = (0.0, 255.0) if trial != 1 else (-1000.0, 3071.0)
        span = rng.uniform(vmin - 10, vmax + 10, (4000, 2)).astype(np.float32)
        span.sort(axis=1)
        span[:500, 1] = span[:500, 0]
        edges = (vmin + (vmax - vmin) * np.arange(n + 1) / n).astype(np.float32)[:500]
        span[500:500 + edges.size, 0] = edges
        span[500:500 + edges.size, 1] = edges
        yield (alpha, vmin, vmax, index.range_tree(alpha), np.ascontiguousarray(span[:, 0]),
               np.ascontiguousarray(span[:, 1]))
