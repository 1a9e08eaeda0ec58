#include "pool.h"
#include "bindings.h"
#include "ndarray_out.h"
#include <nanobind/stl/array.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/string.h>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>

namespace nb = nanobind;

namespace hyvol {

namespace {
constexpr int B = kPoolBrick;
constexpr int kMaxTop = 128;   // top grid entries per axis at most
constexpr int kMaxShift = 8;   // blocks of 2^24 slots (64 MiB) at most: axes up to 2^18 voxels
}  // namespace

void BrickTable::size_for(const int dims[3]) {
    for (int a = 0; a < 3; ++a) {
        if (dims[a] < 1) throw std::invalid_argument("a brick pool needs at least one voxel per axis");
        n[a] = dims[a];
        bricks[a] = (dims[a] + B - 1) / B;
    }
    shift = 2;
    while (std::max({bricks[0], bricks[1], bricks[2]}) > (kMaxTop << shift)) ++shift;
    if (shift > kMaxShift)
        throw std::invalid_argument("a brick pool holds at most " + std::to_string(kMaxTop * B << kMaxShift) +
                                    " voxels per axis");
    for (int a = 0; a < 3; ++a) regions[a] = (bricks[a] + (1 << shift) - 1) >> shift;
    top.assign(size_t(regions[0]) * regions[1] * regions[2], -1);
    sub.clear();
    coords.clear();
}

void BrickTable::fill(const std::vector<int64_t> &ids) {
    if (ids.size() > size_t(std::numeric_limits<int32_t>::max()))
        throw std::invalid_argument("a brick pool holds at most 2^31 - 1 bricks");
    std::fill(top.begin(), top.end(), -1);
    coords.resize(3 * ids.size());
    const size_t block = size_t(1) << (3 * shift);
    const int m = (1 << shift) - 1;
    int32_t blocks = 0;
    std::vector<size_t> at(ids.size());  // each slot's place in sub, once its block is known
    for (size_t i = 0; i < ids.size(); ++i) {
        const int64_t id = ids[i];
        const int bx = int(id % bricks[0]), by = int((id / bricks[0]) % bricks[1]), bz = int(id / (int64_t(bricks[0]) * bricks[1]));
        coords[3 * i] = bx; coords[3 * i + 1] = by; coords[3 * i + 2] = bz;
        int32_t &t = top[(size_t(bz >> shift) * regions[1] + (by >> shift)) * regions[0] + (bx >> shift)];
        if (t < 0) t = blocks++;
        at[i] = size_t(t) * block + ((size_t(bz & m) << shift | size_t(by & m)) << shift) + size_t(bx & m);
    }
    sub.assign(size_t(blocks) * block, -1);
    for (size_t i = 0; i < ids.size(); ++i) sub[at[i]] = int32_t(i);
}

std::vector<int64_t> BrickTable::with_halo(size_t &halo) const {
    const size_t k = coords.size() / 3;
    std::vector<int64_t> stored(k), ids;
    ids.reserve(k * 2);
    for (size_t i = 0; i < k; ++i) {
        const int32_t *c = &coords[3 * i];
        stored[i] = brick_id(c[0], c[1], c[2]);
        for (int d = 1; d < 8; ++d) {
            const int bx = c[0] - (d & 1), by = c[1] - (d >> 1 & 1), bz = c[2] - (d >> 2);
            if (bx >= 0 && by >= 0 && bz >= 0 && slot(bx, by, bz) < 0) ids.push_back(brick_id(bx, by, bz));
        }
    }
    std::sort(ids.begin(), ids.end());
    ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
    halo = ids.size();
    std::vector<int64_t> all(stored.size() + ids.size());
    std::merge(stored.begin(), stored.end(), ids.begin(), ids.end(), all.begin());  // disjoint, both sorted
    return all;
}

bool BrickTable::any_stored(const int lo[3], const int hi[3]) const {
    int b0[3], b1[3];
    for (int a = 0; a < 3; ++a) { b0[a] = lo[a] >> 3; b1[a] = hi[a] >> 3; }
    bool any = false;
    for (int rz = b0[2] >> shift; rz <= b1[2] >> shift && !any; ++rz)
        for (int ry = b0[1] >> shift; ry <= b1[1] >> shift && !any; ++ry)
            for (int rx = b0[0] >> shift; rx <= b1[0] >> shift && !any; ++rx) any = region(rx, ry, rz) >= 0;
    if (!any) return false;
    for (int bz = b0[2]; bz <= b1[2]; ++bz)
        for (int by = b0[1]; by <= b1[1]; ++by)
            for (int bx = b0[0]; bx <= b1[0]; ++bx)
                if (slot(bx, by, bz) >= 0) return true;
    return false;
}

namespace {

template <class T>
T background_as(double bg) {
    if (!std::isfinite(bg)) throw std::invalid_argument("the background must be finite");
    if constexpr (std::is_integral_v<T>) {
        if (bg != std::floor(bg) || bg < double(std::numeric_limits<T>::min()) ||
            bg > double(std::numeric_limits<T>::max()))
            throw std::invalid_argument("the background " + std::to_string(bg) + " is not a value of the voxel type");
    } else if (std::fabs(bg) > double(std::numeric_limits<T>::max())) {
        throw std::invalid_argument("the background " + std::to_string(bg) + " is beyond the voxel type's range");
    }
    // Floats are rounded to the voxel type: voxels compare against, and missing bricks read, T(bg).
    return T(bg);
}

// Keeps, of full 8^3 bricks (slot order, edge-clamped), the sub-bricks that lie in the box and
// hold a voxel other than the background; fills mask and base.
template <class T>
void keep_sub_bricks(BrickPayload<T> &p, const BrickTable &t) {
    const size_t k = t.coords.size() / 3;
    p.mask.assign(k, 0);
    p.base.assign(k, 0);
    for (size_t s = 0; s < k; ++s) {
        const int32_t *c = &t.coords[3 * s];
        const T *brick = p.voxels.data() + s * kPoolBrickVoxels;
        unsigned m = 0;
        for (int sb = 0; sb < 8; ++sb) {
            const int o[3] = {(sb & 1) * kPoolSub, (sb >> 1 & 1) * kPoolSub, (sb >> 2) * kPoolSub};
            bool inside = true, any = false;
            for (int a = 0; a < 3; ++a) inside &= c[a] * B + o[a] < t.n[a];
            for (int z = 0; z < kPoolSub && inside && !any; ++z)
                for (int y = 0; y < kPoolSub && !any; ++y)
                    for (int x = 0; x < kPoolSub; ++x)
                        any |= brick[((o[2] + z) * B + o[1] + y) * B + o[0] + x] != p.background;
            if (inside && any) m |= 1u << sb;
        }
        p.mask[s] = uint8_t(m);
    }
    size_t n = 0;
    for (size_t s = 0; s < k; ++s) {
        if (n > size_t(std::numeric_limits<int32_t>::max())) throw std::invalid_argument("a brick pool holds at most 2^31 sub-bricks");
        p.base[s] = int32_t(n);
        n += size_t(popcount8(p.mask[s]));
    }
    std::vector<T> kept(n * kPoolSubVoxels);
#pragma omp parallel for schedule(static)
    for (long s = 0; s < long(k); ++s) {
        const T *brick = p.voxels.data() + size_t(s) * kPoolBrickVoxels;
        size_t at = size_t(p.base[s]);
        for (int sb = 0; sb < 8; ++sb) {
            if (!(p.mask[s] >> sb & 1u)) continue;
            const int o[3] = {(sb & 1) * kPoolSub, (sb >> 1 & 1) * kPoolSub, (sb >> 2) * kPoolSub};
            T *dst = kept.data() + at++ * kPoolSubVoxels;
            for (int z = 0; z < kPoolSub; ++z)
                for (int y = 0; y < kPoolSub; ++y)
                    for (int x = 0; x < kPoolSub; ++x)
                        dst[sub_offset(x, y, z)] = brick[((o[2] + z) * B + o[1] + y) * B + o[0] + x];
        }
    }
    p.voxels = std::move(kept);
}

template <class T>
BrickPayload<T> dense_payload(const T *data, BrickTable &t, T bg) {
    const int *n = t.n, *nb = t.bricks;
    const int rows = nb[1] * nb[2];
    // keep[(bz * nb1 + by) * nb0 + bx]: the brick holds a voxel other than the background.
    std::vector<uint8_t> keep(size_t(rows) * nb[0], 0);
#pragma omp parallel for schedule(dynamic, 1)
    for (int r = 0; r < rows; ++r) {
        const int by = r % nb[1], bz = r / nb[1];
        uint8_t *k = keep.data() + size_t(r) * nb[0];
        for (int z = bz * B; z < std::min(bz * B + B, n[2]); ++z)
            for (int y = by * B; y < std::min(by * B + B, n[1]); ++y) {
                const T *row = data + (size_t(z) * n[1] + y) * n[0];
                for (int bx = 0; bx < nb[0]; ++bx) {
                    if (k[bx]) continue;
                    const int x1 = std::min(bx * B + B, n[0]);
                    bool diff = false;
                    for (int x = bx * B; x < x1; ++x) diff |= row[x] != bg;
                    k[bx] = diff;
                }
            }
    }
    std::vector<int64_t> ids;
    for (size_t i = 0; i < keep.size(); ++i)
        if (keep[i]) ids.push_back(int64_t(i));
    keep = {};
    t.fill(ids);
    BrickPayload<T> p;
    p.background = bg;
    p.voxels.resize(ids.size() * kPoolBrickVoxels);
#pragma omp parallel for schedule(static)
    for (long s = 0; s < long(ids.size()); ++s) {
        const int *c = &t.coords[3 * s];
        T *out = p.voxels.data() + size_t(s) * kPoolBrickVoxels;
        int xs[B];
        for (int x = 0; x < B; ++x) xs[x] = std::min(c[0] * B + x, n[0] - 1);
        for (int z = 0; z < B; ++z) {
            const size_t gz = size_t(std::min(c[2] * B + z, n[2] - 1));
            for (int y = 0; y < B; ++y) {
                const size_t gy = size_t(std::min(c[1] * B + y, n[1] - 1));
                const T *row = data + (gz * n[1] + gy) * n[0];
                for (int x = 0; x < B; ++x) out[(z * B + y) * B + x] = row[xs[x]];
            }
        }
    }
    keep_sub_bricks(p, t);
    return p;
}

template <class T>
BrickPayload<T> bricks_payload(const int32_t *coords, size_t k, const T *values, BrickTable &t, T bg) {
    const int *nb = t.bricks, *n = t.n;
    std::vector<std::pair<int64_t, size_t>> order(k);  // (brick id, input row)
    for (size_t i = 0; i < k; ++i) {
        const int32_t *c = coords + 3 * i;
        for (int a = 0; a < 3; ++a)
            if (c[a] < 0 || c[a] >= nb[a])
                throw std::invalid_argument("brick (" + std::to_string(c[0]) + ", " + std::to_string(c[1]) + ", " +
                                            std::to_string(c[2]) + ") lies outside the volume's " +
                                            std::to_string(nb[0]) + " x " + std::to_string(nb[1]) + " x " +
                                            std::to_string(nb[2]) + " bricks");
        order[i] = {t.brick_id(c[0], c[1], c[2]), i};
    }
    std::sort(order.begin(), order.end());
    for (size_t i = 1; i < k; ++i)
        if (order[i].first == order[i - 1].first) {
            const int32_t *c = coords + 3 * order[i].second;
            throw std::invalid_argument("brick (" + std::to_string(c[0]) + ", " + std::to_string(c[1]) + ", " +
                                        std::to_string(c[2]) + ") is given twice");
        }
    // Sorted bricks, outside parts replaced by the edge voxels, then the all-background ones dropped.
    std::vector<T> all(k * kPoolBrickVoxels);
    std::vector<uint8_t> keep(k, 0);
#pragma omp parallel for schedule(static)
    for (long i = 0; i < long(k); ++i) {
        const int32_t *c = coords + 3 * order[i].second;
        const T *src = values + order[i].second * kPoolBrickVoxels;
        T *out = all.data() + size_t(i) * kPoolBrickVoxels;
        int lim[3];
        for (int a = 0; a < 3; ++a) lim[a] = std::min(B, n[a] - c[a] * B);
        bool diff = false;
        for (int z = 0; z < B; ++z)
            for (int y = 0; y < B; ++y)
                for (int x = 0; x < B; ++x) {
                    const T v = src[(std::min(z, lim[2] - 1) * B + std::min(y, lim[1] - 1)) * B + std::min(x, lim[0] - 1)];
                    out[(z * B + y) * B + x] = v;
                    diff |= v != bg;
                }
        keep[i] = diff;
    }
    std::vector<int64_t> ids;
    BrickPayload<T> p;
    p.background = bg;
    for (size_t i = 0; i < k; ++i)
        if (keep[i]) {
            ids.push_back(order[i].first);
            p.voxels.insert(p.voxels.end(), all.begin() + i * kPoolBrickVoxels, all.begin() + (i + 1) * kPoolBrickVoxels);
        }
    t.fill(ids);
    keep_sub_bricks(p, t);
    return p;
}

template <class F>
auto with_type(VoxelType t, F &&f) {
    switch (t) {
        case VoxelType::u8: return f(uint8_t());
        case VoxelType::u16: return f(uint16_t());
        case VoxelType::i16: return f(int16_t());
        case VoxelType::f32: return f(float());
        default: return f(double());
    }
}

}  // namespace

BrickPool BrickPool::from_dense(const VolumeView &vol, VoxelType type, double background) {
    BrickPool p;
    p.type_ = type;
    p.table_.size_for(vol.n);
    with_type(type, [&](auto tag) {
        using T = decltype(tag);
        p.payload_ = dense_payload(static_cast<const T *>(vol.data), p.table_, background_as<T>(background));
    });
    return p;
}

BrickPool BrickPool::from_bricks(const int dims[3], const int32_t *coords, size_t k, VoxelType type,
                                 const void *values, double background) {
    BrickPool p;
    p.type_ = type;
    p.table_.size_for(dims);
    with_type(type, [&](auto tag) {
        using T = decltype(tag);
        p.payload_ = bricks_payload(coords, k, static_cast<const T *>(values), p.table_, background_as<T>(background));
    });
    return p;
}

double BrickPool::background() const {
    return std::visit([](const auto &p) { return double(p.background); }, payload_);
}

size_t BrickPool::payload_bytes() const {
    return std::visit([](const auto &p) { return p.voxels.size() * sizeof(p.voxels[0]); }, payload_);
}

size_t BrickPool::table_bytes() const {
    return table_.bytes() + std::visit([](const auto &p) { return p.mask.size() + p.base.size() * sizeof(int32_t); }, payload_);
}

size_t BrickPool::sub_brick_count() const {
    return std::visit([](const auto &p) { return p.voxels.size() / kPoolSubVoxels; }, payload_);
}

const void *BrickPool::payload_data() const {
    return std::visit([](const auto &p) { return static_cast<const void *>(p.voxels.data()); }, payload_);
}

namespace {

const char *dtype_name(VoxelType t) {
    switch (t) {
        case VoxelType::u8: return "uint8";
        case VoxelType::u16: return "uint16";
        case VoxelType::i16: return "int16";
        case VoxelType::f32: return "float32";
        default: return "float64";
    }
}

VoxelType voxel_type_of(nb::dlpack::dtype d) {
    if (d == nb::dtype<uint8_t>()) return VoxelType::u8;
    if (d == nb::dtype<uint16_t>()) return VoxelType::u16;
    if (d == nb::dtype<int16_t>()) return VoxelType::i16;
    if (d == nb::dtype<float>()) return VoxelType::f32;
    if (d == nb::dtype<double>()) return VoxelType::f64;
    throw std::invalid_argument("brick voxel type must be uint8, uint16, int16, float32 or float64");
}

// A numpy array of any shape that owns v.
template <class T>
nb::object owned_array(std::vector<T> &&v, const std::vector<size_t> &shape) {
    auto *owned = new std::vector<T>(std::move(v));
    nb::capsule owner(owned, [](void *p) noexcept { delete static_cast<std::vector<T> *>(p); });
    return nb::cast(nb::ndarray<nb::numpy, T>(owned->data(), shape.size(), shape.data(), owner));
}

// A read-only numpy view of pool memory, keeping the pool alive.
template <class T>
nb::object pool_view(const BrickPool &p, const T *data, std::initializer_list<size_t> shape) {
    static const T none{};  // numpy wants a pointer even for an empty view
    return nb::cast(nb::ndarray<nb::numpy, const T>(data ? data : &none, shape, nb::find(&p)));
}

using BrickArray = nb::ndarray<nb::ro, nb::ndim<4>, nb::c_contig, nb::device::cpu>;
using CoordArray = nb::ndarray<const int32_t, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using IndexArray = nb::ndarray<const int64_t, nb::c_contig, nb::device::cpu>;

}  // namespace

void export_pool(nb::module_ &m) {
    nb::class_<BrickPool>(m, "BrickPool",
                          "A volume held as its non-background 8^3 bricks (box-aligned, no apron), read through a "
                          "two-level int32 table; missing bricks read the background.")
        .def_static("from_dense",
                    [](VolumeArray data, double background) {
                        VoxelType t = voxel_type(data);
                        VolumeView v = view_of(data);
                        nb::gil_scoped_release release;
                        return BrickPool::from_dense(v, t, background);
                    },
                    nb::arg("data"), nb::arg("background"),
                    "Pool of the bricks of data (nz, ny, nx) holding a voxel != background.")
        .def_static("from_bricks",
                    [](std::array<int, 3> dims, CoordArray coords, BrickArray values, double background) {
                        VoxelType t = voxel_type_of(values.dtype());
                        const size_t k = values.shape(0);
                        if (coords.shape(1) != 3 || coords.shape(0) != k)
                            throw std::invalid_argument("coords must be int32 (k, 3) for k bricks");
                        if (values.shape(1) != B || values.shape(2) != B || values.shape(3) != B)
                            throw std::invalid_argument("values must be (k, 8, 8, 8), indexed [z][y][x]");
                        nb::gil_scoped_release release;
                        return BrickPool::from_bricks(dims.data(), coords.data(), k, t, values.data(), background);
                    },
                    nb::arg("dims"), nb::arg("coords"), nb::arg("values"), nb::arg("background"),
                    "Pool from bricks: dims (nx, ny, nz), coords int32 (k, 3) as (bx, by, bz), values (k, 8, 8, 8) "
                    "[z][y][x]. All-background bricks are dropped.")
        .def_prop_ro("dims", [](const BrickPool &p) { return std::array<int, 3>{p.dims()[0], p.dims()[1], p.dims()[2]}; },
                     "(nx, ny, nz)")
        .def_prop_ro("dtype", [](const BrickPool &p) { return std::string(dtype_name(p.type())); })
        .def_prop_ro("background", &BrickPool::background)
        .def_prop_ro("brick_count", &BrickPool::brick_count)
        .def_prop_ro("sub_brick_count", &BrickPool::sub_brick_count, "4^3 sub-bricks kept")
        .def_prop_ro("payload_bytes", &BrickPool::payload_bytes, "sub_brick_count * 64 * itemsize")
        .def_prop_ro("table_bytes", &BrickPool::table_bytes,
                     "4 * (top entries + sub entries + 3 * brick_count) + 5 * brick_count (masks and bases)")
        .def_prop_ro("resident_bytes", [](const BrickPool &p) { return p.payload_bytes() + p.table_bytes(); },
                     "payload_bytes + table_bytes")
        .def_prop_ro("payload",
                     [](const BrickPool &p) {
                         return p.visit([&](const auto &pay) {
                             return pool_view(p, pay.voxels.data(), {p.sub_brick_count() * kPoolSub, size_t(kPoolSub), size_t(kPoolSub)});
                         });
                     },
                     "read-only view (sub_brick_count * 4, 4, 4): kept sub-brick k is rows [4 k, 4 k + 4), [z][y][x]")
        .def_prop_ro("mask",
                     [](const BrickPool &p) {
                         return p.visit([&](const auto &pay) { return pool_view(p, pay.mask.data(), {pay.mask.size()}); });
                     },
                     "read-only uint8 per slot: bit sz * 4 + sy * 2 + sx set where that 4^3 sub-brick is kept")
        .def_prop_ro("base",
                     [](const BrickPool &p) {
                         return p.visit([&](const auto &pay) { return pool_view(p, pay.base.data(), {pay.base.size()}); });
                     },
                     "read-only int32 per slot: its first kept sub-brick; voxel (x, y, z) of slot s, in kept sub-brick "
                     "b = sub bit of (x & 7, y & 7, z & 7), is payload row 4 (base[s] + popcount(mask[s] & (2^b - 1))) "
                     "+ (z & 3), [y & 3, x & 3]; a sub-brick not kept reads the background")
        .def_prop_ro("coords",
                     [](const BrickPool &p) { return pool_view(p, p.table().coords.data(), {p.brick_count(), size_t(3)}); },
                     "read-only int32 (brick_count, 3): slot s's brick (bx, by, bz)")
        // The lookup table, for samplers (the Warp renderer reads these views in place):
        // slot(bx, by, bz) = sub[top[bz >> shift, by >> shift, bx >> shift] << 3 shift
        //                        | ((bz & m) << shift | (by & m)) << shift | (bx & m)], m = 2^shift - 1,
        // -1 in top or sub meaning background.
        .def_prop_ro("top",
                     [](const BrickPool &p) {
                         const BrickTable &t = p.table();
                         return pool_view(p, t.top.data(), {size_t(t.regions[2]), size_t(t.regions[1]), size_t(t.regions[0])});
                     },
                     "read-only int32 (rz, ry, rx): per region of 2^shift bricks a side, its block in sub, or -1")
        .def_prop_ro("sub", [](const BrickPool &p) { return pool_view(p, p.table().sub.data(), {p.table().sub.size()}); },
                     "read-only int32: blocks of 2^(3 shift) slots, [z][y][x] within the region, -1 = background")
        .def_prop_ro("shift", [](const BrickPool &p) { return p.table().shift; },
                     "log2 of the bricks per region edge")
        .def_prop_ro("regions",
                     [](const BrickPool &p) {
                         const BrickTable &t = p.table();
                         return std::array<int, 3>{t.regions[0], t.regions[1], t.regions[2]};
                     },
                     "(rx, ry, rz): the top grid's regions per axis")
        .def_prop_ro("bricks",
                     [](const BrickPool &p) {
                         const BrickTable &t = p.table();
                         return std::array<int, 3>{t.bricks[0], t.bricks[1], t.bricks[2]};
                     },
                     "(bx, by, bz): 8^3 bricks per axis, stored or not")
        .def("to_dense",
             [](const BrickPool &p) {
                 return p.visit([&](const auto &pay) {
                     using T = std::decay_t<decltype(pay.voxels[0])>;
                     const BrickTable &t = p.table();
                     const int *n = t.n;
                     std::vector<T> out;
                     {
                         nb::gil_scoped_release release;
                         out.assign(size_t(n[0]) * n[1] * n[2], pay.background);
#pragma omp parallel for schedule(static)
                         for (long s = 0; s < long(p.brick_count()); ++s) {
                             const int *c = &t.coords[3 * s];
                             const int w = std::min(B, n[0] - c[0] * B);
                             for (int z = 0; z < std::min(B, n[2] - c[2] * B); ++z)
                                 for (int y = 0; y < std::min(B, n[1] - c[1] * B); ++y) {
                                     T *dst = out.data() + (size_t(c[2] * B + z) * n[1] + c[1] * B + y) * n[0] + c[0] * B;
                                     for (int x = 0; x < w; ++x) dst[x] = pay.at(int32_t(s), x, y, z);
                                 }
                         }
                     }
                     return owned_array(std::move(out), {size_t(n[2]), size_t(n[1]), size_t(n[0])});
                 });
             },
             "the dense (nz, ny, nx) volume (tests)")
        .def("values_at",
             [](const BrickPool &p, nb::handle zi, nb::handle yi, nb::handle xi) {
                 // Any integer arrays (or scalars, lists) that broadcast together, as numpy indexing takes them.
                 nb::module_ np = nb::module_::import_("numpy");
                 nb::object parts = np.attr("broadcast_arrays")(np.attr("asarray")(zi), np.attr("asarray")(yi),
                                                                np.attr("asarray")(xi));
                 IndexArray idx[3];
                 for (int a = 0; a < 3; ++a) {
                     nb::object arr = parts[a];
                     const std::string kind = nb::cast<std::string>(arr.attr("dtype").attr("kind"));
                     if (kind != "i" && kind != "u") throw nb::type_error("z, y and x must be integers");
                     idx[a] = nb::cast<IndexArray>(arr.attr("astype")("int64", "C"));
                 }
                 const IndexArray &z = idx[0], &y = idx[1], &x = idx[2];
                 std::vector<size_t> shape(z.ndim());
                 for (size_t i = 0; i < z.ndim(); ++i) shape[i] = z.shape(i);
                 return p.visit([&](const auto &pay) {
                     using T = std::decay_t<decltype(pay.voxels[0])>;
                     const BrickTable &t = p.table();
                     std::vector<T> out(z.size());
                     const int64_t *pz = z.data(), *py = y.data(), *px = x.data();
                     {
                         nb::gil_scoped_release release;
                         auto clamp = [&](int64_t v, int a) { return int(std::clamp<int64_t>(v, 0, t.n[a] - 1)); };
#pragma omp parallel for schedule(static) if (out.size() > 65536)
                         for (long i = 0; i < long(out.size()); ++i) {
                             const int gx = clamp(px[i], 0), gy = clamp(py[i], 1), gz = clamp(pz[i], 2);
                             out[i] = pay.at(t.slot(gx >> 3, gy >> 3, gz >> 3), gx, gy, gz);
                         }
                     }
                     return owned_array(std::move(out), shape);
                 });
             },
             nb::arg("z"), nb::arg("y"), nb::arg("x"),
             "voxel values at integer (z, y, x) arrays, each clamped to the box like the renderers' edge clamp")
        .def("value_range",
             [](const BrickPool &p) {
                 return p.visit([&](const auto &pay) {
                     using T = std::decay_t<decltype(pay.voxels[0])>;
                     T lo = pay.background, hi = pay.background;
                     // Whether every voxel of the box is in a kept sub-brick (else the background is one).
                     bool all = int64_t(p.brick_count()) == p.total_bricks();
                     const BrickTable &t = p.table();
                     for (size_t s = 0; s < p.brick_count() && all; ++s) {
                         unsigned inside = 0;
                         for (int sb = 0; sb < 8; ++sb) {
                             bool in = true;
                             for (int a = 0; a < 3; ++a) in &= t.coords[3 * s + a] * B + (sb >> a & 1) * kPoolSub < t.n[a];
                             inside |= unsigned(in) << sb;
                         }
                         all = (pay.mask[s] & inside) == inside;
                     }
                     if (!pay.voxels.empty()) {
                         nb::gil_scoped_release release;
                         const T *v = pay.voxels.data();
                         const long n = long(pay.voxels.size());
                         T a = v[0], b = v[0];
#pragma omp parallel for schedule(static) reduction(min : a) reduction(max : b)
                         for (long i = 0; i < n; ++i) { a = std::min(a, v[i]); b = std::max(b, v[i]); }
                         // The background counts only where a brick of it is missing.
                         lo = all ? a : std::min(a, lo);
                         hi = all ? b : std::max(b, hi);
                     }
                     return std::make_pair(double(lo), double(hi));
                 });
             },
             "(min, max) over the stored voxels and, where a brick is missing, the background");
}

}  // namespace hyvol
