// What every part of hyvol agrees on, written once: the method and buffer ids, which buffers
// each method reads, and the sizes the index and the kernels share. The core and the CUDA
// engine include this header; Python and the Warp kernels read it through _core.contract()
// (hyvol/contract.py), and tests/test_contract.py checks that every copy agrees.
#pragma once

namespace hyvol {

enum Method : int { NAIVE = 0, GRID = 1, KD_SHALLOW = 2, KD_DEEP = 3, HYBRID_MM = 4, HYBRID_PC = 5, N_METHODS = 6 };
inline constexpr const char *kMethodNames[N_METHODS] = {"naive", "grid", "kd-shallow", "kd-deep", "hybrid-mm",
                                                         "hybrid-pc"};

// Index structures, uploaded one by one, so a TF change uploads only what changed.
// SUBMASK: per 16^3 cell, 64 bits, one per 4^3 sub-cell that holds a non-empty voxel cell
// (bit sz * 16 + sy * 4 + sx); a cell is occupied where its mask is not 0.
// BLOCKMASK: per block of 4^3 cells, 64 bits, one per occupied cell (bit cz * 16 + cy * 4 + cx,
// cells relative to the block), derived from SUBMASK.
// SKIP: per 16^3 cell, uint8, the Chebyshev distance to the nearest occupied cell, 0 where it is
// occupied (cell_skip.h).
// CELLBOX: per 16^3 cell, uint32, the tight box of its non-empty voxel cells relative to the
// cell (lo x, y, z, hi x, y, z, kCellBoxBits each from bit 0), 0 where it is empty: the box
// hybrid-pc clips a whole cell's interval to.
enum Buffer : int {
    LEAVES = 0, NODES = 1, SUBMASK = 2, MINMAX = 3, TREE = 4, BLOCKMASK = 5, SKIP = 6, CELLBOX = 7, N_BUFFERS = 8
};
inline constexpr const char *kBufferNames[N_BUFFERS] = {"leaves", "nodes", "cell_submask", "cell_minmax",
                                                         "range_tree", "cell_blockmask", "cell_skip", "cell_box"};
constexpr unsigned buffer_bit(Buffer b) { return 1u << unsigned(b); }
// The buffers each method reads, as bits of Buffer.
inline constexpr unsigned kNeeds[N_METHODS] = {
    0u,                                                            // naive
    buffer_bit(MINMAX) | buffer_bit(TREE),                         // grid
    buffer_bit(LEAVES),                                            // kd-shallow
    buffer_bit(NODES),                                             // kd-deep
    buffer_bit(LEAVES) | buffer_bit(MINMAX) | buffer_bit(TREE),    // hybrid-mm
    buffer_bit(LEAVES) | buffer_bit(SUBMASK) | buffer_bit(BLOCKMASK) | buffer_bit(SKIP) | buffer_bit(CELLBOX),  // hybrid-pc
};

constexpr int kCell = 16;                    // voxels per grid cell side
constexpr int kSubCell = 4;                  // voxels per sub-cell side (4^3 sub-cells per cell)
constexpr int kCellBlock = 4;                // cells per block side (4^3 cells per block)
constexpr int kCellBoxBits = 5;              // bits per bound of a cell's tight box (0..kCell)
constexpr int kBrick = 32;                   // voxel cells per SVT brick side
constexpr int kPoolBrick = 8;                // voxels per pool brick side
constexpr int kPoolSub = 4;                  // voxels per kept sub-brick side (8 per pool brick)
constexpr int kAtlasSlot = kPoolBrick + 1;   // atlas slot side: a pool brick and its +x/+y/+z apron
constexpr int kAtlasMaxTile = 2;             // an atlas slot holds a tile of 1^3 or 2^3 bricks (pool_atlas.h)
// Entries of a ray's k-d tree stack. The builder stops a tree at this height, so a traversal
// never needs more (a node at depth d leaves at most d - 1 far children pending, then pushes 2).
constexpr int kStack = 64;

}  // namespace hyvol
