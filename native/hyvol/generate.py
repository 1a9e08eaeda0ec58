"""Generated volumes: an N-body-like scene, the paper's two synthetic cluster sweeps, and
small analytic shapes for tests.

Every scene is defined in continuous ``[0, 1]^3`` coordinates and sampled at voxel centres,
so ``nbody(256)`` and ``nbody(2048)`` show the same halos and filaments. Scenes are
deterministic: the same ``(kind, n, seed)`` gives the same bytes on every machine.

The halo, filament and cluster catalogues are made here with numpy; the voxels are filled
by the native kernel ``hyvol._core.generate_scene`` (OpenMP, spatially binned), so 2048^3
needs little more memory than its own 8 GiB. The analytic shapes are filled with numpy in
z-slabs.

All generated volumes are uint8. Their non-empty parts hold values >= ``EDGE`` and their
faint outskirts values < ``EDGE``: ``EDGE`` is the first uint8 value that the
"sparse-simulation" preset (the default TF for these names) gives alpha > 0.
"""
from __future__ import annotations

import math

import numpy as np

from . import progress
from .errors import VolumeError
from .volume import Volume

#: Voxels filled per native call (a slab of slices): the grain of progress and Esc.
SLAB_VOXELS = 1 << 25

#: Smallest value that is non-empty under the "sparse-simulation" preset on uint8 data.
EDGE = 26
#: Sizes accepted for generated volumes (edge length in voxels).
MIN_N, MAX_N = 8, 4096

# ----- the voxel kernel ----------------------------------------------------------------
_BALL_COLS = 7    # cx, cy, cz, radius, peak, core, tail
_TUBE_COLS = 10   # ax, ay, az, bx, by, bz, radius, peak, core, tail


def _check_n(n) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        raise VolumeError(f"generated volume size must be an integer, got {n!r}")
    if not MIN_N <= n <= MAX_N:
        raise VolumeError(f"generated volume size must be {MIN_N} to {MAX_N} voxels per axis, got {n}")
    return int(n)


def render_scene(balls: np.ndarray, tubes: np.ndarray, n: int, out: np.ndarray | None = None) -> np.ndarray:
    """Voxels ``(n, n, n)`` uint8 of a catalogue of balls and tubes (overlaps take the maximum).

    ``balls`` rows are ``cx, cy, cz, radius, peak, core, tail`` and ``tubes`` rows
    ``ax, ay, az, bx, by, bz, radius, peak, core, tail``, in scene units. Within ``radius``
    the value falls from ``peak`` (sharper for a small ``core``, a fraction of the radius)
    to just above ``EDGE``; beyond it a tail falls from ``EDGE - 1`` to 0 at
    ``(1 + tail) * radius``.
    """
    from ._native import core
    _core = core()
    balls = np.ascontiguousarray(np.asarray(balls, dtype=np.float32).reshape(-1, _BALL_COLS))
    tubes = np.ascontiguousarray(np.asarray(tubes, dtype=np.float32).reshape(-1, _TUBE_COLS))
    if out is None:
        out = np.empty((n, n, n), dtype=np.uint8)
    # In slabs, so a watcher (hyvol.progress) sees the fill advance and may stop it.
    task = progress.current()
    nz = out.shape[0]
    step = max(1, SLAB_VOXELS // max(1, out.shape[1] * out.shape[2]))
    for z0 in range(0, nz, step):
        task.check()
        _core.generate_scene(out[z0:z0 + step], balls, tubes, z0, nz, float(EDGE))
        task.report(min(nz, z0 + step) / nz)
    return out


def scene_volume(balls: np.ndarray, tubes: np.ndarray, n: int, storage: str = "dense"):
    """``render_scene``'s voxels as a dense array, or with ``storage="sparse"`` as a
    ``_core.BrickPool`` of the non-zero 8³ bricks, made slab by slab: the box is never held,
    so a 4096³ scene at 0.5 % fits a few GiB."""
    if storage == "dense":
        return render_scene(balls, tubes, n)
    if storage != "sparse":
        raise VolumeError(f"storage must be 'dense' or 'sparse', got {storage!r}")
    from ._native import core
    _core = core()
    balls = np.ascontiguousarray(np.asarray(balls, dtype=np.float32).reshape(-1, _BALL_COLS))
    tubes = np.ascontiguousarray(np.asarray(tubes, dtype=np.float32).reshape(-1, _TUBE_COLS))
    coords, values = _core.generate_scene_bricks(balls, tubes, n, float(EDGE))
    return _core.BrickPool.from_bricks((n, n, n), coords, values, 0)


def _named(kind: str, n: int, seed: int | None, data, tag: str = "") -> Volume:
    name = f"{kind}-{n}" + (f"-{tag}" if tag else "") + (f"-s{seed}" if seed else "")
    src = f"gen:{kind}:{n}" + (f":{seed}" if seed is not None else "")
    # Generated data is known to be finite and spans the full uint8 range of the TF presets.
    if isinstance(data, np.ndarray):
        return Volume(data, name=name, source=src)
    return Volume(None, pool=data, name=name, source=src)


# ----- N-body-like scene ---------------------------------------------------------------
_NBODY_HALOS = 160          # halos drawn from the mass function
_NBODY_SLOPE = 1.9          # dN/dM ~ M^-slope (a cosmological mass function's slope)
_NBODY_MASS = (1.0, 300.0)  # mass range: radii span a factor 300^(1/3) ~ 6.7
_NBODY_NODES = 20           # the heaviest halos anchor the cosmic web
#: Scene volume (fraction of [0,1]^3) the catalogue's balls and tubes add up to, before
#: overlaps; chosen so that 0.1-0.2 % of the voxels end up non-empty at every size.
_NBODY_TARGET = 0.0017


def _powerlaw(rng, size, slope, lo, hi):
    k = 1.0 - slope
    u = rng.random(size)
    return (lo ** k + u * (hi ** k - lo ** k)) ** (1.0 / k)


def _unit(rng, size):
    v = rng.normal(size=(size, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _spread(rng, count, lo, hi, min_dist, tries=5000):
    """``count`` points in ``[lo, hi]^3`` at least ``min_dist`` apart (dart throwing)."""
    pts = []
    while len(pts) < count:
        for _ in range(tries):
            p = rng.uniform(lo, hi, 3)
            if all(np.linalg.norm(p - q) >= min_dist for q in pts):
                pts.append(p)
                break
        else:
            raise VolumeError(f"cannot place {count} clusters of this size without overlaps")
    return np.array(pts).reshape(-1, 3)


def nbody_scene(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The halo and filament catalogue of ``nbody``: ``(balls, tubes)`` float32 arrays."""
    rng = np.random.default_rng([0x6E626F64, int(seed)])
    mass = np.sort(_powerlaw(rng, _NBODY_HALOS, _NBODY_SLOPE, *_NBODY_MASS))[::-1]
    rel = np.cbrt(mass)                       # radius in units of the smallest halo's
    nodes = _spread(rng, _NBODY_NODES, 0.1, 0.9, 0.12)

    # Filaments join each node to its three nearest neighbours, as kinked polylines.
    d = np.linalg.norm(nodes[:, None] - nodes[None], axis=2)
    links = sorted({(min(i, j), max(i, j)) for i in range(len(nodes))
                    for j in np.argsort(d[i])[1:4] if d[i, j] < 0.5})
    segs, seg_rel = [], []
    for i, j in links:
        a, b = nodes[i], nodes[j]
        side = _unit(rng, 2)
        side -= (side @ (b - a))[:, None] * (b - a) / np.dot(b - a, b - a)
        side /= np.linalg.norm(side, axis=1, keepdims=True)
        bend = rng.uniform(0.03, 0.09, (2, 1)) * np.linalg.norm(b - a)
        pts = [a, a + (b - a) / 3 + bend[0] * side[0], a + 2 * (b - a) / 3 + bend[1] * side[1], b]
        for p, q in zip(pts[:-1], pts[1:]):
            segs.append((p, q))
            seg_rel.append(0.32 * min(rel[i], rel[j]) * rng.uniform(0.8, 1.1))
    segs = np.array(segs).reshape(-1, 2, 3)
    seg_rel = np.array(seg_rel)
    seg_len = np.linalg.norm(segs[:, 1] - segs[:, 0], axis=1)

    # Sub-halos: satellites of the heavier halos, smaller than their host.
    hosts = np.flatnonzero(mass > 8.0)
    n_sub = rng.integers(1, 5, hosts.size)
    sub_host = np.repeat(hosts, n_sub)
    sub_rel = rel[sub_host] * rng.uniform(0.15, 0.35, sub_host.size)

    # One scale for every radius so the catalogue fills the target volume.
    ball_vol = 4.0 / 3.0 * math.pi * (np.sum(rel ** 3) + np.sum(sub_rel ** 3))
    tube_vol = math.pi * np.sum(seg_rel ** 2 * seg_len)
    r0 = _solve_scale(ball_vol, tube_vol, _NBODY_TARGET)

    # Halo positions: the nodes, then halos strung along filaments, around nodes, in the field.
    pos = np.empty((mass.size, 3))
    pos[:nodes.shape[0]] = nodes
    rest = np.arange(nodes.shape[0], mass.size)
    kind = rng.choice(3, rest.size, p=[0.55, 0.3, 0.15])
    on_fil = rest[kind == 0]
    s = rng.choice(segs.shape[0], on_fil.size, p=seg_len / seg_len.sum())
    t = rng.random(on_fil.size)[:, None]
    pos[on_fil] = segs[s, 0] + t * (segs[s, 1] - segs[s, 0]) + rng.normal(0, 0.01, (on_fil.size, 3))
    near = rest[kind == 1]
    host = rng.integers(0, nodes.shape[0], near.size)
    dist = r0 * rel[host] * rng.uniform(1.3, 3.5, near.size)
    pos[near] = nodes[host] + dist[:, None] * _unit(rng, near.size)
    field = rest[kind == 2]
    pos[field] = rng.uniform(0.05, 0.95, (field.size, 3))
    sub_pos = pos[sub_host] + (r0 * rel[sub_host] * rng.uniform(0.55, 1.15, sub_host.size))[:, None] \
        * _unit(rng, sub_host.size)

    # Denser cores for heavier halos; sub-halos as dense as small field halos.
    peak = np.clip(95 + 55 * np.log10(mass) + rng.normal(0, 12, mass.size), 60, 255)
    sub_peak = np.clip(rng.normal(110, 20, sub_host.size), 60, 255)
    balls = np.concatenate([
        _balls(pos, r0 * rel, peak, rng.uniform(0.1, 0.25, mass.size), 0.6),
        _balls(sub_pos, r0 * sub_rel, sub_peak, rng.uniform(0.15, 0.3, sub_host.size), 0.6)])
    tubes = np.column_stack([segs[:, 0], segs[:, 1], r0 * seg_rel,
                             np.clip(rng.normal(60, 12, seg_rel.size), 40, 110),
                             np.full(seg_rel.size, 0.6), np.full(seg_rel.size, 0.8)]).astype(np.float32)
    return balls, tubes


def _balls(pos, radius, peak, core, tail):
    k = pos.shape[0]
    return np.column_stack([pos, radius, peak, np.broadcast_to(core, k), np.full(k, tail)]).astype(np.float32)


def _solve_scale(ball_vol, tube_vol, target):
    """r0 with ball_vol * r0^3 + tube_vol * r0^2 == target (monotone: bisection)."""
    lo, hi = 0.0, 1.0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ball_vol * mid ** 3 + tube_vol * mid ** 2 < target else (lo, mid)
    return 0.5 * (lo + hi)


def nbody(n: int, seed: int = 0, storage: str = "dense") -> Volume:
    """A sparse, clustered density like a cosmological N-body snapshot, ``(n, n, n)`` uint8.

    Halos of many sizes (a power-law mass function, dN/dM ~ M^-1.9), each with a dense
    core and a falling profile, satellite sub-halos around the heavier ones, and thin
    filaments joining neighbouring heavy halos. Under the default TF ("sparse-simulation")
    0.1-0.2 % of the voxels are non-empty at every size from 128^3 to 2048^3.
    """
    n = _check_n(n)
    balls, tubes = nbody_scene(seed)
    return _named("nbody", n, seed, scene_volume(balls, tubes, n, storage))


# ----- the paper's synthetic sweeps ------------------------------------------------------
_CLUSTER_PEAK = 230.0
_MANY_RADIUS = 0.029


def _cluster_balls(centres, radius):
    k = centres.shape[0]
    # A gentle profile without tail: every voxel of a cluster is non-empty, none outside.
    return _balls(centres, np.full(k, radius), np.full(k, _CLUSTER_PEAK), 1.0, 0.0)


def clusters_grow(n: int, size: float = 0.1, seed: int = 0, storage: str = "dense") -> Volume:
    """Synthetic benchmark 1: three clusters (balls) at random positions that grow with ``size``.

    ``size`` is each ball's radius as a fraction of the volume's edge, 0 < size <= 0.22.
    The balls never overlap nor touch the border, so the non-empty fraction is
    ``3 * 4/3 pi size^3 = 4 pi size^3``: size 0.054 gives about 0.2 %, 0.1 gives 1.26 %,
    0.207 gives about 11 %.
    """
    n = _check_n(n)
    size = float(size)
    if not 0.0 < size <= 0.22:
        raise VolumeError(f"clusters-grow size (ball radius / edge) must be in (0, 0.22], got {size:g}")
    rng = np.random.default_rng([0x67726F77, int(seed)])
    # Positions are drawn for the largest size so they do not jump along the sweep.
    centres = _spread(rng, 3, 0.22, 0.78, 0.44)
    return _named("clusters-grow", n, seed, scene_volume(_cluster_balls(centres, size), (), n, storage), f"{size:g}")


def clusters_many(n: int, count: int = 32, seed: int = 0, storage: str = "dense") -> Volume:
    """Synthetic benchmark 2: ``count`` clusters of a fixed size at random positions.

    Each cluster is a ball of radius 0.029 of the edge, 4/3 pi 0.029^3 = 0.0102 % of the
    volume; balls never overlap nor touch the border, so the non-empty fraction is
    ``count * 0.0102 %``: count 1 gives 0.01 %, 32 gives 0.33 %, 128 gives 1.3 %
    (1 <= count <= 512).
    """
    n = _check_n(n)
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or not 1 <= count <= 512:
        raise VolumeError(f"clusters-many count must be an integer from 1 to 512, got {count!r}")
    rng = np.random.default_rng([0x6D616E79, int(seed)])
    r = _MANY_RADIUS
    centres = _spread(rng, int(count), r, 1.0 - r, 2.0 * r + 1e-3)
    return _named("clusters-many", n, seed, scene_volume(_cluster_balls(centres, r), (), n, storage), str(count))


# ----- analytic shapes -------------------------------------------------------------------
#: Non-empty fraction of each shape in the continuum (voxel counts approach it as n grows).
SHELL = (0.3, 0.4)
BOX = (0.25, 0.75)
HOLES_CUBE = (0.125, 0.875)
# Tunnels per axis and side, and tunnel width per period: half, so that at n a multiple of
# 32 the tunnels cover whole voxels and the voxel count equals the analytic fraction.
HOLES_PERIODS, HOLES_WIDTH = 6, 0.5


def shape_fraction(kind: str) -> float:
    """The analytic non-empty fraction of ``sphere-shell``, ``box`` or ``holes``."""
    if kind == "sphere-shell":
        return 4.0 / 3.0 * math.pi * (SHELL[1] ** 3 - SHELL[0] ** 3)
    if kind == "box":
        return (BOX[1] - BOX[0]) ** 3
    if kind == "holes":
        p = HOLES_WIDTH
        # A point of the cube is in a tunnel when at least two of its coordinates are in stripes.
        return (HOLES_CUBE[1] - HOLES_CUBE[0]) ** 3 * (1.0 - (3 * p * p * (1 - p) + p ** 3))
    raise VolumeError(f"no analytic fraction for {kind!r}")


def _fill_slabs(n, inside):
    """(n, n, n) uint8 from a predicate on voxel-centre coordinates, one z-slab at a time.

    Inside values rise along x from 64 to 255 so a TF has something to show.
    """
    out = np.zeros((n, n, n), dtype=np.uint8)
    c = (np.arange(n, dtype=np.float64) + 0.5) / n
    value = (64 + 191 * c).astype(np.uint8)[None, None, :]
    per = max(1, (1 << 22) // (n * n))
    for z0 in range(0, n, per):
        z = c[z0:z0 + per, None, None]
        mask = inside(c[None, None, :], c[None, :, None], z)
        out[z0:z0 + per] = np.where(mask, value, 0)
    return out


def sphere_shell(n: int) -> Volume:
    """A spherical shell, radii 0.3 to 0.4 of the edge around the centre (15.5 % non-empty)."""
    n = _check_n(n)
    lo2, hi2 = SHELL[0] ** 2, SHELL[1] ** 2

    def inside(x, y, z):
        r2 = (x - 0.5) ** 2 + (y - 0.5) ** 2 + (z - 0.5) ** 2
        return (r2 >= lo2) & (r2 < hi2)
    return _named("sphere-shell", n, None, _fill_slabs(n, inside))


def box(n: int) -> Volume:
    """A solid box over the middle half of each axis (12.5 % non-empty)."""
    n = _check_n(n)
    a, b = BOX

    def inside(x, y, z):
        return ((x >= a) & (x < b)) & ((y >= a) & (y < b)) & ((z >= a) & (z < b))
    return _named("box", n, None, _fill_slabs(n, inside))


def holes(n: int) -> Volume:
    """A Swiss-cheese block, k-d trees' worst case: a solid cube (1/8 to 7/8 of each axis)
    drilled through along x, y and z by a 6 x 6 lattice of square tunnels whose width is
    half the lattice period (21.1 % non-empty, exact when n is a multiple of 32). No
    axis-aligned plane cuts off much empty space, yet half of the cube is empty.
    """
    n = _check_n(n)
    a, b = HOLES_CUBE
    period = (b - a) / HOLES_PERIODS

    def stripe(u):
        f = ((u - a) / period) % 1.0
        return np.abs(f - 0.5) < 0.5 * HOLES_WIDTH

    def inside(x, y, z):
        cube = ((x >= a) & (x < b)) & ((y >= a) & (y < b)) & ((z >= a) & (z < b))
        sx, sy, sz = stripe(x), stripe(y), stripe(z)
        tunnel = (sx & sy) | (sy & sz) | (sx & sz)
        return cube & ~tunnel
    return _named("holes", n, None, _fill_slabs(n, inside))


# ----- by name ---------------------------------------------------------------------------
KINDS = ("nbody", "clusters-grow", "clusters-many", "sphere-shell", "box", "holes")


def by_name(kind: str, n: int = 256, seed: int = 0) -> Volume:
    """The generated volume ``kind`` (one of ``KINDS``) at ``n^3``; shapes ignore the seed."""
    makers = {
        "nbody": lambda: nbody(n, seed),
        "clusters-grow": lambda: clusters_grow(n, seed=seed),
        "clusters-many": lambda: clusters_many(n, seed=seed),
        "sphere-shell": lambda: sphere_shell(n),
        "box": lambda: box(n),
        "holes": lambda: holes(n),
    }
    if kind not in makers:
        raise VolumeError(f"unknown generated volume {kind!r} (choose from {', '.join(KINDS)})")
    return makers[kind]()
