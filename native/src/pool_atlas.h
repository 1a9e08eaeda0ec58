// A pool's bricks laid out for a 3-D texture with the hardware trilinear filter: each brick a
// 9^3 slot, its 8^3 voxels plus a one-voxel apron on the +x, +y and +z faces (the next
// bricks' first voxels, or the edge voxels at the box's far faces), so the 2^3 texels of any
// sample whose lower corner lies in the brick are in its slot.
//
// A sample's lower corner can lie in a background brick while its upper corners reach a stored
// one; such "halo" bricks (the stored bricks' -x, -y, -z neighbours) get a slot of their own.
// Every other brick reads slot (0, 0, 0), all background. The table maps a brick to its slot's
// packed position sx | sy << 11 | sz << 22 (slots, not texels), so a lookup needs no division.
#pragma once
#include "pool.h"

namespace hyvol {

constexpr int kAtlasMaxTexels = 16384;  // cudaDevAttrMaxTexture3D{Width,Height,Depth} on sm_60 and later

struct PoolAtlas {
    BrickTable table;               // the pool's layout; sub holds packed slot positions, top -1 = slot 0
    int slots[3] = {1, 1, 1};       // slots per axis (x, y, z)
    size_t stored = 0, halo = 0;    // slots beyond slot 0, by kind
    BrickPool::Payload voxels;      // (9 slots[2], 9 slots[1], 9 slots[0]), x fastest

    static uint32_t pack(int sx, int sy, int sz) { return uint32_t(sx) | uint32_t(sy) << 11 | uint32_t(sz) << 22; }
    int dim(int a) const { return kAtlasSlot * slots[a]; }
};

// Throws std::invalid_argument where the slots do not fit one 3-D texture.
PoolAtlas build_atlas(const BrickPool &pool, int group = 1);

}  // namespace hyvol
