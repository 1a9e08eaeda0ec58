// A pool's lookup laid out for a software trilinear sample that never branches on where its
// corners lie: one record per brick a footprint's lower corner can lie in (the stored bricks
// and their halo, BrickTable::with_halo), holding the kept-sub-brick mask and first sub-brick of
// that brick and of its +x, +y, +z neighbours. A sample reads one table entry and one record,
// then each of its eight corners picks its brick's mask and base from the record by which
// axes the footprint crosses a brick face on.
//
// Neighbour d (bit 0: +x, bit 1: +y, bit 2: +z) of a record is mask byte d of `mask` and base
// 8 r + d; a background neighbour has mask 0. The voxels stay the pool's payload.
// The CUDA sampler that reads them is the kernel variant bench/variants/swrec.patch, not yet
// timed on a card.
#pragma once
#include "pool.h"

namespace hyvol {

struct PoolRecords {
    BrickTable table;            // sub: record index, -1 where the brick and its +neighbours are background
    size_t stored = 0, halo = 0;
    std::vector<uint64_t> mask;  // per record: 8 masks, byte d for neighbour d
    std::vector<int32_t> base;   // per record: 8 first sub-bricks, base[8 r + d]
};

PoolRecords build_records(const BrickPool &pool);

}  // namespace hyvol
