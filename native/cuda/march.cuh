// The ray marcher's device code: one integral for every method (DESIGN.md §5).
// Every function mirrors its namesake in hyvol/rendering/warp_kernels.py (march_interval here
// fetches two samples at a time, and composites the same ones in the same order); a method only
// chooses the lattice intervals [ta, tb) it marches. march_interval takes lattice indices
// k >= cursor whose t_k lies in the interval widened by eps (the robustness rule of
// docs/ARCHITECTURE.md), so no sample is dropped or taken twice.
#pragma once
#include <cuda_fp16.h>
#include <cuda_runtime.h>

#include "params.h"
#include "../src/range_tree.h"

namespace hyvol {

// hybrid-pc walking blocks of 4^3 cells first: a kernel id of its own (not a method), so the
// block walk is its own instances and the plain walk keeps its registers.
constexpr int kHybridPcBlocks = N_METHODS;
// hybrid-pc's cell walk leaving empty cubes of cells in one step (cell_skip): its own instances
// too, since the jump's code in the plain walk's loop slowed its sub-cell walk by a fifth to a
// half on an H100 (RESULTS), even where it never jumped.
constexpr int kHybridPcSkip = N_METHODS + 1;

// The march kernels' thread block: 16 x 8 pixels (8 x 8 and 32 x 4 were slower, bench/variants).
constexpr int kBlockX = 16, kBlockY = 8;

struct LaunchArgs {
    FrameDesc f;
    PixelRect lit;                  // the pixels the launch covers
    VolumeDesc vol;
    TfDesc tf;
    GridDesc grid;
    const void *voxels;             // linear memory (sw filter), x fastest; a pool's payload
    cudaTextureObject_t vol_tex;    // 3-D texture, hardware trilinear (hw filter); a pool's atlas
    cudaTextureObject_t atlas_pt_tex;  // a pool's atlas, texel by texel (sw filter)
    PoolDesc pool;                  // a pool's lookup (pool kernels only)
    const int *pool_top, *pool_sub; // the table for this launch's filter
    const unsigned long long *pool_mask;  // sw: per record, its 8 bricks' kept 4^3 sub-bricks (native/src/pool_records.h)
    const int4 *pool_base;          // sw: per record, its 8 bricks' first kept sub-brick (two int4)
    const float4 *tf_table;         // N entries (sw filter)
    cudaTextureObject_t tf_tex;     // 1-D texture, hardware linear (hw filter)
    const float *leaves;            // L x 6 volume-space boxes, front to back for this frame
    int n_leaves;
    const int *nodes;               // M x 8 flat k-d tree
    int n_nodes;
    const unsigned long long *submask;  // gz x gy x gx pre-classified 4^3 sub-cells per cell (hybrid-pc)
    const unsigned long long *blockmask;  // bz x by x bx occupied cells per block of 4^3 (hybrid-pc)
    const unsigned char *skip;      // gz x gy x gx distance to the nearest occupied cell, 0 if occupied (hybrid-pc)
    const unsigned *cellbox;        // gz x gy x gx tight box of the non-empty voxel cells, 0 if empty (hybrid-pc)
    const float2 *minmax;           // gz x gy x gx value ranges (grid, hybrid-mm)
    const float *tree;              // range tree, 2P - 1 floats (copied to shared memory)
    float4 *image;                  // height x width premultiplied RGBA
    int *samples, *steps;           // height x width counters (null when off)
    int *nonempty;                  // samples with alpha > 0: the oracle, for an exact method
};

struct Ray {
    float3 o, d;
    float3 inv;    // 1 / d per axis (0 where d is 0): boxes and cell walls cost a multiply
    float t0, t1;  // t_enter, t_exit
};

struct Acc {
    float r, g, b, a;
    int k;        // lattice cursor: next index not yet taken
    int samples, steps, nonempty;
    bool done;
};

__device__ inline float3 f3(Vec3 v) { return make_float3(v.x, v.y, v.z); }
__device__ inline float comp(float3 v, int i) { return i == 0 ? v.x : (i == 1 ? v.y : v.z); }
// The ray's point at t, and the t of lattice sample k (DESIGN.md §5: t_k = t_enter + (k + 0.5) dt).
__device__ inline float3 point_at(const Ray &r, float t) {
    return make_float3(r.o.x + r.d.x * t, r.o.y + r.d.y * t, r.o.z + r.d.z * t);
}
__device__ inline float lattice_t(const Ray &r, float dt, int k) { return r.t0 + (float(k) + 0.5f) * dt; }

// Below 1e-30 a direction is taken as parallel to the axis: its 1/d would overflow, and no
// crossing it could reach lies within float range of the volume.
__device__ inline float inverse(float d) { return fabsf(d) >= 1e-30f ? 1.0f / d : 0.0f; }

__device__ inline Ray make_ray(const FrameDesc &f, const VolumeDesc &vol, int px, int py) {
    float a = (float(px) + 0.5f) * f.sx + f.ox;
    float b = (float(py) + 0.5f) * f.sy + f.oy;
    Ray r;
    float3 u = f3(f.u), v = f3(f.v), w = f3(f.w), e = f3(f.eye);
    if (f.ortho) {
        r.o = make_float3(e.x + u.x * a + v.x * b, e.y + u.y * a + v.y * b, e.z + u.z * a + v.z * b);
        r.d = w;
    } else {
        float3 d = make_float3(w.x + u.x * a + v.x * b, w.y + u.y * a + v.y * b, w.z + u.z * a + v.z * b);
        float len = sqrtf(d.x * d.x + d.y * d.y + d.z * d.z);
        r.o = e;
        r.d = make_float3(d.x / len, d.y / len, d.z / len);
    }
    float t0 = 0.0f, t1 = 3.0e38f;
    float ext[3] = {vol.extent.x, vol.extent.y, vol.extent.z};
#pragma unroll
    for (int ax = 0; ax < 3; ++ax) {
        float o = comp(r.o, ax), d = comp(r.d, ax);
        if (d == 0.0f) {
            if (o < 0.0f || o > ext[ax]) t1 = -1.0f;
        } else {
            float ta = (0.0f - o) / d, tb = (ext[ax] - o) / d;
            t0 = fmaxf(t0, fminf(ta, tb));
            t1 = fminf(t1, fmaxf(ta, tb));
        }
    }
    r.t0 = t0;
    r.t1 = t1;
    r.inv = make_float3(inverse(r.d.x), inverse(r.d.y), inverse(r.d.z));
    return r;
}

// The ray's interval inside [lo, hi], clipped to the volume's [t0, t1]. Multiplying by 1/d
// puts its ends a few ulps of t off the exact ones, far inside eps (the volume's own
// [t0, t1], which fixes the sample lattice, is divided exactly in make_ray).
__device__ inline float2 box_hit(const Ray &r, const float *lo, const float *hi) {
    float t0 = r.t0, t1 = r.t1;
#pragma unroll
    for (int ax = 0; ax < 3; ++ax) {
        float o = comp(r.o, ax), iv = comp(r.inv, ax);
        if (iv == 0.0f) {
            if (o < lo[ax] || o > hi[ax]) t1 = -1.0f;
        } else {
            float ta = (lo[ax] - o) * iv, tb = (hi[ax] - o) * iv;
            t0 = fmaxf(t0, fminf(ta, tb));
            t1 = fminf(t1, fmaxf(ta, tb));
        }
    }
    return make_float2(t0, t1);
}

// Voxels kept as a brick pool: the kernels are instantiated for Bricks<T> (the compact payload;
// for the hw filter, the atlas it filters) or Atlas<T> (the atlas read texel by texel by the sw
// filter) in place of T, so each launch runs only its own sampler's code.
template <typename T>
struct Bricks {};
template <typename T>
struct Atlas {};
template <typename T>
struct IsPool {
    static constexpr bool value = false;
};
template <typename T>
struct IsPool<Bricks<T>> {
    static constexpr bool value = true;
};
template <typename T>
struct IsPool<Atlas<T>> {
    static constexpr bool value = true;
};

template <typename T>
__device__ inline float voxel(const T *v, const VolumeDesc &vol, int x, int y, int z) {
    size_t i = (size_t(z) * size_t(vol.ny) + size_t(y)) * size_t(vol.nx) + size_t(x);
    return float(__ldg(v + i));
}

// The 2^3 voxels a trilinear sample at p blends (clamp to edge) and its weights.
struct Footprint {
    int x0, x1, y0, y1, z0, z1;
    float wx, wy, wz;
};

__device__ inline Footprint footprint(const VolumeDesc &vol, float3 p) {
    float qx = p.x * vol.inv_spacing.x - 0.5f, qy = p.y * vol.inv_spacing.y - 0.5f,
          qz = p.z * vol.inv_spacing.z - 0.5f;
    float fx0 = floorf(qx), fy0 = floorf(qy), fz0 = floorf(qz);
    Footprint f;
    f.wx = qx - fx0;
    f.wy = qy - fy0;
    f.wz = qz - fz0;
    int ix = int(fx0), iy = int(fy0), iz = int(fz0);
    f.x0 = min(max(ix, 0), vol.nx - 1);
    f.x1 = min(max(ix + 1, 0), vol.nx - 1);
    f.y0 = min(max(iy, 0), vol.ny - 1);
    f.y1 = min(max(iy + 1, 0), vol.ny - 1);
    f.z0 = min(max(iz, 0), vol.nz - 1);
    f.z1 = min(max(iz + 1, 0), vol.nz - 1);
    return f;
}

// Trilinear blend in float32 arithmetic, x then y then z (the Warp kernel's order).
__device__ inline float trilinear(const Footprint &f, float c000, float c100, float c010, float c110, float c001,
                                  float c101, float c011, float c111) {
    float c00 = c000 + f.wx * (c100 - c000), c10 = c010 + f.wx * (c110 - c010);
    float c01 = c001 + f.wx * (c101 - c001), c11 = c011 + f.wx * (c111 - c011);
    float c0 = c00 + f.wy * (c10 - c00), c1 = c01 + f.wy * (c11 - c01);
    return c0 + f.wz * (c1 - c0);
}

// Trilinear reconstruction, clamp to edge, in float32 arithmetic (the `sw` filter).
template <typename T>
__device__ inline float sample_sw(const LaunchArgs &A, float3 p) {
    const VolumeDesc &vol = A.vol;
    Footprint f = footprint(vol, p);
    // One 64-bit index, the lower corner's; the other seven are steps of 0 or 1 along x, of 0
    // or a row along y (below 2^31: an axis is), of 0 or a slice along z from it.
    const size_t nx = size_t(vol.nx), slice = nx * size_t(vol.ny);
    const T *c = static_cast<const T *>(A.voxels) + (size_t(f.z0) * size_t(vol.ny) + size_t(f.y0)) * nx + size_t(f.x0);
    const int dx = f.x1 - f.x0, dy = (f.y1 - f.y0) * vol.nx;
    const T *u = c + (f.z1 != f.z0 ? slice : size_t(0));
    const float c000 = float(__ldg(c)), c100 = float(__ldg(c + dx)), c010 = float(__ldg(c + dy)),
                c110 = float(__ldg(c + dy + dx)), c001 = float(__ldg(u)), c101 = float(__ldg(u + dx)),
                c011 = float(__ldg(u + dy)), c111 = float(__ldg(u + dy + dx));
    // All eight at or below the TF's empty floor: the blend would be too, and either is transparent.
    const float top = fmaxf(fmaxf(fmaxf(c000, c100), fmaxf(c010, c110)), fmaxf(fmaxf(c001, c101), fmaxf(c011, c111)));
    if (top <= A.tf.floor) return top;
    return trilinear(f, c000, c100, c010, c110, c001, c101, c011, c111);
}

// The pool table's entry for brick (bx, by, bz); -1 where its region holds nothing.
__device__ inline int pool_entry(const LaunchArgs &A, int bx, int by, int bz) {
    // 32-bit index arithmetic (set_pool refuses tables of 2^32 entries or more): a 64-bit
    // multiply is several instructions, and this runs for every sample.
    const PoolDesc &P = A.pool;
    const unsigned sh = unsigned(P.shift);
    const unsigned t = (unsigned(bz >> sh) * unsigned(P.ry) + unsigned(by >> sh)) * unsigned(P.rx) + unsigned(bx >> sh);
    const int blk = __ldg(A.pool_top + t);
    if (blk < 0) return -1;
    const unsigned m = (1u << sh) - 1u;
    const unsigned i = unsigned(blk) << (3u * sh) | ((unsigned(bz) & m) << sh | (unsigned(by) & m)) << sh | (unsigned(bx) & m);
    return __ldg(A.pool_sub + i);
}

// Voxel (x, y, z) of a brick with kept sub-bricks m whose first is base: its 4^3 sub-brick, if
// kept, is the base plus the kept sub-bricks before it in the mask (native/src/pool.h).
template <typename T>
__device__ inline float brick_voxel(const T *v, float bg, unsigned m, int base, int x, int y, int z) {
    const int b = (((z & 7) >> 2) << 2) | (((y & 7) >> 2) << 1) | ((x & 7) >> 2);
    const size_t k = size_t(base) + size_t(__popc(m & ((1u << b) - 1u)));
    return (m >> b & 1u) ? float(__ldg(v + ((k << 6) | size_t(((z & 3) << 4) | ((y & 3) << 2) | (x & 3))))) : bg;
}

// Of a record's eight bricks, the one a corner reads: +x where the corner takes x1 and x1 lies
// in the next brick (cx, cy, cz), likewise y and z. Selects, not an indexed array, keep it in registers.
__device__ inline int pick(int4 lo, int4 hi, bool cx, bool cy, bool cz) {
    const int a = cy ? (cx ? lo.w : lo.z) : (cx ? lo.y : lo.x);
    const int b = cy ? (cx ? hi.w : hi.z) : (cx ? hi.y : hi.x);
    return cz ? b : a;
}

// sample_sw reading the 8 voxels through the compact payload: the same footprint and blend, so
// the value is bitwise the dense one. One table entry and one record per sample, whatever bricks
// the corners lie in (native/src/pool_records.h): every thread of a warp runs the same
// instructions, where branching on one brick, one sub-brick or several ran all three paths.
template <typename T>
__device__ inline float sample_sw(const LaunchArgs &A, float3 p, Bricks<T>) {
    Footprint f = footprint(A.vol, p);
    const float bg = A.pool.bg;
    const int r = pool_entry(A, f.x0 >> 3, f.y0 >> 3, f.z0 >> 3);
    if (r < 0) return bg;  // the lower corner's brick and its +neighbours are background
    const int4 b0 = __ldg(A.pool_base + 2 * size_t(r)), b1 = __ldg(A.pool_base + 2 * size_t(r) + 1);
    const unsigned long long M = __ldg(A.pool_mask + r);
    const bool sx = (f.x1 >> 3) != (f.x0 >> 3), sy = (f.y1 >> 3) != (f.y0 >> 3), sz = (f.z1 >> 3) != (f.z0 >> 3);
    const T *v = static_cast<const T *>(A.voxels);
    float c[8];
#pragma unroll
    for (int i = 0; i < 8; ++i) {
        const bool cx = (i & 1) && sx, cy = (i & 2) && sy, cz = (i & 4) && sz;
        const int d = int(cx) | int(cy) << 1 | int(cz) << 2;
        const unsigned m = unsigned(M >> (8 * d)) & 0xffu;
        c[i] = brick_voxel(v, bg, m, pick(b0, b1, cx, cy, cz), (i & 1) ? f.x1 : f.x0, (i & 2) ? f.y1 : f.y0,
                           (i & 4) ? f.z1 : f.z0);
    }
    return trilinear(f, c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]);
}

// A texel as stored, read through a point-sampled texture (halves come back as floats).
template <typename T>
__device__ inline float texel(cudaTextureObject_t t, float x, float y, float z) {
    return float(tex3D<T>(t, x, y, z));
}
template <>
__device__ inline float texel<__half>(cudaTextureObject_t t, float x, float y, float z) {
    return tex3D<float>(t, x, y, z);
}

// sample_sw through the pool's atlas, texel by texel: the slot of the tile holding the lower
// corner holds all eight (its +x/+y/+z apron), so one table entry per sample; the same footprint
// and blend as the dense sampler, so the value is bitwise the dense one.
template <typename T>
__device__ inline float sample_sw(const LaunchArgs &A, float3 p, Atlas<T>) {
    Footprint f = footprint(A.vol, p);
    const int e = pool_entry(A, f.x0 >> 3, f.y0 >> 3, f.z0 >> 3);
    const unsigned u = e < 0 ? 0u : unsigned(e);
    const int S = A.pool.slot, m = A.pool.tile_mask;
    const float ax = float(int(u & 2047u) * S + (f.x0 & m)) + 0.5f;
    const float ay = float(int(u >> 11 & 2047u) * S + (f.y0 & m)) + 0.5f;
    const float az = float(int(u >> 22) * S + (f.z0 & m)) + 0.5f;
    const float bx = ax + float(f.x1 - f.x0), by = ay + float(f.y1 - f.y0), bz = az + float(f.z1 - f.z0);
    const cudaTextureObject_t t = A.atlas_pt_tex;
    return trilinear(f, texel<T>(t, ax, ay, az), texel<T>(t, bx, ay, az), texel<T>(t, ax, by, az),
                     texel<T>(t, bx, by, az), texel<T>(t, ax, ay, bz), texel<T>(t, bx, ay, bz),
                     texel<T>(t, ax, by, bz), texel<T>(t, bx, by, bz));
}

// The texture unit blends with 9-bit fixed-point weights (8 fractional bits, CUDA Programming
// Guide, "Linear Filtering"), and how it turns a float coordinate into them is not specified:
// a coordinate moved by whole texels, as an atlas slot moves it, can land on another weight
// (bench/probes/hw_atlas_coords.cu counts how often). So every hw sample first rounds its
// texel coordinate to a multiple of 1/256: the unit then reads it exactly, the move into a slot
// is exact in float, and the dense texture and the atlas blend the same texels with the same
// weights. The rounding is within the unit's own quantisation.
constexpr float kHwSteps = 256.0f;

__device__ inline float hw_snap(float c) { return rintf(c * kHwSteps) * (1.0f / kHwSteps); }

// Hardware trilinear: texel centres at i + 0.5, clamp addressing.
__device__ inline float sample_hw(const LaunchArgs &A, float3 p) {
    const VolumeDesc &vol = A.vol;
    float v = tex3D<float>(A.vol_tex, hw_snap(p.x * vol.inv_spacing.x), hw_snap(p.y * vol.inv_spacing.y),
                           hw_snap(p.z * vol.inv_spacing.z));
    return v * vol.hw_scale;
}

// sample_hw through the pool's atlas: the slot of the tile holding the lower texel, then the
// same texel pair and weight on each axis as the dense texture's. Coordinates are clamped to
// [0.5, n - 0.5] (clamp addressing reads the edge texel there, as the clamped slot does).
__device__ inline float sample_hw(const LaunchArgs &A, float3 p, Bricks<float>) {
    const VolumeDesc &vol = A.vol;
    float qx = fminf(fmaxf(hw_snap(p.x * vol.inv_spacing.x) - 0.5f, 0.0f), float(vol.nx - 1));
    float qy = fminf(fmaxf(hw_snap(p.y * vol.inv_spacing.y) - 0.5f, 0.0f), float(vol.ny - 1));
    float qz = fminf(fmaxf(hw_snap(p.z * vol.inv_spacing.z) - 0.5f, 0.0f), float(vol.nz - 1));
    // q >= 0, so the voxel is q's integer part (a truncating conversion, no floor).
    const int ix = int(qx), iy = int(qy), iz = int(qz);
    int e = pool_entry(A, ix >> 3, iy >> 3, iz >> 3);
    unsigned u = e < 0 ? 0u : unsigned(e);
    // q moved by the slot's offset from its tile, a whole number: exact below 2^15 texels with
    // q's 8 fractional bits, and slots end below 2^15.
    const int S = A.pool.slot, t = ~A.pool.tile_mask;
    float ax = qx + (float(int(u & 2047u) * S - (ix & t)) + 0.5f);
    float ay = qy + (float(int(u >> 11 & 2047u) * S - (iy & t)) + 0.5f);
    float az = qz + (float(int(u >> 22) * S - (iz & t)) + 0.5f);
    return tex3D<float>(A.vol_tex, ax, ay, az) * vol.hw_scale;
}

__device__ inline float4 classify_sw(const LaunchArgs &A, float v) {
    const TfDesc &tf = A.tf;
    float x = fminf(fmaxf((v - tf.vmin) * tf.scale - 0.5f, 0.0f), float(tf.n - 1));
    int i = min(int(floorf(x)), tf.n - 2);
    float w = x - float(i);
    float4 e0 = __ldg(A.tf_table + i), e1 = __ldg(A.tf_table + i + 1);
    return make_float4(e0.x + w * (e1.x - e0.x), e0.y + w * (e1.y - e0.y), e0.z + w * (e1.z - e0.z),
                       e0.w + w * (e1.w - e0.w));
}

__device__ inline float4 classify_hw(const LaunchArgs &A, float v) {
    // Normalised coordinate u; entry i is centred at (i + 0.5) / N as the texel is.
    return tex1D<float4>(A.tf_tex, (v - A.tf.vmin) * (A.tf.scale / float(A.tf.n)));
}

template <bool HW, typename T>
__device__ inline float sample_value(const LaunchArgs &A, float3 p) {
    if constexpr (IsPool<T>::value) {
        if constexpr (HW) return sample_hw(A, p, T{});
        else return sample_sw(A, p, T{});
    } else if constexpr (HW) {
        return sample_hw(A, p);
    } else {
        return sample_sw<T>(A, p);
    }
}

// A value at or below the TF's empty floor is transparent whatever the filter (tf_floor): its
// lookup, a texture fetch for hw, is skipped.
template <bool HW, typename T>
__device__ inline float4 sample_classify(const LaunchArgs &A, float3 p) {
    const float v = sample_value<HW, T>(A, p);
    if (v <= A.tf.floor) return make_float4(0.0f, 0.0f, 0.0f, 0.0f);
    if constexpr (HW) return classify_hw(A, v);
    else return classify_sw(A, v);
}

// Composite one sample; true when early ray termination ends the ray.
template <bool COUNT>
__device__ inline bool composite(Acc &acc, float4 c, const FrameDesc &f) {
    if (COUNT) acc.samples++;
    if (c.w > 0.0f) {
        if (COUNT) acc.nonempty++;
        // alpha = 1 - (1 - a)^step, which is a itself at step 1 (no pow in the common case)
        float alpha = f.step == 1.0f ? c.w : 1.0f - powf(1.0f - c.w, f.step);
        float wgt = (1.0f - acc.a) * alpha;
        acc.r += c.x * wgt;
        acc.g += c.y * wgt;
        acc.b += c.z * wgt;
        acc.a += wgt;
        if (acc.a >= f.ert) {
            acc.done = true;
            return true;
        }
    }
    return false;
}

// Composite the lattice samples with ta - eps <= t_k < tb + eps (and t_k < t_exit).
// Two samples are fetched before either is composited: a sparse frame's few samples each wait
// out the texture latency, and two in flight overlap their waits. The second is composited only if
// it lies in the interval and the first did not end the ray, so the image is the same.
template <bool HW, bool COUNT, typename T>
__device__ inline void march_interval(Acc &acc, const Ray &r, float ta, float tb, const LaunchArgs &A) {
    if (acc.done) return;
    const FrameDesc &f = A.f;
    int k = int(ceilf((ta - f.eps - r.t0) / f.dt - 0.5f));
    k = max(k, acc.k);
    float tend = fminf(r.t1, tb + f.eps);
    for (;; k += 2) {
        float t0 = lattice_t(r, f.dt, k);
        if (t0 >= tend) break;
        float t1 = lattice_t(r, f.dt, k + 1);
        float4 c0 = sample_classify<HW, T>(A, point_at(r, t0));
        float4 c1 = sample_classify<HW, T>(A, point_at(r, t1));
        if (composite<COUNT>(acc, c0, f) || t1 >= tend) {
            k += 1;
            break;
        }
        if (composite<COUNT>(acc, c1, f)) {
            k += 2;
            break;
        }
    }
    acc.k = k;
}

// Max TF alpha over the entries a value in [lo, hi] can interpolate (native/src/range_tree.h).
__device__ inline float range_max(const TfDesc &tf, const float *tree, int P, float lo, float hi) {
    int a, b;
    tf_entry_span(lo, hi, tf.vmin, tf.scale, tf.n, a, b);
    return range_tree_max(tree, P, a, b);
}

template <int M>
__device__ inline bool cell_full(const LaunchArgs &A, const float *tree, int cell) {
    float2 mm = __ldg(A.minmax + cell);
    return range_max(A.tf, tree, A.grid.tree_p, mm.x, mm.y) > 0.0f;
}

// The ray's t at the next wall of cell c on one axis, walking with sign s (cells of size e).
__device__ inline float next_wall(int c, int s, float e, float o, float rinv) {
    return (float(s > 0 ? c + 1 : c) * e - o) * rinv;
}

// One Amanatides–Woo walk over cells of size e, confined to the n cells from b on per axis:
// the 16^3 cells (b = 0, n = the grid's) and one cell's 4^3 sub-cells (b = 4 * cell, n = 4)
// take the same one. Scalars per axis, not arrays, so the state stays in registers. A step
// costs a multiply by the ray's reciprocal direction (no division) and an add to the flat
// index: the DDA is most of a sparse frame's time. Its walls are off the exact ones by a few
// ulps of t, far inside eps, which march_interval widens every interval by.
struct Dda {
    int ix, iy, iz;        // the cell, relative to b
    int kx, ky, kz;        // step per axis: -1, 0 or 1
    int bx, by, bz, nx, ny, nz;
    float tnx, tny, tnz;   // t of the next wall per axis
    int flat, dy, dz;      // (iz * sy + iy) * sx + ix (s: the row lengths) and its steps in y and z
};

// The flat index counts rows of s cells (s = n for a grid, 4 for a 4^3 mask's bits).
__device__ inline Dda dda_begin(const Ray &r, float ta, Vec3 e, int3 b, int3 n, int3 s) {
    Dda w;
    w.bx = b.x; w.by = b.y; w.bz = b.z;
    w.nx = n.x; w.ny = n.y; w.nz = n.z;
    w.ix = min(max(int(floorf((r.o.x + r.d.x * ta) / e.x)) - b.x, 0), n.x - 1);
    w.iy = min(max(int(floorf((r.o.y + r.d.y * ta) / e.y)) - b.y, 0), n.y - 1);
    w.iz = min(max(int(floorf((r.o.z + r.d.z * ta) / e.z)) - b.z, 0), n.z - 1);
    w.kx = r.inv.x > 0.0f ? 1 : (r.inv.x < 0.0f ? -1 : 0);
    w.ky = r.inv.y > 0.0f ? 1 : (r.inv.y < 0.0f ? -1 : 0);
    w.kz = r.inv.z > 0.0f ? 1 : (r.inv.z < 0.0f ? -1 : 0);
    w.tnx = w.kx ? next_wall(b.x + w.ix, w.kx, e.x, r.o.x, r.inv.x) : 3.0e38f;
    w.tny = w.ky ? next_wall(b.y + w.iy, w.ky, e.y, r.o.y, r.inv.y) : 3.0e38f;
    w.tnz = w.kz ? next_wall(b.z + w.iz, w.kz, e.z, r.o.z, r.inv.z) : 3.0e38f;
    // A cell count past 2^31 would need a volume of 2^43 voxels.
    w.flat = (w.iz * s.y + w.iy) * s.x + w.ix;
    w.dy = w.ky * s.x;
    w.dz = w.kz * s.x * s.y;
    return w;
}

__device__ inline Dda dda_begin(const Ray &r, float ta, Vec3 e, int3 b, int3 n) { return dda_begin(r, ta, e, b, n, n); }

// The t where the ray leaves the walk's cell, and across which axis.
__device__ inline float dda_exit(const Dda &w, int &ax) {
    ax = 0;
    float t = w.tnx;
    if (w.tny < t) { t = w.tny; ax = 1; }
    if (w.tnz < t) { t = w.tnz; ax = 2; }
    return t;
}

// Crosses the wall on ax; false once the ray has left the n cells.
__device__ inline bool dda_advance(Dda &w, int ax, const Ray &r, Vec3 e) {
    // One path for the three axes (selects, no divergent branch): the same walls and
    // cells as stepping each axis in its own branch.
    const bool mx = ax == 0, my = ax == 1;
    w.ix += mx ? w.kx : 0;
    w.iy += my ? w.ky : 0;
    w.iz += (mx || my) ? 0 : w.kz;
    if (unsigned(w.ix) >= unsigned(w.nx) || unsigned(w.iy) >= unsigned(w.ny) || unsigned(w.iz) >= unsigned(w.nz))
        return false;
    w.flat += mx ? w.kx : (my ? w.dy : w.dz);
    const int c = mx ? w.bx + w.ix : (my ? w.by + w.iy : w.bz + w.iz), s = mx ? w.kx : (my ? w.ky : w.kz);
    const float ee = mx ? e.x : (my ? e.y : e.z), o = mx ? r.o.x : (my ? r.o.y : r.o.z);
    const float tn = next_wall(c, s, ee, o, mx ? r.inv.x : (my ? r.inv.y : r.inv.z));
    w.tnx = mx ? tn : w.tnx;
    w.tny = my ? tn : w.tny;
    w.tnz = (mx || my) ? w.tnz : tn;
    return true;
}

// The walk's cell on one axis at t, within k cells of c (n cells on the axis): the point's,
// then set by the walls' own t (the cell whose wall behind is at or before t and whose wall
// ahead is after it), so the walk after a jump stands where the cell-by-cell walk would.
__device__ inline int cell_at(int c, int s, int k, int n, float e, float o, float d, float rinv, float t) {
    if (!s) return c;
    int j = min(max(int(floorf((o + d * t) / e)), max(c - k, 0)), min(c + k, n - 1));
    if (next_wall(j, s, e, o, rinv) <= t) j += s;
    else if (next_wall(j - s, s, e, o, rinv) > t) j -= s;
    return j;
}

// Out of the cube of cells [c - k, c + k] around the walk's cell (all empty) in one step: the
// t where the ray leaves it, and the walk moved to the cell past that wall with the walls' t
// after it. The cube's far walls are the walls a cell-by-cell walk would cross there (the same
// float expressions), so the walk goes on as if it had stepped through every cell. False once
// the ray has left the n cells. Only for a walk over the whole grid (b = 0).
__device__ inline bool dda_jump(Dda &w, int k, const Ray &r, Vec3 e, float &t) {
    const float tx = w.kx ? next_wall(w.ix + w.kx * k, w.kx, e.x, r.o.x, r.inv.x) : 3.0e38f;
    const float ty = w.ky ? next_wall(w.iy + w.ky * k, w.ky, e.y, r.o.y, r.inv.y) : 3.0e38f;
    const float tz = w.kz ? next_wall(w.iz + w.kz * k, w.kz, e.z, r.o.z, r.inv.z) : 3.0e38f;
    const float te = fminf(fminf(tx, ty), tz);
    t = te;
    int ix = cell_at(w.ix, w.kx, k, w.nx, e.x, r.o.x, r.d.x, r.inv.x, te);
    int iy = cell_at(w.iy, w.ky, k, w.ny, e.y, r.o.y, r.d.y, r.inv.y, te);
    int iz = cell_at(w.iz, w.kz, k, w.nz, e.z, r.o.z, r.d.z, r.inv.z, te);
    // the exit axis as dda_exit picks it (ties to the lower axis)
    if (tz < fminf(tx, ty)) iz = w.iz + w.kz * (k + 1);
    else if (ty < tx) iy = w.iy + w.ky * (k + 1);
    else ix = w.ix + w.kx * (k + 1);
    if (unsigned(ix) >= unsigned(w.nx) || unsigned(iy) >= unsigned(w.ny) || unsigned(iz) >= unsigned(w.nz))
        return false;
    w.flat += ((iz - w.iz) * w.ny + (iy - w.iy)) * w.nx + (ix - w.ix);
    w.ix = ix; w.iy = iy; w.iz = iz;
    w.tnx = w.kx ? next_wall(ix, w.kx, e.x, r.o.x, r.inv.x) : 3.0e38f;
    w.tny = w.ky ? next_wall(iy, w.ky, e.y, r.o.y, r.inv.y) : 3.0e38f;
    w.tnz = w.kz ? next_wall(iz, w.kz, e.z, r.o.z, r.inv.z) : 3.0e38f;
    return true;
}

// The DDA over the n (at most 4 per axis) cells of size e from b on in [ta, tb), marching those
// whose bit is set in m (bit z * 16 + y * 4 + x, relative to b): a cell's 4^3 sub-cells. Walls
// are the lattice's global walls, so the last one meets the enclosing cell's within a few ulps,
// inside eps.
template <bool HW, bool COUNT, typename T>
__device__ inline void march_runs(Acc &acc, const Ray &r, float ta, float tb, int3 b, int3 n, Vec3 e,
                                  unsigned long long m, const LaunchArgs &A) {
    Dda w = dda_begin(r, ta, e, b, n, make_int3(4, 4, 4));
    float t = ta;
    // A run of occupied cells is marched as one interval: the same samples as one interval
    // per cell (each starts at the cursor the last left), for one call.
    float run = -1.0f;
    while (t < tb) {
        int ax;
        const float te = fminf(dda_exit(w, ax), tb);
        if (COUNT) acc.steps++;
        if (m >> w.flat & 1ull) {
            if (run < 0.0f) run = t;
        } else if (run >= 0.0f) {
            march_interval<HW, COUNT, T>(acc, r, run, t, A);
            run = -1.0f;
            if (acc.done) return;
        }
        t = te;
        if (!dda_advance(w, ax, r, e)) break;
    }
    if (run >= 0.0f) march_interval<HW, COUNT, T>(acc, r, run, t, A);
}

// The occupied ones (bits of m) of cell (cx, cy, cz)'s 4^3 sub-cells in [ta, tb).
template <bool HW, bool COUNT, typename T>
__device__ inline void march_sub_cells(Acc &acc, const Ray &r, float ta, float tb, int cx, int cy, int cz,
                                       unsigned long long m, const LaunchArgs &A) {
    march_runs<HW, COUNT, T>(acc, r, ta, tb, make_int3(4 * cx, 4 * cy, 4 * cz), make_int3(4, 4, 4), A.grid.sub_cell,
                             m, A);
}

// Cell (cx, cy, cz) marched whole in [ta, tb), clipped to the tight box of its non-empty voxel
// cells (box, contract.h's CELLBOX): a non-empty sample lies in a non-empty voxel cell, so the
// samples outside the box are empty ones, and the clip costs one box test where the sub-cell
// walk costs a DDA.
template <bool HW, bool COUNT, typename T>
__device__ inline void march_cell_box(Acc &acc, const Ray &r, float ta, float tb, int cx, int cy, int cz,
                                      unsigned box, const LaunchArgs &A) {
    constexpr unsigned m = (1u << kCellBoxBits) - 1u;
    // The voxel size, exactly (a sub-cell is 4 voxels): walls on the sub-cell lattice are the
    // same floats as the sub-cell walk's.
    const Vec3 e = A.grid.sub_cell;
    const float sx = e.x * (1.0f / kSubCell), sy = e.y * (1.0f / kSubCell), sz = e.z * (1.0f / kSubCell);
    const float lo[3] = {float(kCell * cx + int(box & m)) * sx, float(kCell * cy + int(box >> kCellBoxBits & m)) * sy,
                         float(kCell * cz + int(box >> 2 * kCellBoxBits & m)) * sz};
    const float hi[3] = {float(kCell * cx + int(box >> 3 * kCellBoxBits & m)) * sx,
                         float(kCell * cy + int(box >> 4 * kCellBoxBits & m)) * sy,
                         float(kCell * cz + int(box >> 5 * kCellBoxBits)) * sz};
    const float2 h = box_hit(r, lo, hi);
    const float a = fmaxf(ta, h.x), b = fminf(tb, h.y);
    if (a <= b + A.f.eps) march_interval<HW, COUNT, T>(acc, r, a, b, A);
}

// The occupied ones (bits of mb) of block (bx, by, bz)'s (up to) 4^3 cells in [ta, tb): their
// sub-cells, or with f.sub off the cells whole, each clipped to its box. The same cells and
// intervals as march_cells.
template <bool HW, bool COUNT, typename T>
__device__ inline void march_block(Acc &acc, const Ray &r, float ta, float tb, int bx, int by, int bz,
                                   unsigned long long mb, const LaunchArgs &A) {
    const GridDesc &g = A.grid;
    const int3 b = make_int3(4 * bx, 4 * by, 4 * bz);
    const int3 n = make_int3(min(4, g.gx - b.x), min(4, g.gy - b.y), min(4, g.gz - b.z));
    Dda w = dda_begin(r, ta, g.cell, b, n, make_int3(4, 4, 4));
    float t = ta;
    while (t < tb && !acc.done) {
        int ax;
        const float te = fminf(dda_exit(w, ax), tb);
        if (COUNT) acc.steps++;
        if (mb >> w.flat & 1ull) {
            const int cx = b.x + w.ix, cy = b.y + w.iy, cz = b.z + w.iz;
            const size_t c = (size_t(cz) * g.gy + cy) * g.gx + cx;
            if (A.f.sub) march_sub_cells<HW, COUNT, T>(acc, r, t, te, cx, cy, cz, __ldg(A.submask + c), A);
            else march_cell_box<HW, COUNT, T>(acc, r, t, te, cx, cy, cz, __ldg(A.cellbox + c), A);
        }
        t = te;
        if (!dda_advance(w, ax, r, g.cell)) break;
    }
}

// hybrid-pc's DDA over the blocks of 4^3 cells in [ta, tb): an empty block is one step, the
// cells of an occupied one are walked by march_block.
template <bool HW, bool COUNT, typename T>
__device__ inline void march_blocks(Acc &acc, const Ray &r, float ta, float tb, const LaunchArgs &A) {
    if (ta >= tb || acc.done) return;
    const GridDesc &g = A.grid;
    Dda w = dda_begin(r, ta, g.block, make_int3(0, 0, 0), make_int3(g.bx, g.by, g.bz));
    float t = ta;
    while (t < tb && !acc.done) {
        int ax;
        const float te = fminf(dda_exit(w, ax), tb);
        if (COUNT) acc.steps++;
        const unsigned long long mb = __ldg(A.blockmask + w.flat);
        if (mb != 0ull) march_block<HW, COUNT, T>(acc, r, t, te, w.ix, w.iy, w.iz, mb, A);
        t = te;
        if (!dda_advance(w, ax, r, g.block)) break;
    }
}

// The DDA over the 16^3 cells in [ta, tb); marches only the non-empty ones.
template <int M, bool HW, bool COUNT, typename T>
__device__ inline void march_cells(Acc &acc, const Ray &r, float ta, float tb, const LaunchArgs &A,
                                   const float *tree) {
    if (ta >= tb || acc.done) return;
    const GridDesc &g = A.grid;
    Dda w = dda_begin(r, ta, g.cell, make_int3(0, 0, 0), make_int3(g.gx, g.gy, g.gz));
    float t = ta;
    while (t < tb && !acc.done) {
        int ax;
        const float te = fminf(dda_exit(w, ax), tb);
        if (COUNT) acc.steps++;
        int jump = 0;
        if constexpr (M == kHybridPcSkip) {
            // The distance to the nearest occupied cell is 0 exactly where this one is occupied:
            // one byte per step decides both, and the mask is read only to walk the sub-cells.
            const int d = __ldg(A.skip + w.flat);
            if (d == 0) {
                if (A.f.sub) march_sub_cells<HW, COUNT, T>(acc, r, t, te, w.ix, w.iy, w.iz, __ldg(A.submask + w.flat), A);
                else march_cell_box<HW, COUNT, T>(acc, r, t, te, w.ix, w.iy, w.iz, __ldg(A.cellbox + w.flat), A);
            }
            jump = d - 1;
        } else if constexpr (M == HYBRID_PC) {
            if (A.f.sub) {
                const unsigned long long m = __ldg(A.submask + w.flat);
                if (m != 0ull) march_sub_cells<HW, COUNT, T>(acc, r, t, te, w.ix, w.iy, w.iz, m, A);
            } else {
                const unsigned box = __ldg(A.cellbox + w.flat);
                if (box != 0u) march_cell_box<HW, COUNT, T>(acc, r, t, te, w.ix, w.iy, w.iz, box, A);
            }
        } else if (cell_full<M>(A, tree, w.flat)) {
            march_interval<HW, COUNT, T>(acc, r, t, te, A);
        }
        if constexpr (M == kHybridPcSkip) {
            if (jump > 0) {
                float tj;
                const bool in = dda_jump(w, jump, r, g.cell, tj);
                t = fmaxf(t, fminf(tj, tb));
                if (!in) break;
                continue;
            }
        }
        t = te;
        if (!dda_advance(w, ax, r, g.cell)) break;
    }
}

// The hw instances keep six blocks of 128 threads on an SM (at most 80 registers): the pool's
// jumping hybrid-pc instance took 83 once the launch covered only the lit pixels, five blocks.
template <int M, bool HW, bool COUNT, typename T>
__global__ void __launch_bounds__(kBlockX * kBlockY, HW ? 6 : 1) march_kernel(LaunchArgs A) {
    extern __shared__ float s_tree[];
    const float *tree = A.tree;
    if constexpr (M == GRID || M == HYBRID_MM) {
        // The range tree is read once per cell: keep it on chip.
        int n = 2 * A.grid.tree_p - 1;
        int tid = threadIdx.y * blockDim.x + threadIdx.x;
        for (int i = tid; i < n; i += blockDim.x * blockDim.y) s_tree[i] = A.tree[i];
        __syncthreads();
        tree = s_tree;
    }
    // The launch covers the lit pixels only; Engine::render clears the others where needed.
    int ix = A.lit.x0 + int(blockIdx.x * blockDim.x + threadIdx.x);
    int iy = A.lit.y0 + int(blockIdx.y * blockDim.y + threadIdx.y);
    if (ix >= A.lit.x1 || iy >= A.lit.y1) return;
    Ray r = make_ray(A.f, A.vol, ix + A.f.x0, iy + A.f.y0);
    Acc acc = {0.0f, 0.0f, 0.0f, 0.0f, 0, 0, 0, 0, false};
    if (r.t0 < r.t1) {
        if constexpr (M == NAIVE) {
            march_interval<HW, COUNT, T>(acc, r, r.t0, r.t1, A);
        } else if constexpr (M == GRID) {
            march_cells<M, HW, COUNT, T>(acc, r, r.t0, r.t1, A, tree);
        } else if constexpr (M == KD_DEEP) {
            int stack[kStack];
            int sp = 0;
            if (A.n_nodes > 0) stack[sp++] = 0;  // an all-transparent TF leaves no tree
            const float sp3[3] = {1.0f / A.vol.inv_spacing.x, 1.0f / A.vol.inv_spacing.y,
                                  1.0f / A.vol.inv_spacing.z};
            while (sp > 0 && !acc.done) {
                int n = stack[--sp];
                const int *nd = A.nodes + 8 * n;
                float lo[3], hi[3];
#pragma unroll
                for (int ax = 0; ax < 3; ++ax) {
                    lo[ax] = float(__ldg(nd + ax)) * sp3[ax];
                    hi[ax] = float(__ldg(nd + 3 + ax)) * sp3[ax];
                }
                float2 h = box_hit(r, lo, hi);
                if (COUNT) acc.steps++;
                if (h.x > h.y + A.f.eps) continue;
                int axis = __ldg(nd + 7);
                if (axis < 0) {
                    march_interval<HW, COUNT, T>(acc, r, h.x, h.y, A);
                } else if (sp + 2 <= kStack) {
                    int nearc = __ldg(nd + 6), farc = nearc + 1;
                    if (comp(r.d, axis) < 0.0f) {
                        farc = nearc;
                        nearc = nearc + 1;
                    }
                    stack[sp++] = farc;
                    stack[sp++] = nearc;
                }
            }
        } else {
            // kd-shallow, hybrid-mm, hybrid-pc: the leaves, sorted front to back for this frame.
            for (int i = 0; i < A.n_leaves && !acc.done; ++i) {
                const float *bx = A.leaves + 6 * i;
                float lo[3] = {__ldg(bx), __ldg(bx + 1), __ldg(bx + 2)};
                float hi[3] = {__ldg(bx + 3), __ldg(bx + 4), __ldg(bx + 5)};
                float2 h = box_hit(r, lo, hi);
                if (COUNT) acc.steps++;
                if (h.x > h.y + A.f.eps) continue;
                if constexpr (M == KD_SHALLOW) {
                    march_interval<HW, COUNT, T>(acc, r, h.x, h.y, A);
                } else if constexpr (M == kHybridPcBlocks) {
                    march_blocks<HW, COUNT, T>(acc, r, h.x, h.y, A);
                } else {
                    march_cells<M, HW, COUNT, T>(acc, r, h.x, h.y, A, tree);
                }
            }
        }
    }
    size_t o = size_t(iy) * A.f.width + ix;
    A.image[o] = make_float4(acc.r, acc.g, acc.b, acc.a);
    if (COUNT) {
        A.samples[o] = acc.samples;
        A.steps[o] = acc.steps;
        A.nonempty[o] = acc.nonempty;
    }
}

}  // namespace hyvol
