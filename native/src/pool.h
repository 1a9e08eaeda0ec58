// A host pool of a volume's non-background 8^3 bricks (no apron), aligned to the volume box.
// A brick whose voxels all equal the volume's background is not stored: reads there give the
// background, exactly what the dense volume holds. Within a stored brick only its non-background
// 4^3 sub-bricks are kept (thin structures such as vessels fill few of them): a per-slot bit mask
// says which, and the slot's first kept sub-brick's index plus the popcount of the lower mask bits
// finds one. A partial sub-brick at the box's far faces holds the edge voxels past the box
// (clamp), so any min/max over a stored sub-brick stays that of the voxels it covers; a sub-brick
// wholly outside the box is never kept (reads are clamped into the box).
//
// Lookup is two int32 levels: a top grid over regions of 4 << k bricks per axis (k chosen so
// the top stays <= 128^3 entries), each non-empty region pointing at a block of (4 << k)^3
// slots, -1 = background. A flat per-brick table would cost 512 MiB at 4096^3, more than a
// sparse uint8 payload; the two levels cost 8 MiB there plus 256 B per non-empty region.
#pragma once
#include "contract.h"
#include "volume_view.h"
#include <algorithm>
#include <cstdint>
#include <variant>
#include <vector>

namespace hyvol {

constexpr int kPoolBrickVoxels = kPoolBrick * kPoolBrick * kPoolBrick;
constexpr int kPoolSubVoxels = kPoolSub * kPoolSub * kPoolSub;

inline int popcount8(unsigned m) { return __builtin_popcount(m & 0xffu); }
// Sub-brick of in-brick voxel (lx, ly, lz), each 0..7: bit (sz * 4 + sy * 2 + sx) of the mask.
inline int sub_brick(int lx, int ly, int lz) { return ((lz >> 2) << 2) | ((ly >> 2) << 1) | (lx >> 2); }
// Offset of voxel (x, y, z) (any, only the low 3 bits count) in its sub-brick's 64 voxels.
inline int sub_offset(int x, int y, int z) { return (((z & 3) << 2 | (y & 3)) << 2) | (x & 3); }

struct BrickTable {
    int n[3] = {0, 0, 0};        // voxels per axis (x, y, z)
    int bricks[3] = {0, 0, 0};   // 8^3 bricks per axis
    int shift = 2;               // log2 of bricks per region edge (k + 2)
    int regions[3] = {0, 0, 0};  // top grid dims
    std::vector<int32_t> top;     // per region: its block, or -1 (all background)
    std::vector<int32_t> sub;     // blocks of 2^(3 shift) slots, x fastest; -1 = background
    std::vector<int32_t> coords;  // per slot (bx, by, bz)

    // Sizes the grids for dims n; throws std::invalid_argument where the blocks would not fit.
    void size_for(const int dims[3]);
    // Fills top/sub/coords: slot i holds the brick of linear index ids[i] (ascending, bz slowest).
    void fill(const std::vector<int64_t> &ids);

    int64_t brick_id(int bx, int by, int bz) const { return (int64_t(bz) * bricks[1] + by) * bricks[0] + bx; }
    int32_t region(int rx, int ry, int rz) const { return top[(size_t(rz) * regions[1] + ry) * regions[0] + rx]; }
    int32_t slot(int bx, int by, int bz) const {
        const int32_t blk = region(bx >> shift, by >> shift, bz >> shift);
        if (blk < 0) return -1;
        const int m = (1 << shift) - 1;
        return sub[(size_t(blk) << (3 * shift)) + ((size_t(bz & m) << shift | size_t(by & m)) << shift) + (bx & m)];
    }
    // Whether any stored brick covers a voxel of the box [lo, hi] (inclusive, inside the volume),
    // answered from the top grid first (a window far from the data costs a few loads).
    bool any_stored(const int lo[3], const int hi[3]) const;
    // Ids of the stored bricks and of their background -x/-y/-z neighbours (halo, counted), ascending:
    // the bricks that a trilinear footprint's lower corner can lie in while it reads a stored voxel.
    std::vector<int64_t> with_halo(size_t &halo) const;
    size_t bytes() const { return sizeof(int32_t) * (top.size() + sub.size() + coords.size()); }
};

// One pool's voxels: the kept 4^3 sub-bricks, 64 values each [z][y][x]; slot s's kept
// sub-bricks are base[s], base[s] + 1, ... in the order of the set bits of mask[s].
template <class T>
struct BrickPayload {
    T background{};
    std::vector<T> voxels;
    std::vector<uint8_t> mask;   // per slot
    std::vector<int32_t> base;   // per slot

    // Voxel (x, y, z) of slot s (only the low 3 bits of x, y, z count).
    T at(int32_t s, int x, int y, int z) const { return read(voxels.data(), mask.data(), base.data(), background, s, x, y, z); }
    static T read(const T *voxels, const uint8_t *mask, const int32_t *base, T bg, int32_t s, int x, int y, int z) {
        if (s < 0) return bg;
        const unsigned m = mask[s];
        const int sb = sub_brick(x & 7, y & 7, z & 7);
        if (!(m >> sb & 1u)) return bg;
        const size_t k = size_t(base[s]) + size_t(popcount8(m & ((1u << sb) - 1u)));
        return voxels[k * kPoolSubVoxels + sub_offset(x, y, z)];
    }
};

// Reads a pool as the index builders read a dense volume: windows of voxels, clamped at the box.
template <class T>
struct PoolWindows {
    using Value = T;
    const BrickTable &table;
    const T *voxels;
    const uint8_t *mask;
    const int32_t *base;
    T background;

    // Scratch for gather(): per-axis brick and in-brick offsets, the slots of the bricks met.
    struct Scratch {
        std::vector<int> b[3], l[3];
        std::vector<int32_t> slots;
    };

    // Writes the window of voxels lo[a] + i, i < w[a] (each clamped to the box), x fastest, into
    // out. Returns false without writing when no stored brick overlaps it: the window then is
    // all background.
    bool gather(const int lo[3], const int w[3], Scratch &s, T *out) const {
        int g0[3], g1[3];
        for (int a = 0; a < 3; ++a) {
            g0[a] = std::clamp(lo[a], 0, table.n[a] - 1);
            g1[a] = std::clamp(lo[a] + w[a] - 1, 0, table.n[a] - 1);
        }
        if (!table.any_stored(g0, g1)) return false;
        int b0[3], nb[3];
        for (int a = 0; a < 3; ++a) {
            b0[a] = g0[a] >> 3;
            nb[a] = (g1[a] >> 3) - b0[a] + 1;
            s.b[a].resize(w[a]);
            s.l[a].resize(w[a]);
            for (int i = 0; i < w[a]; ++i) {
                const int g = std::clamp(lo[a] + i, 0, table.n[a] - 1);
                s.b[a][i] = (g >> 3) - b0[a];
                s.l[a][i] = g & 7;
            }
        }
        s.slots.resize(size_t(nb[0]) * nb[1] * nb[2]);
        for (int z = 0; z < nb[2]; ++z)
            for (int y = 0; y < nb[1]; ++y)
                for (int x = 0; x < nb[0]; ++x)
                    s.slots[(size_t(z) * nb[1] + y) * nb[0] + x] = table.slot(b0[0] + x, b0[1] + y, b0[2] + z);
        const int *bx = s.b[0].data(), *lx = s.l[0].data();
        for (int z = 0; z < w[2]; ++z)
            for (int y = 0; y < w[1]; ++y) {
                const int32_t *srow = s.slots.data() + (size_t(s.b[2][z]) * nb[1] + s.b[1][y]) * nb[0];
                const int lz = s.l[2][z], ly = s.l[1][y];
                T *dst = out + (size_t(z) * w[1] + y) * w[0];
                for (int x = 0; x < w[0]; ++x)
                    dst[x] = BrickPayload<T>::read(voxels, mask, base, background, srow[bx[x]], lx[x], ly, lz);
            }
        return true;
    }
};

class BrickPool {
public:
    using Payload = std::variant<BrickPayload<uint8_t>, BrickPayload<uint16_t>, BrickPayload<int16_t>,
                                 BrickPayload<float>, BrickPayload<double>>;

    // background must be exactly representable in the voxel type (std::invalid_argument if not).
    static BrickPool from_dense(const VolumeView &vol, VoxelType type, double background);
    // coords: k * (bx, by, bz); values: k bricks of 512 voxels [z][y][x] of the given type. Any
    // values outside the box (a partial brick) are replaced by the edge voxels.
    static BrickPool from_bricks(const int dims[3], const int32_t *coords, size_t k, VoxelType type,
                                 const void *values, double background);

    VoxelType type() const { return type_; }
    const BrickTable &table() const { return table_; }
    const int *dims() const { return table_.n; }
    size_t brick_count() const { return table_.coords.size() / 3; }
    int64_t total_bricks() const { return int64_t(table_.bricks[0]) * table_.bricks[1] * table_.bricks[2]; }
    double background() const;
    size_t payload_bytes() const;   // the kept sub-bricks' voxels
    size_t table_bytes() const;     // the lookup table, the per-slot masks and bases
    size_t sub_brick_count() const;
    const void *payload_data() const;

    // Calls f(PoolWindows<T>) with the pool's voxels typed.
    template <class F>
    auto with_windows(F &&f) const {
        return std::visit([&](const auto &p) {
            using T = std::decay_t<decltype(p.voxels[0])>;
            return f(PoolWindows<T>{table_, p.voxels.data(), p.mask.data(), p.base.data(), p.background});
        }, payload_);
    }
    template <class F>
    auto visit(F &&f) const { return std::visit(f, payload_); }

private:
    BrickTable table_;
    VoxelType type_ = VoxelType::u8;
    Payload payload_;
};

}  // namespace hyvol
