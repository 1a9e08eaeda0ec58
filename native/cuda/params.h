// Plain data shared by the host (engine.cu, bindings.cpp) and the kernels (march.cuh).
// Layout mirrors the Warp kernel's Frame/Tf/Grid structs in hyvol/rendering/warp_kernels.py.
#pragma once
#include <cstdint>

#include "../src/contract.h"
#include "../src/hostdev.h"

namespace hyvol {

// F16: a float volume whose every value is a half goes up as halves (the card's copy only;
// the host keeps its floats), half the bytes for the same values.
enum VoxelType : int { U8 = 0, U16 = 1, I16 = 2, F32 = 3, F16 = 4 };

struct Vec3 {
    float x, y, z;
};
static_assert(sizeof(Vec3) == 12, "Vec3 is three packed floats");

// Camera and lattice of one frame (Camera.plane in hyvol/camera.py).
struct FrameDesc {
    Vec3 eye, u, v, w;      // 48 B: eye, right, up, forward (unit)
    float sx, sy, ox, oy;   // 16 B: pixel centre -> image plane coordinates
    int ortho;              // 1 orthographic, 0 perspective
    int x0, y0;             // pixel window origin in the full image
    int width, height;      // pixel window size (the output)
    float dt, step, ert, eps;
    int sub;                // hybrid-pc: walk the 4^3 sub-cells of an occupied cell
    int blocks;             // hybrid-pc: walk the blocks of 4^3 cells first, entering occupied ones
    int skip;               // hybrid-pc: leave the cube of empty cells around an empty cell in one step
};

// The pixels a frame marches, window-relative and half open: outside them no ray meets the
// volume box, or for the leaf methods the leaves' common box (hyvol.rendering.frame.lit_pixels),
// so they are cleared, not launched.
struct PixelRect {
    int x0, y0, x1, y1;
};

struct VolumeDesc {
    Vec3 extent;            // volume box [0, extent]
    Vec3 inv_spacing;
    int nx, ny, nz;
    int type;               // VoxelType
    float hw_scale;         // hardware filter: normalised texel value -> voxel value
};

// A brick pool's lookup (native/src/pool.h): top[(bz >> shift, by >> shift, bx >> shift)] is a
// region's block in sub or -1; the kernels get the sw table (slots of the payload) or the
// atlas's (packed slot positions, native/src/pool_atlas.h) for the filter they run.
struct PoolDesc {
    int shift;              // log2 of bricks per region edge
    int rx, ry;             // top grid regions along x and y
    float bg;               // the background as float(voxel) reads it
    int slot;               // atlas: texels per slot edge, 8 t + 1 for tiles of t^3 bricks (native/src/pool_atlas.h)
    int tile_mask;          // atlas: 8 t - 1, a voxel's place in its tile
};

struct TfDesc {
    int n;
    float vmin, scale;      // scale = N / (vmax - vmin)
    float floor;            // samples whose value is at most this are transparent (range_tree.h, tf_floor)
};

struct GridDesc {
    int gx, gy, gz;         // cells per axis
    Vec3 cell;              // cell size in volume space
    Vec3 sub_cell;          // sub-cell size in volume space
    int bx, by, bz;         // blocks of 4^3 cells per axis
    Vec3 block;             // block size in volume space
    int tree_p;             // range tree: P leaves (2P - 1 floats)
};

}  // namespace hyvol
