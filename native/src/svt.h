// Partial summed-volume tables: per 32^3 brick of voxel cells, the count of non-empty cells
// (exact trilinear classification) as a 16-bit SVT, built in one fused pass that reads each
// brick's voxels with a one-voxel apron. Empty and full bricks keep no table. Count and
// tight-box queries over any box touch only the bricks the box overlaps.
//
// The bricks are kept as records. From a dense volume every brick is one. From a brick pool
// whose background is empty under the TF, only the bricks whose apron meets a stored pool
// brick are: every other brick reads background alone, so it is empty. A box far larger than
// its voxels (two voxels 10^5 apart on every axis span 3125^3 bricks) then costs its records,
// not its bricks, and a query over a box wider than the records visits the records.
#pragma once
#include "box.h"
#include "contract.h"
#include "classify.h"
#include "progress.h"
#include "volume_view.h"
#include <memory>
#include <vector>

namespace hyvol {

class BrickPool;

enum BrickState : uint8_t { kEmpty = 0, kFull = 1, kMixed = 2 };

struct BuildTimes {
    double classify_ms = 0, svt_ms = 0, wall_ms = 0;
};

class BrickSet {
public:
    // key_ranges: per brick the min and max key over its apron from an earlier BrickSet of the
    // same volume (skips bricks that are empty under this TF without reading them), or empty.
    // progress: one unit per brick; a stop throws Cancelled (nothing kept).
    BrickSet(const VolumeView &vol, VoxelType type, const Classifier &c, std::vector<int32_t> key_ranges = {},
             Progress *progress = nullptr);
    // The same set from the volume's brick pool: the apron windows are gathered from the pool.
    BrickSet(const BrickPool &pool, const Classifier &c, std::vector<int32_t> key_ranges = {},
             Progress *progress = nullptr);
    ~BrickSet();
    BrickSet(const BrickSet &) = delete;
    BrickSet &operator=(const BrickSet &) = delete;

    const int *dims() const { return n_; }
    int64_t total() const { return total_; }
    Box bounds() const;                 // tight box of every non-empty cell (empty box if none)
    int64_t count(const Box &q) const;  // non-empty cells in q
    Box tight(const Box &q) const;      // tight box of the non-empty cells in q
    size_t table_bytes() const;
    int mixed_bricks() const;
    int full_bricks() const;
    int64_t bricks() const { return nb_; }               // bricks of the box
    int records() const { return int(state_.size()); }   // bricks kept (see above)
    // Linear ids (bx + bd_x (by + bd_y bz)) of the records, ascending.
    std::vector<int64_t> record_ids() const;
    // Per record, the min and max key over its apron.
    const std::vector<int32_t> &key_ranges() const { return key_ranges_; }
    BuildTimes times;

    // Writes the voxel-cell occupancy of the whole volume (nz*ny*nx bytes), for tests and oracles.
    static BuildTimes mask(const VolumeView &vol, VoxelType type, const Classifier &c, uint8_t *out);
    static BuildTimes mask(const BrickPool &pool, const Classifier &c, uint8_t *out);

private:
    // Src: where the voxels are read (svt.cpp: a dense array or a brick pool).
    template <class Src>
    void build(const Src &src, const Classifier &c, std::vector<int32_t> key_ranges, Progress *progress);
    template <class Src>
    static BuildTimes mask_of(const Src &src, const Classifier &c, uint8_t *out);
    int64_t brick_id(int bx, int by, int bz) const { return (int64_t(bz) * bd_[1] + by) * bd_[0] + bx; }
    // The record of brick (bx, by, bz), or -1 when it has none (then it is empty).
    int record_of(int bx, int by, int bz) const;
    void origin(int r, int o[3]) const;  // voxel coords of record r's first cell
    // f(record, brick coords) for every record whose brick overlaps q (q inside the box).
    template <class F>
    void for_each_overlap(const Box &q, F &&f) const;
    int64_t count_in_brick(int b, const int lo[3], const int hi[3]) const;  // local coords
    Box tight_in_brick(int b, const Box &r) const;                            // r global, inside brick
    // r cut from the brick's tight box along axis a only: the union of that axis's slice boxes.
    Box tight_from_slices(int b, const Box &r, int a) const;
    // r spanning few rows: a scan of the brick's row masks.
    Box tight_from_rows(int b, const Box &r) const;

    int n_[3], bd_[3];
    int64_t nb_ = 0;
    int64_t total_ = 0;
    // Sparse records: their brick ids (ascending) and, for boxes of up to kWhereBricks bricks,
    // each brick's record (-1: none). Not sparse: every brick is a record, record = id.
    static constexpr int64_t kWhereBricks = int64_t(1) << 24;
    bool sparse_ = false;
    std::vector<int64_t> ids_;
    std::vector<int32_t> where_;
    std::vector<uint8_t> state_;
    std::vector<int32_t> key_ranges_;
    std::vector<Box> tight_;
    std::vector<std::unique_ptr<uint16_t[]>> svt_;
    // Per mixed brick, per axis, per slice of the brick along that axis: the 2-D tight box of
    // the slice's non-empty cells in the other two axes (local lo/hi, lo > hi when empty).
    // Slab queries of the sweep that cut a brick only along their own axis read these.
    struct SliceBox { int8_t lo[2], hi[2]; };
    std::vector<std::unique_ptr<SliceBox[]>> slices_;
    // Per mixed brick, one 32-bit mask of non-empty cells per row (z, y).
    std::vector<std::unique_ptr<uint32_t[]>> rows_;
};

}  // namespace hyvol
