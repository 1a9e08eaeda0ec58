"""The Warp (CPU) ray marcher: one kernel, the method a launch constant.

Every method shares the ray set-up, the lattice, the sample and the compositing below;
a method only decides which lattice intervals ``[ta, tb)`` it marches. ``march_interval``
takes the lattice indices ``k >= cursor`` with ``t_k`` inside the widened interval, so
no sample is dropped or taken twice (docs/ARCHITECTURE.md, rendering robustness rule).
The CUDA engine (native/cuda/march.cuh) mirrors these functions operation by operation.

The voxels come either as the dense array (``vol: wp.array3d``) or as a brick pool
(``vol``: one of the ``Bricks*`` structs, ``_core.BrickPool``'s payload and tables). ``march``
has one overload per voxel type and storage, so the dense instances compile exactly as
before and the pool's table lookups cost nothing where there is no pool; ``sample`` picks
the reader by the type of ``vol``, with the same corners, weights and lerps either way, so
a pool renders bit for bit the dense volume's picture.
"""
from __future__ import annotations

from typing import Any

import warp as wp

from .. import contract

# A renderer never differentiates: no adjoint kernels (half the compile time and the object).
# Warp launches CPU kernels with one thread per block, and the block size is part of the
# module's hash: with it set here, the kernels compiled ahead of time are the ones launched.
wp.set_module_options({"enable_backward": False, "block_dim": 1})

# Method ids and sizes from native/src/contract.h (hyvol/contract.py), as the CUDA engine has them.
NAIVE, GRID, KD_SHALLOW, KD_DEEP, HYBRID_MM, HYBRID_PC = (contract.METHOD_IDS[m] for m in contract.METHODS)
STACK = contract.STACK  # k-d tree stack entries of a ray (the builder keeps trees this low)
CELL = contract.CELL    # voxels per grid cell side
SUB_CELL = contract.SUB_CELL    # voxels per sub-cell side (4^3 per cell)
CELL_BLOCK = contract.CELL_BLOCK    # cells per block side (4^3 per block)
CELL_BOX_BITS = contract.CELL_BOX_BITS    # bits per bound of a cell's tight box (Index.cell_box)

stack_t = wp.types.vector(length=STACK, dtype=wp.int32)


@wp.struct
class Frame:
    eye: wp.vec3
    u: wp.vec3
    v: wp.vec3
    w: wp.vec3
    sx: float         # image-plane units per pixel (x) and its offset (see Camera.plane)
    sy: float
    ox: float
    oy: float
    ortho: int
    x0: int           # pixel window origin in the full image
    y0: int
    extent: wp.vec3   # volume box [0, extent]
    inv_spacing: wp.vec3
    dims: wp.vec3i    # nx, ny, nz
    dt: float
    step: float
    ert: float        # > 1 when early ray termination is off
    eps: float        # interval widening of the robustness rule
    counters: int
    sub: int          # hybrid-pc: walk the 4^3 sub-cells of an occupied cell (else march it whole)
    blocks: int       # hybrid-pc: walk the blocks of 4^3 cells first, entering only occupied ones
    skip: int         # hybrid-pc: leave the cube of empty cells around an empty cell in one step


@wp.struct
class Acc:
    rgb: wp.vec3
    a: float
    k: int            # lattice cursor: next index not yet taken
    samples: int
    steps: int
    nonempty: int     # samples with alpha > 0: the oracle, for an exact method
    done: int


@wp.struct
class Ray:
    o: wp.vec3
    d: wp.vec3
    inv: wp.vec3      # 1 / d per axis (0 where d is 0): boxes and cell walls cost a multiply
    t0: float         # t_enter
    t1: float         # t_exit


@wp.func
def make_ray(f: Frame, px: int, py: int):
    a = (float(px) + 0.5) * f.sx + f.ox
    b = (float(py) + 0.5) * f.sy + f.oy
    r = Ray()
    if f.ortho == 1:
        r.o = f.eye + f.u * a + f.v * b
        r.d = f.w
    else:
        dd = f.w + f.u * a + f.v * b
        r.o = f.eye
        r.d = dd / wp.sqrt(wp.dot(dd, dd))
    t0 = float(0.0)
    t1 = float(3.0e38)
    for ax in range(3):
        o = r.o[ax]
        d = r.d[ax]
        e = f.extent[ax]
        if d == 0.0:
            if o < 0.0 or o > e:
                t1 = -1.0
        else:
            ta = (0.0 - o) / d
            tb = (e - o) / d
            t0 = wp.max(t0, wp.min(ta, tb))
            t1 = wp.min(t1, wp.max(ta, tb))
    r.t0 = t0
    r.t1 = t1
    # Below 1e-30 a direction is taken as parallel to the axis: its 1/d would overflow, and
    # no crossing it could reach lies within float range of the volume.
    r.inv = wp.vec3(0.0, 0.0, 0.0)
    for ax in range(3):
        if wp.abs(r.d[ax]) >= 1.0e-30:
            r.inv[ax] = 1.0 / r.d[ax]
    return r


@wp.func
def box_hit(r: Ray, lo: wp.vec3, hi: wp.vec3):
    """The ray's parameter interval inside the box, clipped to the volume's [t0, t1]; its ends
    are a few ulps of t off the exact ones (a multiply by 1/d), far inside eps."""
    t0 = r.t0
    t1 = r.t1
    for ax in range(3):
        o = r.o[ax]
        if r.inv[ax] == 0.0:
            if o < lo[ax] or o > hi[ax]:
                t1 = -1.0
        else:
            ta = (lo[ax] - o) * r.inv[ax]
            tb = (hi[ax] - o) * r.inv[ax]
            t0 = wp.max(t0, wp.min(ta, tb))
            t1 = wp.min(t1, wp.max(ta, tb))
    return wp.vec2(t0, t1)


@wp.func
def lower_corner(f: Frame, p: wp.vec3):
    """The unclamped index of the voxel below ``p`` on each axis and the trilinear weights."""
    qx = p[0] * f.inv_spacing[0] - 0.5
    qy = p[1] * f.inv_spacing[1] - 0.5
    qz = p[2] * f.inv_spacing[2] - 0.5
    fx0 = wp.floor(qx)
    fy0 = wp.floor(qy)
    fz0 = wp.floor(qz)
    return wp.vec3i(int(fx0), int(fy0), int(fz0)), wp.vec3(qx - fx0, qy - fy0, qz - fz0)


@wp.func
def lattice(f: Frame, p: wp.vec3):
    """The trilinear footprint of point ``p``: its low and high corner indices, clamped to the
    edge, and the weights. Both samplers take it, so they read the same corners."""
    c, w = lower_corner(f, p)
    lo = wp.vec3i(wp.clamp(c[0], 0, f.dims[0] - 1), wp.clamp(c[1], 0, f.dims[1] - 1), wp.clamp(c[2], 0, f.dims[2] - 1))
    hi = wp.vec3i(wp.clamp(c[0] + 1, 0, f.dims[0] - 1), wp.clamp(c[1] + 1, 0, f.dims[1] - 1),
                  wp.clamp(c[2] + 1, 0, f.dims[2] - 1))
    return lo, hi, w


@wp.func
def trilinear(c000: float, c100: float, c010: float, c110: float, c001: float, c101: float, c011: float,
              c111: float, w: wp.vec3):
    """The corners blended x, then y, then z: one order for every sampler (bitwise equal)."""
    c00 = c000 + w[0] * (c100 - c000)
    c10 = c010 + w[0] * (c110 - c010)
    c01 = c001 + w[0] * (c101 - c001)
    c11 = c011 + w[0] * (c111 - c011)
    c0 = c00 + w[1] * (c10 - c00)
    c1 = c01 + w[1] * (c11 - c01)
    return c0 + w[2] * (c1 - c0)


@wp.func
def blend_above_floor(c000: float, c100: float, c010: float, c110: float, c001: float, c101: float,
                      c011: float, c111: float, w: wp.vec3, floor: float):
    """The blend, or where all eight corners are at most ``floor`` (the TF's empty floor) their
    maximum: the blend would be at most that too, and either classifies to alpha 0. Every
    sampler ends here, so dense and pool values stay bitwise equal."""
    top = wp.max(wp.max(wp.max(c000, c100), wp.max(c010, c110)), wp.max(wp.max(c001, c101), wp.max(c011, c111)))
    if top <= floor:
        return top
    return trilinear(c000, c100, c010, c110, c001, c101, c011, c111, w)


@wp.func
def voxel(vol: wp.array3d(dtype=Any), x: int, y: int, z: int):
    return float(vol[z, y, x])


@wp.func
def sample(vol: wp.array3d(dtype=Any), f: Frame, p: wp.vec3, floor: float):
    """Trilinear reconstruction, clamp to edge, in float32 arithmetic (the `sw` filter); where
    all eight corners are at most ``floor`` (the TF's empty floor), their maximum instead: the
    blend would be at most that too, and either classifies to alpha 0."""
    # Inside the volume's interior (nearly every sample) the clamps change nothing: the
    # footprint's corners are the floor and the floor plus one, which the compiler addresses as
    # neighbours. The same corners, weights and lerps as lattice(), so the same bits; a CPU
    # core takes about a quarter less time a sample (docs/RESULTS.md).
    c, w = lower_corner(f, p)
    x = c[0]
    y = c[1]
    z = c[2]
    if x >= 0 and y >= 0 and z >= 0 and x < f.dims[0] - 1 and y < f.dims[1] - 1 and z < f.dims[2] - 1:
        c000 = float(vol[z, y, x])
        c100 = float(vol[z, y, x + 1])
        c010 = float(vol[z, y + 1, x])
        c110 = float(vol[z, y + 1, x + 1])
        c001 = float(vol[z + 1, y, x])
        c101 = float(vol[z + 1, y, x + 1])
        c011 = float(vol[z + 1, y + 1, x])
        c111 = float(vol[z + 1, y + 1, x + 1])
        return blend_above_floor(c000, c100, c010, c110, c001, c101, c011, c111, w, floor)
    lo, hi, w = lattice(f, p)
    x0, y0, z0 = lo[0], lo[1], lo[2]
    x1, y1, z1 = hi[0], hi[1], hi[2]
    c000 = voxel(vol, x0, y0, z0)
    c100 = voxel(vol, x1, y0, z0)
    c010 = voxel(vol, x0, y1, z0)
    c110 = voxel(vol, x1, y1, z0)
    c001 = voxel(vol, x0, y0, z1)
    c101 = voxel(vol, x1, y0, z1)
    c011 = voxel(vol, x0, y1, z1)
    c111 = voxel(vol, x1, y1, z1)
    return blend_above_floor(c000, c100, c010, c110, c001, c101, c011, c111, w, floor)


# A brick pool (native/src/pool.h): 8³ bricks without apron, of which the non-background 4³
# sub-bricks are kept, payload rows [4 k, 4 k + 4) holding kept sub-brick k as [z][y][x]; a
# two-level int32 table maps brick (bx, by, bz) to its slot: top[bz >> shift, by >> shift,
# bx >> shift] is a region's block of 2^(3 shift) slots (x fastest) or -1, and a slot of -1 is a
# brick of background voxels that is not stored. Slot s's kept sub-bricks are base[s] onwards, in
# the order of mask[s]'s set bits (bit sz * 4 + sy * 2 + sx). One struct per voxel type (a
# struct's fields have concrete types).
@wp.struct
class BricksU8:
    payload: wp.array3d(dtype=wp.uint8)
    top: wp.array3d(dtype=wp.int32)
    sub: wp.array(dtype=wp.int32)
    mask: wp.array(dtype=wp.uint8)
    base: wp.array(dtype=wp.int32)
    shift: int
    bg: float         # the background, as the dense volume's float(voxel) reads it


@wp.struct
class BricksU16:
    payload: wp.array3d(dtype=wp.uint16)
    top: wp.array3d(dtype=wp.int32)
    sub: wp.array(dtype=wp.int32)
    mask: wp.array(dtype=wp.uint8)
    base: wp.array(dtype=wp.int32)
    shift: int
    bg: float


@wp.struct
class BricksI16:
    payload: wp.array3d(dtype=wp.int16)
    top: wp.array3d(dtype=wp.int32)
    sub: wp.array(dtype=wp.int32)
    mask: wp.array(dtype=wp.uint8)
    base: wp.array(dtype=wp.int32)
    shift: int
    bg: float


@wp.struct
class BricksF32:
    payload: wp.array3d(dtype=wp.float32)
    top: wp.array3d(dtype=wp.int32)
    sub: wp.array(dtype=wp.int32)
    mask: wp.array(dtype=wp.uint8)
    base: wp.array(dtype=wp.int32)
    shift: int
    bg: float


@wp.func
def brick_slot(top: wp.array3d(dtype=wp.int32), sub: wp.array(dtype=wp.int32), shift: int,
               bx: int, by: int, bz: int):
    """Pool slot of brick (bx, by, bz), -1 where it holds only background."""
    blk = top[bz >> shift, by >> shift, bx >> shift]
    s = int(-1)
    if blk >= 0:
        m = (1 << shift) - 1
        s = sub[(blk << (3 * shift)) | (((((bz & m) << shift) | (by & m)) << shift) | (bx & m))]
    return s


@wp.func
def popcount8(m: int):
    m = m - ((m >> 1) & 0x55)
    m = (m & 0x33) + ((m >> 2) & 0x33)
    return (m + (m >> 4)) & 0x0F


@wp.func
def slot_bits(vol: Any, s: int):
    """A slot's sub-brick mask and first sub-brick (0, 0 for a background brick)."""
    m = int(0)
    k = int(0)
    if s >= 0:
        m = int(vol.mask[s])
        k = vol.base[s]
    return m, k


@wp.func
def sub_voxel(vol: Any, m: int, k: int, x: int, y: int, z: int):
    """Voxel (x, y, z) of the slot with mask m and first sub-brick k."""
    v = vol.bg
    b = (((z & 7) >> 2) << 2) | (((y & 7) >> 2) << 1) | ((x & 7) >> 2)
    if (m >> b) & 1 != 0:
        v = float(vol.payload[(k + popcount8(m & ((1 << b) - 1))) * 4 + (z & 3), y & 3, x & 3])
    return v


@wp.func
def sample_bricks(vol: Any, f: Frame, p: wp.vec3, floor: float):
    """``sample`` reading the 8 corners through the pool: the same corner indices, weights and
    lerp order, operation by operation, so the value is bitwise the dense one."""
    lo, hi, w = lattice(f, p)
    x0, y0, z0 = lo[0], lo[1], lo[2]
    x1, y1, z1 = hi[0], hi[1], hi[2]
    c000 = vol.bg
    c100 = vol.bg
    c010 = vol.bg
    c110 = vol.bg
    c001 = vol.bg
    c101 = vol.bg
    c011 = vol.bg
    c111 = vol.bg
    if (x0 >> 2) == (x1 >> 2) and (y0 >> 2) == (y1 >> 2) and (z0 >> 2) == (z1 >> 2):
        # All 8 corners in one 4³ sub-brick (about 4 samples in 10): one lookup, one mask test.
        s = brick_slot(vol.top, vol.sub, vol.shift, x0 >> 3, y0 >> 3, z0 >> 3)
        if s >= 0:
            m = int(vol.mask[s])
            b = (((z0 & 7) >> 2) << 2) | (((y0 & 7) >> 2) << 1) | ((x0 & 7) >> 2)
            if (m >> b) & 1 != 0:
                r = (vol.base[s] + popcount8(m & ((1 << b) - 1))) * 4
                c000 = float(vol.payload[r + (z0 & 3), y0 & 3, x0 & 3])
                c100 = float(vol.payload[r + (z0 & 3), y0 & 3, x1 & 3])
                c010 = float(vol.payload[r + (z0 & 3), y1 & 3, x0 & 3])
                c110 = float(vol.payload[r + (z0 & 3), y1 & 3, x1 & 3])
                c001 = float(vol.payload[r + (z1 & 3), y0 & 3, x0 & 3])
                c101 = float(vol.payload[r + (z1 & 3), y0 & 3, x1 & 3])
                c011 = float(vol.payload[r + (z1 & 3), y1 & 3, x0 & 3])
                c111 = float(vol.payload[r + (z1 & 3), y1 & 3, x1 & 3])
    else:
        # At most two bricks per axis; most samples have all 8 corners in one (one table lookup).
        bx0 = x0 >> 3
        by0 = y0 >> 3
        bz0 = z0 >> 3
        bx1 = x1 >> 3
        by1 = y1 >> 3
        bz1 = z1 >> 3
        s000 = brick_slot(vol.top, vol.sub, vol.shift, bx0, by0, bz0)
        s100 = s000
        if bx1 != bx0:
            s100 = brick_slot(vol.top, vol.sub, vol.shift, bx1, by0, bz0)
        s010 = s000
        s110 = s100
        if by1 != by0:
            s010 = brick_slot(vol.top, vol.sub, vol.shift, bx0, by1, bz0)
            s110 = s010
            if bx1 != bx0:
                s110 = brick_slot(vol.top, vol.sub, vol.shift, bx1, by1, bz0)
        s001 = s000
        s101 = s100
        s011 = s010
        s111 = s110
        if bz1 != bz0:
            s001 = brick_slot(vol.top, vol.sub, vol.shift, bx0, by0, bz1)
            s101 = s001
            if bx1 != bx0:
                s101 = brick_slot(vol.top, vol.sub, vol.shift, bx1, by0, bz1)
            s011 = s001
            s111 = s101
            if by1 != by0:
                s011 = brick_slot(vol.top, vol.sub, vol.shift, bx0, by1, bz1)
                s111 = s011
                if bx1 != bx0:
                    s111 = brick_slot(vol.top, vol.sub, vol.shift, bx1, by1, bz1)
        # Each distinct slot's mask and base read once (the corners mostly share one or two).
        m000, k000 = slot_bits(vol, s000)
        m100, k100 = m000, k000
        if s100 != s000:
            m100, k100 = slot_bits(vol, s100)
        m010, k010 = m000, k000
        if s010 != s000:
            m010, k010 = slot_bits(vol, s010)
        m110, k110 = m010, k010
        if s110 != s010:
            m110, k110 = slot_bits(vol, s110)
        m001, k001 = m000, k000
        if s001 != s000:
            m001, k001 = slot_bits(vol, s001)
        m101, k101 = m001, k001
        if s101 != s001:
            m101, k101 = slot_bits(vol, s101)
        m011, k011 = m001, k001
        if s011 != s001:
            m011, k011 = slot_bits(vol, s011)
        m111, k111 = m011, k011
        if s111 != s011:
            m111, k111 = slot_bits(vol, s111)
        c000 = sub_voxel(vol, m000, k000, x0, y0, z0)
        c100 = sub_voxel(vol, m100, k100, x1, y0, z0)
        c010 = sub_voxel(vol, m010, k010, x0, y1, z0)
        c110 = sub_voxel(vol, m110, k110, x1, y1, z0)
        c001 = sub_voxel(vol, m001, k001, x0, y0, z1)
        c101 = sub_voxel(vol, m101, k101, x1, y0, z1)
        c011 = sub_voxel(vol, m011, k011, x0, y1, z1)
        c111 = sub_voxel(vol, m111, k111, x1, y1, z1)
    return blend_above_floor(c000, c100, c010, c110, c001, c101, c011, c111, w, floor)


# ``sample`` for a pool: one overload per struct, chosen by the type of ``vol``.
@wp.func
def sample(vol: BricksU8, f: Frame, p: wp.vec3, floor: float):
    return sample_bricks(vol, f, p, floor)


@wp.func
def sample(vol: BricksU16, f: Frame, p: wp.vec3, floor: float):
    return sample_bricks(vol, f, p, floor)


@wp.func
def sample(vol: BricksI16, f: Frame, p: wp.vec3, floor: float):
    return sample_bricks(vol, f, p, floor)


@wp.func
def sample(vol: BricksF32, f: Frame, p: wp.vec3, floor: float):
    return sample_bricks(vol, f, p, floor)


@wp.struct
class Tf:
    n: int
    vmin: float
    scale: float      # N / (vmax - vmin)
    floor: float      # values at most this are transparent (native/src/range_tree.h, tf_floor)


@wp.func
def classify(tf: Tf, table: wp.array(dtype=wp.vec4), v: float):
    x = wp.clamp((v - tf.vmin) * tf.scale - 0.5, 0.0, float(tf.n - 1))
    i = wp.min(int(wp.floor(x)), tf.n - 2)
    w = x - float(i)
    e0 = table[i]
    e1 = table[i + 1]
    return e0 + w * (e1 - e0)


@wp.func
def march_interval(acc: Acc, r: Ray, ta: float, tb: float, f: Frame,
                   vol: Any, tf: Tf, table: wp.array(dtype=wp.vec4)):
    """Composite the lattice samples with ta - eps <= t_k < tb + eps (and t_k < t_exit)."""
    out = acc
    if out.done == 1:
        return out
    k = int(wp.ceil((ta - f.eps - r.t0) / f.dt - 0.5))
    k = wp.max(k, out.k)
    while out.done == 0:
        t = r.t0 + (float(k) + 0.5) * f.dt
        if t >= r.t1 or t >= tb + f.eps:
            break
        v = sample(vol, f, r.o + r.d * t, tf.floor)
        out.samples += 1
        k += 1
        # At or below the TF's empty floor a value is transparent: its lookup is skipped.
        c = wp.vec4(0.0, 0.0, 0.0, 0.0)
        if v > tf.floor:
            c = classify(tf, table, v)
        if c[3] > 0.0:
            out.nonempty += 1
            # alpha = 1 - (1 - a)^step, which is a itself at step 1
            alpha = c[3]
            if f.step != 1.0:
                alpha = 1.0 - wp.pow(1.0 - c[3], f.step)
            wgt = (1.0 - out.a) * alpha
            out.rgb = out.rgb + wp.vec3(c[0], c[1], c[2]) * wgt
            out.a = out.a + wgt
            if out.a >= f.ert:
                out.done = 1
    out.k = k
    return out


@wp.struct
class Grid:
    dims: wp.vec3i        # cells per axis
    cell: wp.vec3         # cell size in volume space
    sub_cell: wp.vec3     # sub-cell size in volume space
    submask: wp.array3d(dtype=wp.uint64)   # hybrid-pc: pre-classified sub-cells per cell
    cellbox: wp.array3d(dtype=wp.uint32)   # hybrid-pc: per cell the tight box of its non-empty voxel cells
    blockmask: wp.array3d(dtype=wp.uint64)  # hybrid-pc: occupied cells per block of 4^3 cells
    bdims: wp.vec3i       # blocks per axis
    block: wp.vec3        # block size in volume space
    minmax: wp.array3d(dtype=wp.vec2)      # grid / hybrid-mm: value range per cell
    tree: wp.array(dtype=float)            # range tree over the TF alphas
    tree_p: int
    skip: wp.array3d(dtype=wp.uint8)       # hybrid-pc: per cell the distance to the nearest occupied cell (0: occupied)


@wp.func
def range_max(tf: Tf, g: Grid, lo: float, hi: float):
    """Max TF alpha over the entries a value in [lo, hi] can interpolate (Wald's range tree)."""
    # Clamp in float first: near the type's extremes the product overflows to inf, and
    # converting inf to int is undefined.
    top = float(tf.n - 1)
    a = int(wp.floor(wp.clamp((lo - tf.vmin) * tf.scale - 0.5, 0.0, top)))
    b = int(wp.ceil(wp.clamp((hi - tf.vmin) * tf.scale - 0.5, 0.0, top)))
    m = float(0.0)
    off = int(0)
    size = g.tree_p
    while a <= b:
        if (a & 1) == 1:
            m = wp.max(m, g.tree[off + a])
            a += 1
        if (b & 1) == 0:
            m = wp.max(m, g.tree[off + b])
            b -= 1
        # shifts, not //: C integer division truncates -1 // 2 to 0
        a = a >> 1
        b = b >> 1
        off += size
        size = size >> 1
    return m


@wp.func
def cell_full(tf: Tf, g: Grid, cx: int, cy: int, cz: int):
    mm = g.minmax[cz, cy, cx]
    return range_max(tf, g, mm[0], mm[1]) > 0.0


@wp.func
def dda_start(r: Ray, ta: float, size: wp.vec3, lo: wp.vec3i, hi: wp.vec3i):
    """Amanatides–Woo set-up at t = ta on a lattice of cells of ``size``, clamped to cells
    [lo, hi]: the cell, the step per axis and the t of the next wall per axis."""
    p = r.o + r.d * ta
    c = wp.vec3i(0, 0, 0)
    stp = wp.vec3i(0, 0, 0)
    tn = wp.vec3(3.0e38, 3.0e38, 3.0e38)
    for ax in range(3):
        ci = wp.clamp(int(wp.floor(p[ax] / size[ax])), lo[ax], hi[ax])
        c[ax] = ci
        iv = r.inv[ax]
        if iv > 0.0:
            stp[ax] = 1
        elif iv < 0.0:
            stp[ax] = -1
        if iv != 0.0:
            tn[ax] = wall(ci, stp[ax], size[ax], r.o[ax], iv)
    return c, stp, tn


@wp.func
def wall(c: int, s: int, e: float, o: float, iv: float):
    """The ray's t at the next wall of cell ``c`` on one axis, walking with sign ``s`` (cells
    of size ``e``). A multiply by the reciprocal direction, not a division, as the CUDA kernel
    does: the walls are off the exact ones by a few ulps of t, far inside eps."""
    return (float(wp.where(s > 0, c + 1, c)) * e - o) * iv


@wp.func
def dda_exit(tn: wp.vec3):
    """The t where the ray leaves the walk's cell."""
    return wp.min(wp.min(tn[0], tn[1]), tn[2])


@wp.func
def dda_step(c: wp.vec3i, stp: wp.vec3i, tn: wp.vec3, r: Ray, size: wp.vec3):
    """The cell past the nearest wall (ties to the lower axis) and the walls' t after it.

    The axis is found by comparisons, never held as an index: a vector indexed by a variable
    lives in memory, and the walk then costs a load and a store a step."""
    nc = wp.vec3i(c[0], c[1], c[2])
    nt = wp.vec3(tn[0], tn[1], tn[2])
    if tn[2] < wp.min(tn[0], tn[1]):
        nc[2] = c[2] + stp[2]
        nt[2] = wall(nc[2], stp[2], size[2], r.o[2], r.inv[2])
    elif tn[1] < tn[0]:
        nc[1] = c[1] + stp[1]
        nt[1] = wall(nc[1], stp[1], size[1], r.o[1], r.inv[1])
    else:
        nc[0] = c[0] + stp[0]
        nt[0] = wall(nc[0], stp[0], size[0], r.o[0], r.inv[0])
    return nc, nt


@wp.func
def cell_at(c: int, s: int, n: int, last: int, e: float, o: float, d: float, iv: float, t: float):
    """The walk's cell on one axis at ``t``, within ``n`` cells of ``c``: the point's, then set by
    the walls' own t (the cell whose wall behind is at or before t and whose wall ahead is after
    it), so the walk after a jump stands where the cell-by-cell walk would."""
    if s == 0:
        return c
    j = wp.clamp(int(wp.floor((o + d * t) / e)), wp.max(c - n, 0), wp.min(c + n, last))
    if wall(j, s, e, o, iv) <= t:
        j += s
    elif wall(j - s, s, e, o, iv) > t:
        j -= s
    return j


@wp.func
def dda_jump(c: wp.vec3i, stp: wp.vec3i, n: int, hi: wp.vec3i, r: Ray, size: wp.vec3):
    """Out of the cube of cells [c - n, c + n] (all empty) in one step: the t where the ray leaves
    it, the cell past that wall and the walls' t after it. The cube's far walls are the walls the
    cell-by-cell walk would cross there (the same float expressions), so the walk goes on as if
    it had stepped through every cell (``hi``: the grid's last cell per axis)."""
    big = float(3.0e38)
    tx = big
    ty = big
    tz = big
    if stp[0] != 0:
        tx = wall(c[0] + stp[0] * n, stp[0], size[0], r.o[0], r.inv[0])
    if stp[1] != 0:
        ty = wall(c[1] + stp[1] * n, stp[1], size[1], r.o[1], r.inv[1])
    if stp[2] != 0:
        tz = wall(c[2] + stp[2] * n, stp[2], size[2], r.o[2], r.inv[2])
    te = wp.min(wp.min(tx, ty), tz)
    nc = wp.vec3i(cell_at(c[0], stp[0], n, hi[0], size[0], r.o[0], r.d[0], r.inv[0], te),
                  cell_at(c[1], stp[1], n, hi[1], size[1], r.o[1], r.d[1], r.inv[1], te),
                  cell_at(c[2], stp[2], n, hi[2], size[2], r.o[2], r.d[2], r.inv[2], te))
    # the exit axis as dda_step picks it (ties to the lower axis)
    if tz < wp.min(tx, ty):
        nc[2] = c[2] + stp[2] * (n + 1)
    elif ty < tx:
        nc[1] = c[1] + stp[1] * (n + 1)
    else:
        nc[0] = c[0] + stp[0] * (n + 1)
    nt = wp.vec3(big, big, big)
    if stp[0] != 0:
        nt[0] = wall(nc[0], stp[0], size[0], r.o[0], r.inv[0])
    if stp[1] != 0:
        nt[1] = wall(nc[1], stp[1], size[1], r.o[1], r.inv[1])
    if stp[2] != 0:
        nt[2] = wall(nc[2], stp[2], size[2], r.o[2], r.inv[2])
    return nc, nt, te


@wp.func
def dda_inside(c: wp.vec3i, lo: wp.vec3i, hi: wp.vec3i):
    return c[0] >= lo[0] and c[1] >= lo[1] and c[2] >= lo[2] and c[0] <= hi[0] and c[1] <= hi[1] and c[2] <= hi[2]


@wp.func
def march_runs(acc: Acc, r: Ray, ta: float, tb: float, lo: wp.vec3i, hi: wp.vec3i, size: wp.vec3, m: wp.uint64,
               f: Frame, vol: Any, tf: Tf, table: wp.array(dtype=wp.vec4)):
    """The DDA over the cells ``lo``..``hi`` (at most 4 per axis) of ``size`` in [ta, tb),
    marching those whose bit is set in ``m`` (bit z * 16 + y * 4 + x, relative to ``lo``): a
    cell's 4^3 sub-cells. Walls are the lattice's global walls, so the last one meets the
    enclosing cell's within a few ulps, inside eps."""
    out = acc
    s, stp, tn = dda_start(r, ta, size, lo, hi)
    t = ta
    # A run of occupied cells is marched as one interval: the same samples as one interval
    # per cell (each starts at the cursor the last left), for one call.
    run = float(-1.0)
    while t < tb:
        te = wp.min(dda_exit(tn), tb)
        out.steps += 1
        bit = ((s[2] - lo[2]) * 4 + (s[1] - lo[1])) * 4 + (s[0] - lo[0])
        if ((m >> wp.uint64(bit)) & wp.uint64(1)) != wp.uint64(0):
            if run < 0.0:
                run = t
        elif run >= 0.0:
            out = march_interval(out, r, run, t, f, vol, tf, table)
            run = -1.0
            if out.done == 1:
                break
        t = te
        s, tn = dda_step(s, stp, tn, r, size)
        if not dda_inside(s, lo, hi):
            break
    if run >= 0.0:
        out = march_interval(out, r, run, t, f, vol, tf, table)
    return out


@wp.func
def march_sub_cells(acc: Acc, r: Ray, ta: float, tb: float, c: wp.vec3i, m: wp.uint64, f: Frame, g: Grid,
                    vol: Any, tf: Tf, table: wp.array(dtype=wp.vec4)):
    """The occupied ones (bits of ``m``) of cell ``c``'s 4^3 sub-cells in [ta, tb)."""
    lo = c * 4
    return march_runs(acc, r, ta, tb, lo, lo + wp.vec3i(3, 3, 3), g.sub_cell, m, f, vol, tf, table)


@wp.func
def march_cell_box(acc: Acc, r: Ray, ta: float, tb: float, c: wp.vec3i, box: wp.uint32, f: Frame, g: Grid,
                   vol: Any, tf: Tf, table: wp.array(dtype=wp.vec4)):
    """Cell ``c`` marched whole in [ta, tb), clipped to the tight box of its non-empty voxel cells
    (``box``, Index.cell_box): a non-empty sample lies in a non-empty voxel cell, so the samples
    outside the box are empty ones, and the clip costs one box test where the sub-cell walk
    costs a DDA."""
    b = int(box)
    m = (1 << CELL_BOX_BITS) - 1
    # The voxel size, exactly (sub_cell is SUB_CELL = 4 voxels, a power of two): walls on the
    # sub-cell lattice are the same floats as the sub-cell walk's.
    s = g.sub_cell * (1.0 / float(SUB_CELL))
    o = wp.vec3i(c[0] * CELL, c[1] * CELL, c[2] * CELL)
    lo = wp.vec3(float(o[0] + (b & m)) * s[0], float(o[1] + ((b >> CELL_BOX_BITS) & m)) * s[1],
                 float(o[2] + ((b >> (2 * CELL_BOX_BITS)) & m)) * s[2])
    hi = wp.vec3(float(o[0] + ((b >> (3 * CELL_BOX_BITS)) & m)) * s[0],
                 float(o[1] + ((b >> (4 * CELL_BOX_BITS)) & m)) * s[1],
                 float(o[2] + ((b >> (5 * CELL_BOX_BITS)) & m)) * s[2])
    h = box_hit(r, lo, hi)
    a = wp.max(ta, h[0])
    e = wp.min(tb, h[1])
    out = acc
    if a <= e + f.eps:
        out = march_interval(out, r, a, e, f, vol, tf, table)
    return out


@wp.func
def march_block(acc: Acc, r: Ray, ta: float, tb: float, b: wp.vec3i, mb: wp.uint64, f: Frame, g: Grid,
                vol: Any, tf: Tf, table: wp.array(dtype=wp.vec4)):
    """The occupied ones (bits of ``mb``) of block ``b``'s (up to) 4^3 cells in [ta, tb): their
    sub-cells, or with ``f.sub`` off the cells whole, each clipped to its box. The same cells and
    intervals as ``march_cells``."""
    lo = b * 4
    hi = wp.vec3i(wp.min(lo[0] + 3, g.dims[0] - 1), wp.min(lo[1] + 3, g.dims[1] - 1), wp.min(lo[2] + 3, g.dims[2] - 1))
    out = acc
    c, stp, tn = dda_start(r, ta, g.cell, lo, hi)
    t = ta
    while t < tb and out.done == 0:
        te = wp.min(dda_exit(tn), tb)
        out.steps += 1
        bit = ((c[2] - lo[2]) * 4 + (c[1] - lo[1])) * 4 + (c[0] - lo[0])
        if ((mb >> wp.uint64(bit)) & wp.uint64(1)) != wp.uint64(0):
            if f.sub == 1:
                out = march_sub_cells(out, r, t, te, c, g.submask[c[2], c[1], c[0]], f, g, vol, tf, table)
            else:
                out = march_cell_box(out, r, t, te, c, g.cellbox[c[2], c[1], c[0]], f, g, vol, tf, table)
        t = te
        c, tn = dda_step(c, stp, tn, r, g.cell)
        if not dda_inside(c, lo, hi):
            break
    return out


@wp.func
def march_blocks(acc: Acc, r: Ray, ta: float, tb: float, f: Frame, g: Grid,
                 vol: Any, tf: Tf, table: wp.array(dtype=wp.vec4)):
    """hybrid-pc's DDA over the blocks of 4^3 cells in [ta, tb): the cells of an occupied block
    are walked by ``march_block``, an empty block is one step."""
    out = acc
    if ta >= tb or out.done == 1:
        return out
    hi = g.bdims - wp.vec3i(1, 1, 1)
    b, stp, tn = dda_start(r, ta, g.block, wp.vec3i(0, 0, 0), hi)
    t = ta
    while t < tb and out.done == 0:
        te = wp.min(dda_exit(tn), tb)
        out.steps += 1
        mb = g.blockmask[b[2], b[1], b[0]]
        if mb != wp.uint64(0):
            out = march_block(out, r, t, te, b, mb, f, g, vol, tf, table)
        t = te
        b, tn = dda_step(b, stp, tn, r, g.block)
        if not dda_inside(b, wp.vec3i(0, 0, 0), hi):
            break
    return out


@wp.func
def march_cells(acc: Acc, r: Ray, ta: float, tb: float, method: int, f: Frame, g: Grid,
                vol: Any, tf: Tf, table: wp.array(dtype=wp.vec4)):
    """Amanatides–Woo DDA over the 16³ cells in [ta, tb); marches only the non-empty ones."""
    out = acc
    if ta >= tb or out.done == 1:
        return out
    hi = g.dims - wp.vec3i(1, 1, 1)
    c, stp, tn = dda_start(r, ta, g.cell, wp.vec3i(0, 0, 0), hi)
    t = ta
    while t < tb and out.done == 0:
        te = wp.min(dda_exit(tn), tb)
        out.steps += 1
        jump = int(0)
        if method == HYBRID_PC:
            # With the jump on, the distance to the nearest occupied cell (0 exactly where this
            # one is occupied) decides both; the mask or box is read only where the cell is occupied.
            occupied = True
            if f.skip == 1:
                d = int(g.skip[c[2], c[1], c[0]])
                occupied = d == 0
                jump = d - 1
            if occupied:
                if f.sub == 1:
                    m = g.submask[c[2], c[1], c[0]]
                    if m != wp.uint64(0):
                        out = march_sub_cells(out, r, t, te, c, m, f, g, vol, tf, table)
                else:
                    box = g.cellbox[c[2], c[1], c[0]]
                    if box != wp.uint32(0):
                        out = march_cell_box(out, r, t, te, c, box, f, g, vol, tf, table)
        elif cell_full(tf, g, c[0], c[1], c[2]):
            out = march_interval(out, r, t, te, f, vol, tf, table)
        if jump > 0:
            c, tn, tj = dda_jump(c, stp, jump, hi, r, g.cell)
            t = wp.max(t, wp.min(tj, tb))
        else:
            t = te
            c, tn = dda_step(c, stp, tn, r, g.cell)
        if not dda_inside(c, wp.vec3i(0, 0, 0), hi):
            break
    return out


@wp.func
def leaf_box(leaves: wp.array2d(dtype=float), i: int):
    return wp.vec3(leaves[i, 0], leaves[i, 1], leaves[i, 2]), wp.vec3(leaves[i, 3], leaves[i, 4], leaves[i, 5])


@wp.func
def node_box(nodes: wp.array2d(dtype=wp.int32), i: int, f: Frame):
    sp = wp.vec3(1.0 / f.inv_spacing[0], 1.0 / f.inv_spacing[1], 1.0 / f.inv_spacing[2])
    lo = wp.vec3(float(nodes[i, 0]) * sp[0], float(nodes[i, 1]) * sp[1], float(nodes[i, 2]) * sp[2])
    hi = wp.vec3(float(nodes[i, 3]) * sp[0], float(nodes[i, 4]) * sp[1], float(nodes[i, 5]) * sp[2])
    return lo, hi


@wp.kernel
def march(f: Frame, method: int, row0: int, col0: int,
          vol: Any, tf: Tf, table: wp.array(dtype=wp.vec4),
          leaves: wp.array2d(dtype=float), nodes: wp.array2d(dtype=wp.int32), g: Grid,
          image: wp.array3d(dtype=float), samples: wp.array2d(dtype=wp.int32),
          steps: wp.array2d(dtype=wp.int32), nonempty: wp.array2d(dtype=wp.int32)):
    iy, jx = wp.tid()
    y = iy + row0
    ix = jx + col0
    r = make_ray(f, ix + f.x0, y + f.y0)
    acc = Acc()
    acc.rgb = wp.vec3(0.0, 0.0, 0.0)
    if r.t0 < r.t1:
        if method == NAIVE:
            acc = march_interval(acc, r, r.t0, r.t1, f, vol, tf, table)
        elif method == GRID:
            acc = march_cells(acc, r, r.t0, r.t1, method, f, g, vol, tf, table)
        elif method == KD_DEEP:
            st = stack_t()
            st[0] = 0
            sp = int(0)
            if nodes.shape[0] > 0:   # an all-transparent TF leaves no tree
                sp = 1
            while sp > 0 and acc.done == 0:
                sp -= 1
                n = st[sp]
                lo, hi = node_box(nodes, n, f)
                h = box_hit(r, lo, hi)
                acc.steps += 1
                if h[0] <= h[1] + f.eps:
                    axis = nodes[n, 7]
                    if axis < 0:
                        acc = march_interval(acc, r, h[0], h[1], f, vol, tf, table)
                    elif sp + 2 <= STACK:
                        near = nodes[n, 6]
                        far = near + 1
                        if r.d[axis] < 0.0:
                            near = far
                            far = nodes[n, 6]
                        st[sp] = far
                        st[sp + 1] = near
                        sp += 2
        else:
            # kd-shallow, hybrid-mm, hybrid-pc: the leaves sorted front to back for this frame
            for i in range(leaves.shape[0]):
                if acc.done == 0:
                    lo, hi = leaf_box(leaves, i)
                    h = box_hit(r, lo, hi)
                    acc.steps += 1
                    if h[0] <= h[1] + f.eps:
                        if method == KD_SHALLOW:
                            acc = march_interval(acc, r, h[0], h[1], f, vol, tf, table)
                        elif method == HYBRID_PC and f.blocks == 1:
                            acc = march_blocks(acc, r, h[0], h[1], f, g, vol, tf, table)
                        else:
                            acc = march_cells(acc, r, h[0], h[1], method, f, g, vol, tf, table)
    image[y, ix, 0] = acc.rgb[0]
    image[y, ix, 1] = acc.rgb[1]
    image[y, ix, 2] = acc.rgb[2]
    image[y, ix, 3] = acc.a
    if f.counters == 1:
        samples[y, ix] = acc.samples
        steps[y, ix] = acc.steps
        nonempty[y, ix] = acc.nonempty


# The voxel types the kernel marches, dense and as a brick pool, each an explicit overload of
# ``march``, so the whole module compiles ahead of time (native/warp_aot_build.py) instead of
# at a volume's first frame.
VOXEL_TYPES = {"uint8": wp.uint8, "uint16": wp.uint16, "int16": wp.int16, "float32": wp.float32}
BRICK_TYPES = {"uint8": BricksU8, "uint16": BricksU16, "int16": BricksI16, "float32": BricksF32}
for _t in VOXEL_TYPES.values():
    wp.overload(march, {"vol": wp.array3d(dtype=_t)})
for _b in BRICK_TYPES.values():
    wp.overload(march, {"vol": _b})
