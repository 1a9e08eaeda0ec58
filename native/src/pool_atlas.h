// A pool's bricks laid out for a 3-D texture with the hardware trilinear filter. The atlas cuts
// the volume into tiles of t^3 bricks (t = 1 or 2) and gives a tile a slot of (8t + 1)^3 texels:
// its voxels plus a one-voxel apron on the +x, +y and +z faces (the next tiles' first voxels, or
// the edge voxels at the box's far faces), so the 2^3 texels of any sample whose lower corner
// lies in the tile are in its slot. Larger tiles pay the apron over more voxels ((17/16)^3
// against (9/8)^3) and store the background bricks inside a tile that holds a stored one;
// build_atlas with tile 0 takes the size whose atlas is smaller.
//
// A sample's lower corner can lie in a background tile while its upper corners reach stored
// voxels; such a "halo" tile (a -x/-y/-z neighbour of a stored one) gets a slot only where its
// apron holds a voxel other than the background. Every other tile reads slot (0, 0, 0), all
// background. The table maps each brick to its tile's slot, packed sx | sy << 11 | sz << 22
// (slots, not texels), so a lookup needs no division.
#pragma once
#include "pool.h"

namespace hyvol {

constexpr int kAtlasMaxTexels = 16384;  // cudaDevAttrMaxTexture3D{Width,Height,Depth} on sm_60 and later

struct PoolAtlas {
    BrickTable table;               // the pool's layout; sub holds packed slot positions, top -1 = slot 0
    int tile = 1;                   // bricks per tile edge
    int slots[3] = {1, 1, 1};       // slots per axis (x, y, z)
    size_t stored = 0, halo = 0;    // slots beyond slot 0, by kind
    BrickPool::Payload voxels;      // (side * slots[2], side * slots[1], side * slots[0]), x fastest

    static uint32_t pack(int sx, int sy, int sz) { return uint32_t(sx) | uint32_t(sy) << 11 | uint32_t(sz) << 22; }
    int side() const { return kPoolBrick * tile + 1; }
    int dim(int a) const { return side() * slots[a]; }
};

// tile: 1 or 2 bricks per tile edge, or 0 for the one whose atlas holds fewer texels. Throws
// std::invalid_argument where the slots do not fit one 3-D texture.
PoolAtlas build_atlas(const BrickPool &pool, int tile = 0);

}  // namespace hyvol
