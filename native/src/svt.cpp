#include "svt.h"
#include "bindings.h"
#include "pool.h"
#include "ndarray_out.h"
#include <algorithm>
#include <array>
#include <nanobind/stl/array.h>
#include <nanobind/stl/optional.h>
#include <optional>
#include <chrono>
#include <cstring>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <string>
#include <omp.h>

namespace nb = nanobind;

namespace hyvol {
namespace {

constexpr int C = kBrick;      // voxel cells per brick edge
constexpr int D = kBrick + 1;  // dual cells a brick's cells touch
constexpr int A = kBrick + 2;  // voxels those dual cells read (the one-voxel apron)

using Clock = std::chrono::steady_clock;

// Tables of finished BrickSets are kept (up to a cap) for the next one: a TF edit rebuilds
// the SVTs of the same bricks, and fresh 64 KiB tables cost more in page faults than in
// prefix sums.
class TablePool {
public:
    // Never destroyed: brick sets that Python frees at interpreter exit may still give back.
    static TablePool &get() { static TablePool *p = new TablePool; return *p; }
    std::unique_ptr<uint16_t[]> take() {
        {
            std::lock_guard<std::mutex> lock(m_);
            if (!free_.empty()) { auto t = std::move(free_.back()); free_.pop_back(); return t; }
        }
        return std::unique_ptr<uint16_t[]>(new uint16_t[C * C * C]);
    }
    void give(std::vector<std::unique_ptr<uint16_t[]>> &tables) {
        std::lock_guard<std::mutex> lock(m_);
        for (auto &t : tables)
            if (t && free_.size() < kCap) free_.push_back(std::move(t));
        tables.clear();
    }
private:
    static constexpr size_t kCap = 4096;  // 256 MiB of tables at most
    std::mutex m_;
    std::vector<std::unique_ptr<uint16_t[]>> free_;
};
double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

template <class K>
struct Scratch {
    std::vector<K> mn, mx;
    std::vector<uint8_t> d;
    Scratch() : mn(A * A * A), mx(A * A * A), d(A * A * A) {}
};

// Classifies one brick: occ (C^3, x fastest) gets 1 for every non-empty voxel cell. Returns the
// count and the cells' tight box (global). A voxel cell is non-empty iff one of its 8 dual cells
// is, so the work is: keys of the apron, separable min/max (dual-cell ranges), the O(1) range
// test, and a separable OR back onto the voxel cells.
//
// `range` holds the keys' min and max over the apron: known from an earlier pass over the same
// volume (then a brick whose range is empty under this TF is not read at all), or -1 and
// filled in here.
// Where classify_brick reads a brick's apron window (voxels 32 b - 1 .. 32 b + 32 per axis,
// clamped): load() prepares it, false meaning it is all background (nothing to read); rows()
// then calls f(row, xs, at) per window row (z, y), whose voxel x is row[xs ? xs[x] : x].
template <class T>
struct DenseSource {
    using Value = T;
    struct Window {};
    const T *data;
    int n_[3];
    const int *n() const { return n_; }
    T background() const { return T(); }
    // A dense volume keeps every brick as a record.
    bool sparse_records(const int[3], std::vector<int64_t> &) const { return false; }
    bool load(const int[3], Window &) const { return true; }
    template <class F>
    void rows(const int b[3], const Window &, F &&f) const {
        const int *n = n_;
        int xs[A];
        const int x0 = b[0] * C - 1;
        const bool interior = x0 >= 0 && x0 + A <= n[0];
        for (int i = 0; i < A; ++i) xs[i] = std::clamp(x0 + i, 0, n[0] - 1);
        for (int z = 0; z < A; ++z) {
            const size_t gz = size_t(std::clamp(b[2] * C - 1 + z, 0, n[2] - 1));
            for (int y = 0; y < A; ++y) {
                const size_t gy = size_t(std::clamp(b[1] * C - 1 + y, 0, n[1] - 1));
                const T *row = data + (gz * n[1] + gy) * n[0];
                if (interior) f(row + x0, nullptr, (z * A + y) * A);
                else f(row, xs, (z * A + y) * A);
            }
        }
    }
};

// A brick pool: the window is gathered once per brick from the 8^3 bricks it overlaps (missing
// ones read the background), or not at all when it meets no stored brick.
template <class T>
struct PoolSource {
    using Value = T;
    struct Window {
        typename PoolWindows<T>::Scratch scratch;
        std::vector<T> v = std::vector<T>(A * A * A);
    };
    PoolWindows<T> pool;
    const int *n() const { return pool.table.n; }
    T background() const { return pool.background; }
    // The SVT bricks whose apron (voxels 32 B - 1 .. 32 B + 32) meets a stored 8^3 brick b
    // (voxels 8 b .. 8 b + 7): B from ceil(b / 4) - 1 to (b + 1) / 4 on each axis. Ascending ids.
    bool sparse_records(const int bd[3], std::vector<int64_t> &ids) const {
        static_assert(C == 4 * kPoolBrick, "an SVT brick spans four pool bricks per axis");
        const std::vector<int32_t> &pc = pool.table.coords;
        ids.clear();
        ids.reserve(pc.size() / 3 * 8);
        for (size_t s = 0; s + 2 < pc.size(); s += 3) {
            int lo[3], hi[3];
            for (int a = 0; a < 3; ++a) {
                lo[a] = std::max(0, (pc[s + a] + 3) / 4 - 1);
                hi[a] = std::min(bd[a] - 1, (pc[s + a] + 1) / 4);
            }
            for (int z = lo[2]; z <= hi[2]; ++z)
                for (int y = lo[1]; y <= hi[1]; ++y)
                    for (int x = lo[0]; x <= hi[0]; ++x) ids.push_back((int64_t(z) * bd[1] + y) * bd[0] + x);
        }
        std::sort(ids.begin(), ids.end());
        ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
        return true;
    }
    bool load(const int b[3], Window &w) const {
        const int lo[3] = {b[0] * C - 1, b[1] * C - 1, b[2] * C - 1}, size[3] = {A, A, A};
        return pool.gather(lo, size, w.scratch, w.v.data());
    }
    template <class F>
    void rows(const int[3], const Window &w, F &&f) const {
        for (int r = 0; r < A * A; ++r) f(w.v.data() + r * A, nullptr, r * A);
    }
};

template <class Src, class K, class KeyF>
int64_t classify_brick(const Src &src, typename Src::Window &win, const int b[3], KeyF key, const Classifier &c,
                       Scratch<K> &s, uint8_t *occ, Box &tight, int32_t range[2]) {
    using T = typename Src::Value;
    tight = Box::empty();
    if (range[0] >= 0 && !c.range_nonempty(range[0], range[1])) return 0;
    const int *n = src.n();
    // A window that meets no stored brick holds one key, the background's: nothing to read.
    const bool stored = src.load(b, win);
    const K kbg = stored ? K(0) : K(key(src.background()));
    auto rows = [&](auto &&f) { src.rows(b, win, f); };
    if (range[0] < 0) {
        // First pass over this volume: the apron's key range, read straight from the volume
        // (most bricks of a sparse volume end here).
        K kmin = std::numeric_limits<K>::max(), kmax = 0;
        if (!stored) kmin = kmax = kbg;
        else
            rows([&](const T *row, const int *xs, int) {
                K lo = kmin, hi = kmax;
                if (!xs) {
                    for (int x = 0; x < A; ++x) { K k = key(row[x]); lo = std::min(lo, k); hi = std::max(hi, k); }
                } else {
                    for (int x = 0; x < A; ++x) { K k = key(row[xs[x]]); lo = std::min(lo, k); hi = std::max(hi, k); }
                }
                kmin = lo;
                kmax = hi;
            });
        range[0] = kmin;
        range[1] = kmax;
        if (!c.range_nonempty(kmin, kmax)) return 0;  // the whole apron's range is empty
    }
    const K kmin = K(range[0]), kmax = K(range[1]);
    // Which of the TF's non-zero runs the brick's values can reach decides how much work a
    // dual cell needs: none when the brick's whole range is non-empty, only the max of its 8
    // voxels under a threshold, min and max compares for a few runs (all vectorise), the
    // O(1) table test otherwise.
    constexpr int kRuns = 4;
    int32_t rlo[kRuns], rhi[kRuns];
    const int runs = c.runs_in(kmin, kmax, rlo, rhi, kRuns);
    bool need_min = runs < 0, need_max = runs < 0;
    for (int i = 0; i < runs; ++i) {
        need_max |= rlo[i] > kmin;
        need_min |= rhi[i] < kmax;
    }
    K *__restrict mn = s.mn.data();
    K *__restrict mx = s.mx.data();
    uint8_t *__restrict d = s.d.data();
    if (!need_min && !need_max) {
        std::fill(s.d.begin(), s.d.end(), uint8_t(1));
    } else {
        // The keys are read only here: a brick whose whole range is non-empty needs none.
        if (!stored) std::fill(s.mn.begin(), s.mn.end(), kbg);
        else
            rows([&](const T *row, const int *xs, int at) {
                K *dst = &s.mn[at];
                if (!xs) {
                    for (int x = 0; x < A; ++x) dst[x] = key(row[x]);
                } else {
                    for (int x = 0; x < A; ++x) dst[x] = key(row[xs[x]]);
                }
            });
        if (need_max) std::copy(s.mn.begin(), s.mn.end(), s.mx.begin());
        // In-place passes: each writes index i from i and i + stride, read before they change.
        auto pass = [](K *__restrict v, int nz, int ny, int nx, int stride, bool is_min) {
            for (int z = 0; z < nz; ++z)
                for (int y = 0; y < ny; ++y) {
                    K *__restrict row = v + (z * A + y) * A;
                    if (is_min)
                        for (int x = 0; x < nx; ++x) row[x] = std::min(row[x], row[x + stride]);
                    else
                        for (int x = 0; x < nx; ++x) row[x] = std::max(row[x], row[x + stride]);
                }
        };
        if (need_min) { pass(mn, A, A, D, 1, true); pass(mn, A, D, D, A, true); pass(mn, D, D, D, A * A, true); }
        if (need_max) { pass(mx, A, A, D, 1, false); pass(mx, A, D, D, A, false); pass(mx, D, D, D, A * A, false); }
        if (runs < 0) {
            const int32_t *__restrict fnz = c.first_nz();
            const int mult = c.mult();
            for (int z = 0; z < D; ++z)
                for (int y = 0; y < D; ++y) {
                    const int r = (z * A + y) * A;
                    for (int x = 0; x < D; ++x) d[r + x] = fnz[mn[r + x]] <= int(mx[r + x]) * mult;
                }
        } else {
            const K *__restrict vmin = need_min ? mn : mx;  // an unread side compares true
            const K *__restrict vmax = need_max ? mx : mn;
            for (int z = 0; z < D; ++z)
                for (int y = 0; y < D; ++y) {
                    const int r = (z * A + y) * A;
                    for (int x = 0; x < D; ++x) d[r + x] = 0;
                    for (int i = 0; i < runs; ++i) {
                        const K lo = K(std::max<int32_t>(rlo[i], kmin)), hi = K(std::min<int32_t>(rhi[i], kmax));
                        for (int x = 0; x < D; ++x)
                            d[r + x] |= uint8_t((vmax[r + x] >= lo) & (vmin[r + x] <= hi));
                    }
                }
        }
    }
    for (int z = 0; z < D; ++z)
        for (int y = 0; y < D; ++y) {
            uint8_t *__restrict row = d + (z * A + y) * A;
            for (int x = 0; x < C; ++x) row[x] |= row[x + 1];
        }
    for (int z = 0; z < D; ++z)
        for (int y = 0; y < C; ++y) {
            uint8_t *__restrict row = d + (z * A + y) * A;
            for (int x = 0; x < C; ++x) row[x] |= row[x + A];
        }
    const int lim[3] = {std::min(C, n[0] - b[0] * C), std::min(C, n[1] - b[1] * C), std::min(C, n[2] - b[2] * C)};
    int64_t count = 0;
    std::fill(occ, occ + C * C * C, uint8_t(0));
    for (int z = 0; z < lim[2]; ++z)
        for (int y = 0; y < lim[1]; ++y) {
            const uint8_t *__restrict src = d + (z * A + y) * A;
            uint8_t *__restrict dst = occ + (z * C + y) * C;
            int rc = 0;
            for (int x = 0; x < lim[0]; ++x) {
                const uint8_t v = src[x] | src[x + A * A];
                dst[x] = v;
                rc += v;
            }
            if (!rc) continue;
            count += rc;
            int first = 0, last = lim[0] - 1;
            while (!dst[first]) ++first;
            while (!dst[last]) --last;
            Box r;
            r.lo[0] = b[0] * C + first; r.hi[0] = b[0] * C + last + 1;
            r.lo[1] = b[1] * C + y; r.hi[1] = r.lo[1] + 1;
            r.lo[2] = b[2] * C + z; r.hi[2] = r.lo[2] + 1;
            tight.unite(r);
        }
    return count;
}

// One 32-bit mask of non-empty cells per row (z, y) of a brick: the SVT's x pass and the slice
// boxes both read these instead of the bytes.
static_assert(C == 32, "row masks hold one brick row in 32 bits");
void row_masks(const uint8_t *occ, uint32_t *m) {
    // Eight 0/1 bytes -> eight bits: the multiply moves byte i's bit to bit 56 + i, carry-free.
    constexpr uint64_t kGather = 0x0102040810204080ull;
    for (int r = 0; r < C * C; ++r) {
        const uint8_t *row = occ + r * C;
        uint32_t v = 0;
        for (int k = 0; k < 4; ++k) {
            uint64_t w;
            std::memcpy(&w, row + 8 * k, 8);
            v |= uint32_t((w * kGather) >> 56) << (8 * k);
        }
        m[r] = v;
    }
}

inline int lowest(uint32_t v) { return __builtin_ctz(v); }
inline int highest(uint32_t v) { return 31 - __builtin_clz(v); }
// Boxes spanning at most this many rows of a brick take a row-mask scan, not the SVT search.
constexpr int kRowScan = 512;

// Slice boxes of a brick (see BrickSet::slices_): out[a * C + s], from its row masks.
template <class SliceBox>
void build_slices(const uint32_t *m, SliceBox *out) {
    for (int i = 0; i < 3 * C; ++i) { out[i].lo[0] = out[i].lo[1] = C; out[i].hi[0] = out[i].hi[1] = -1; }
    auto set = [](SliceBox &sb, int u0, int u1, int v0, int v1) {
        sb.lo[0] = int8_t(u0); sb.hi[0] = int8_t(u1); sb.lo[1] = int8_t(v0); sb.hi[1] = int8_t(v1);
    };
    uint32_t any_y[C] = {}, any_z[C] = {};  // per z: OR over y of the rows; per y: OR over z
    uint32_t ybits[C] = {}, zbits[C] = {};  // per y: which z hold a cell; per z: which y
    for (int z = 0; z < C; ++z)
        for (int y = 0; y < C; ++y) {
            const uint32_t v = m[z * C + y];
            any_y[z] |= v;
            any_z[y] |= v;
            if (v) { ybits[y] |= 1u << z; zbits[z] |= 1u << y; }
        }
    for (int z = 0; z < C; ++z)  // z slices: (x, y)
        if (any_y[z]) set(out[2 * C + z], lowest(any_y[z]), highest(any_y[z]), lowest(zbits[z]), highest(zbits[z]));
    for (int y = 0; y < C; ++y)  // y slices: (x, z)
        if (any_z[y]) set(out[1 * C + y], lowest(any_z[y]), highest(any_z[y]), lowest(ybits[y]), highest(ybits[y]));
    // x slices: (y, z); cell (x, y, z) is set iff bit x of row (z, y)
    int ylo[C], yhi[C], zlo[C], zhi[C];
    for (int x = 0; x < C; ++x) { ylo[x] = zlo[x] = C; yhi[x] = zhi[x] = -1; }
    for (int y = 0; y < C; ++y)
        for (uint32_t v = any_z[y]; v; v &= v - 1) {
            const int x = lowest(v);
            ylo[x] = std::min(ylo[x], y);
            yhi[x] = std::max(yhi[x], y);
        }
    for (int z = 0; z < C; ++z)
        for (uint32_t v = any_y[z]; v; v &= v - 1) {
            const int x = lowest(v);
            zlo[x] = std::min(zlo[x], z);
            zhi[x] = std::max(zhi[x], z);
        }
    for (int x = 0; x < C; ++x)
        if (yhi[x] >= 0) set(out[x], ylo[x], yhi[x], zlo[x], zhi[x]);
}

// prefix_bits[b][i] = number of set bits of byte b at positions 0..i.
struct PrefixBits {
    uint8_t t[256][8];
    PrefixBits() {
        for (int b = 0; b < 256; ++b) {
            int run = 0;
            for (int i = 0; i < 8; ++i) { run += (b >> i) & 1; t[b][i] = uint8_t(run); }
        }
    }
};
const PrefixBits prefix_bits;

// x pass from the row masks (a table per byte, no serial chain over the row), then y and z
// passes that vectorise over x.
void build_svt(const uint32_t *m, uint16_t *s) {
    for (int r = 0; r < C * C; ++r) {
        const uint32_t v = m[r];
        uint16_t *row = s + r * C;
        if (!v) { std::fill(row, row + C, uint16_t(0)); continue; }
        int base = 0;
        for (int k = 0; k < 4; ++k) {
            const uint8_t *p = prefix_bits.t[(v >> (8 * k)) & 0xff];
            for (int i = 0; i < 8; ++i) row[8 * k + i] = uint16_t(base + p[i]);
            base += p[7];
        }
    }
    for (int z = 0; z < C; ++z)
        for (int y = 1; y < C; ++y) {
            uint16_t *__restrict row = s + (z * C + y) * C;
            const uint16_t *__restrict prev = row - C;
            for (int x = 0; x < C; ++x) row[x] += prev[x];
        }
    for (int z = 1; z < C; ++z) {
        uint16_t *__restrict plane = s + z * C * C;
        const uint16_t *__restrict prev = plane - C * C;
        for (int i = 0; i < C * C; ++i) plane[i] += prev[i];
    }
}

// Calls f(key function, key tag) with the key function that suits the voxel type T.
template <class T, class F>
void with_key(const Classifier &c, F &&f) {
    if constexpr (std::is_same_v<T, uint8_t>) f([](uint8_t v) { return v; }, uint8_t());
    else if constexpr (std::is_same_v<T, uint16_t>) f([](uint16_t v) { return v; }, uint16_t());
    else if constexpr (std::is_same_v<T, int16_t>) f([](int16_t v) { return uint16_t(int(v) + 32768); }, uint16_t());
    else f([&c](T v) { return uint16_t(c.float_key(v)); }, uint16_t());
}

// Runs f(record, brick coords, count, occ, tight) over the records in parallel: record i is
// brick ids[i], or brick i where ids is null.
template <class Src, class F>
void for_each_brick(const Src &src, const Classifier &c, const int bd[3], const int64_t *ids, int records,
                    int32_t *ranges, F &&f, Progress *progress = nullptr) {
    using T = typename Src::Value;
    begin(progress, records);
    auto run = [&](auto keyf, auto ktag) {
        using K = decltype(ktag);
#pragma omp parallel
        {
            Scratch<K> s;
            typename Src::Window win;
            std::vector<uint8_t> occ(C * C * C);
#pragma omp for schedule(dynamic, 4)
            for (int i = 0; i < records; ++i) {
                if (!keep_going(progress)) continue;   // an OpenMP loop cannot break: the rest is skipped
                const int64_t id = ids ? ids[i] : int64_t(i);
                int b[3] = {int(id % bd[0]), int((id / bd[0]) % bd[1]), int(id / (int64_t(bd[0]) * bd[1]))};
                auto t0 = Clock::now();
                Box tight;
                int64_t count = classify_brick(src, win, b, keyf, c, s, occ.data(), tight, ranges + 2 * i);
                f(i, b, count, occ.data(), tight, ms_since(t0));
                advance(progress);
            }
        }
    };
    with_key<T>(c, run);
}

template <class F>
void with_source(const VolumeView &vol, VoxelType type, F &&f) {
    with_voxels(type, vol.data, [&](auto *p) {
        using T = std::remove_const_t<std::remove_pointer_t<decltype(p)>>;
        f(DenseSource<T>{p, {vol.n[0], vol.n[1], vol.n[2]}});
    });
}

template <class F>
void with_source(const BrickPool &pool, F &&f) {
    pool.with_windows([&](auto w) { f(PoolSource<typename decltype(w)::Value>{w}); });
}

}  // namespace

template <class Src>
void BrickSet::build(const Src &src, const Classifier &c, std::vector<int32_t> key_ranges, Progress *progress) {
    using T = typename Src::Value;
    for (int a = 0; a < 3; ++a) { n_[a] = src.n()[a]; bd_[a] = (n_[a] + C - 1) / C; }
    nb_ = int64_t(bd_[0]) * bd_[1] * bd_[2];
    // Only the bricks near stored ones can hold a non-empty cell when the background is empty.
    bool bg_visible = false;
    with_key<T>(c, [&](auto keyf, auto) { const int k = int(keyf(src.background())); bg_visible = c.range_nonempty(k, k); });
    sparse_ = !bg_visible && src.sparse_records(bd_, ids_);
    if (!sparse_) {
        ids_.clear();
        if (nb_ > int64_t(std::numeric_limits<int32_t>::max()))
            throw std::length_error("the volume's box spans " + std::to_string(nb_) + " bricks of 32^3, too many to index");
    }
    const int nr = sparse_ ? int(ids_.size()) : int(nb_);
    if (sparse_ && nb_ <= kWhereBricks) {
        where_.assign(size_t(nb_), -1);
        for (int r = 0; r < nr; ++r) where_[size_t(ids_[r])] = r;
    }
    if (key_ranges.size() == 2 * size_t(nr)) key_ranges_ = std::move(key_ranges);
    else key_ranges_.assign(2 * size_t(nr), -1);
    state_.assign(nr, kEmpty);
    tight_.assign(nr, Box::empty());
    svt_.resize(nr);
    slices_.resize(nr);
    rows_.resize(nr);
    std::vector<int64_t> counts(nr, 0);
    const int threads = omp_get_max_threads();
    std::vector<double> t_class(threads, 0.0), t_svt(threads, 0.0);
    auto t0 = Clock::now();
    if (!c.all_empty()) {
        for_each_brick(src, c, bd_, sparse_ ? ids_.data() : nullptr, nr, key_ranges_.data(), [&](int i, const int b[3], int64_t count, const uint8_t *occ,
                                                            const Box &tight, double ms) {
            const int tid = omp_get_thread_num();
            t_class[tid] += ms;
            counts[i] = count;
            tight_[i] = tight;
            if (count == 0) return;
            int64_t cells = int64_t(std::min(C, n_[0] - b[0] * C)) * std::min(C, n_[1] - b[1] * C) *
                            std::min(C, n_[2] - b[2] * C);
            if (count == cells) { state_[i] = kFull; return; }
            auto t1 = Clock::now();
            state_[i] = kMixed;
            rows_[i].reset(new uint32_t[C * C]);
            uint32_t *masks = rows_[i].get();
            row_masks(occ, masks);
            svt_[i] = TablePool::get().take();
            build_svt(masks, svt_[i].get());
            slices_[i].reset(new SliceBox[3 * C]);
            build_slices(masks, slices_[i].get());
            t_svt[tid] += ms_since(t1);
        }, progress);
    }
    if (!keep_going(progress)) {
        TablePool::get().give(svt_);   // a throwing constructor runs no destructor
        throw Cancelled();
    }
    times.wall_ms = ms_since(t0);
    double tc = 0, ts = 0;
    for (int t = 0; t < threads; ++t) { tc += t_class[t]; ts += t_svt[t]; }
    // The pass is fused, so its wall time is split in proportion to the threads' time per phase.
    times.classify_ms = tc + ts > 0 ? times.wall_ms * tc / (tc + ts) : times.wall_ms;
    times.svt_ms = times.wall_ms - times.classify_ms;
    for (auto k : counts) total_ += k;
}

BrickSet::BrickSet(const VolumeView &vol, VoxelType type, const Classifier &c, std::vector<int32_t> key_ranges,
                   Progress *progress) {
    with_source(vol, type, [&](const auto &src) { build(src, c, std::move(key_ranges), progress); });
}

BrickSet::BrickSet(const BrickPool &pool, const Classifier &c, std::vector<int32_t> key_ranges, Progress *progress) {
    with_source(pool, [&](const auto &src) { build(src, c, std::move(key_ranges), progress); });
}

BrickSet::~BrickSet() { TablePool::get().give(svt_); }

template <class Src>
BuildTimes BrickSet::mask_of(const Src &src, const Classifier &c, uint8_t *out) {
    const int *n = src.n();
    int bd[3];
    for (int a = 0; a < 3; ++a) bd[a] = (n[a] + C - 1) / C;
    auto t0 = Clock::now();
    const size_t nx = n[0], ny = n[1];
    const int nb = bd[0] * bd[1] * bd[2];   // the mask is dense: its caller sized nz*ny*nx bytes
    std::vector<int32_t> ranges(2 * size_t(nb), -1);
    for_each_brick(src, c, bd, nullptr, nb, ranges.data(), [&](int, const int b[3], int64_t count, const uint8_t *occ, const Box &,
                                                  double) {
        if (count == 0) return;
        for (int z = 0; z < C && b[2] * C + z < n[2]; ++z)
            for (int y = 0; y < C && b[1] * C + y < n[1]; ++y) {
                const int w = std::min(C, n[0] - b[0] * C);
                std::copy(occ + (z * C + y) * C, occ + (z * C + y) * C + w,
                          out + (size_t(b[2] * C + z) * ny + (b[1] * C + y)) * nx + b[0] * C);
            }
    });
    BuildTimes t;
    t.wall_ms = t.classify_ms = ms_since(t0);
    return t;
}

BuildTimes BrickSet::mask(const VolumeView &vol, VoxelType type, const Classifier &c, uint8_t *out) {
    BuildTimes t;
    with_source(vol, type, [&](const auto &src) { t = mask_of(src, c, out); });
    return t;
}

BuildTimes BrickSet::mask(const BrickPool &pool, const Classifier &c, uint8_t *out) {
    BuildTimes t;
    with_source(pool, [&](const auto &src) { t = mask_of(src, c, out); });
    return t;
}

Box BrickSet::bounds() const {
    Box r = Box::empty();
    for (const auto &t : tight_) r.unite(t);
    return r;
}

size_t BrickSet::table_bytes() const {
    size_t bytes = state_.size() * (sizeof(uint8_t) + sizeof(Box) + 3 * sizeof(void *) + 2 * sizeof(int32_t)) +
                   ids_.size() * sizeof(int64_t) + where_.size() * sizeof(int32_t);
    for (const auto &s : svt_)
        if (s) bytes += sizeof(uint16_t) * C * C * C + sizeof(SliceBox) * 3 * C + sizeof(uint32_t) * C * C;
    return bytes;
}

int BrickSet::mixed_bricks() const { return int(std::count(state_.begin(), state_.end(), uint8_t(kMixed))); }
int BrickSet::full_bricks() const { return int(std::count(state_.begin(), state_.end(), uint8_t(kFull))); }

std::vector<int64_t> BrickSet::record_ids() const {
    if (sparse_) return ids_;
    std::vector<int64_t> ids(static_cast<size_t>(nb_));
    for (int64_t i = 0; i < nb_; ++i) ids[size_t(i)] = i;
    return ids;
}

int BrickSet::record_of(int bx, int by, int bz) const {
    const int64_t id = brick_id(bx, by, bz);
    if (!sparse_) return int(id);
    if (!where_.empty()) return where_[size_t(id)];
    auto it = std::lower_bound(ids_.begin(), ids_.end(), id);
    return it != ids_.end() && *it == id ? int(it - ids_.begin()) : -1;
}

void BrickSet::origin(int r, int o[3]) const {
    const int64_t id = sparse_ ? ids_[size_t(r)] : int64_t(r);
    o[0] = int(id % bd_[0]) * C;
    o[1] = int((id / bd_[0]) % bd_[1]) * C;
    o[2] = int(id / (int64_t(bd_[0]) * bd_[1])) * C;
}

template <class F>
void BrickSet::for_each_overlap(const Box &q, F &&f) const {
    int b0[3], b1[3];
    for (int a = 0; a < 3; ++a) { b0[a] = q.lo[a] / C; b1[a] = (q.hi[a] - 1) / C; }
    const int64_t span = int64_t(b1[0] - b0[0] + 1) * (b1[1] - b0[1] + 1) * (b1[2] - b0[2] + 1);
    if (sparse_ && span > int64_t(ids_.size())) {
        // A box wider than the records: visit the records (ascending ids keep the dense order).
        for (int r = 0; r < int(ids_.size()); ++r) {
            int o[3];
            origin(r, o);
            const int b[3] = {o[0] / C, o[1] / C, o[2] / C};
            if (b[0] < b0[0] || b[0] > b1[0] || b[1] < b0[1] || b[1] > b1[1] || b[2] < b0[2] || b[2] > b1[2]) continue;
            f(r, b);
        }
        return;
    }
    for (int bz = b0[2]; bz <= b1[2]; ++bz)
        for (int by = b0[1]; by <= b1[1]; ++by)
            for (int bx = b0[0]; bx <= b1[0]; ++bx) {
                const int r = record_of(bx, by, bz);
                const int b[3] = {bx, by, bz};
                if (r >= 0) f(r, b);
            }
}

int64_t BrickSet::count_in_brick(int b, const int lo[3], const int hi[3]) const {
    const uint16_t *s = svt_[b].get();
    auto at = [s](int x, int y, int z) -> int {
        return (x < 0 || y < 0 || z < 0) ? 0 : int(s[(z * C + y) * C + x]);
    };
    const int x0 = lo[0] - 1, y0 = lo[1] - 1, z0 = lo[2] - 1, x1 = hi[0] - 1, y1 = hi[1] - 1, z1 = hi[2] - 1;
    return at(x1, y1, z1) - at(x0, y1, z1) - at(x1, y0, z1) - at(x1, y1, z0) + at(x0, y0, z1) + at(x0, y1, z0) +
           at(x1, y0, z0) - at(x0, y0, z0);
}

Box BrickSet::tight_from_slices(int b, const Box &r, int a) const {
    int o[3];
    origin(b, o);
    const int u = a == 0 ? 1 : 0, v = a == 2 ? 1 : 2;  // the other two axes, ascending
    const SliceBox *sl = slices_[b].get() + a * C;
    Box out = Box::empty();
    for (int s = r.lo[a] - o[a]; s < r.hi[a] - o[a]; ++s) {
        const SliceBox &q = sl[s];
        if (q.lo[0] > q.hi[0]) continue;
        Box x;
        x.lo[a] = o[a] + s; x.hi[a] = o[a] + s + 1;
        x.lo[u] = o[u] + q.lo[0]; x.hi[u] = o[u] + q.hi[0] + 1;
        x.lo[v] = o[v] + q.lo[1]; x.hi[v] = o[v] + q.hi[1] + 1;
        out.unite(x);
    }
    return out;
}

Box BrickSet::tight_from_rows(int b, const Box &r) const {
    int o[3];
    origin(b, o);
    const int x0 = r.lo[0] - o[0], x1 = r.hi[0] - o[0];
    const uint32_t xm = (x1 - x0 == 32 ? 0xffffffffu : ((1u << (x1 - x0)) - 1u)) << x0;
    const uint32_t *m = rows_[b].get();
    uint32_t any = 0;
    int ylo = C, yhi = -1, zlo = C, zhi = -1;
    for (int z = r.lo[2] - o[2]; z < r.hi[2] - o[2]; ++z)
        for (int y = r.lo[1] - o[1]; y < r.hi[1] - o[1]; ++y) {
            const uint32_t v = m[z * C + y] & xm;
            if (!v) continue;
            any |= v;
            ylo = std::min(ylo, y); yhi = std::max(yhi, y);
            zlo = std::min(zlo, z); zhi = std::max(zhi, z);
        }
    if (!any) return Box::empty();
    Box out;
    out.lo[0] = o[0] + lowest(any); out.hi[0] = o[0] + highest(any) + 1;
    out.lo[1] = o[1] + ylo; out.hi[1] = o[1] + yhi + 1;
    out.lo[2] = o[2] + zlo; out.hi[2] = o[2] + zhi + 1;
    return out;
}

Box BrickSet::tight_in_brick(int b, const Box &r) const {
    int o[3];
    origin(b, o);
    int lo[3], hi[3];
    for (int a = 0; a < 3; ++a) { lo[a] = r.lo[a] - o[a]; hi[a] = r.hi[a] - o[a]; }
    if (count_in_brick(b, lo, hi) == 0) return Box::empty();
    // Halving searches for each face; each axis narrows the box the next one searches.
    for (int a = 0; a < 3; ++a) {
        int l = lo[a], h = hi[a] - 1;
        while (l < h) {
            int mid = (l + h) / 2;
            int qlo[3] = {lo[0], lo[1], lo[2]}, qhi[3] = {hi[0], hi[1], hi[2]};
            qhi[a] = mid + 1;
            if (count_in_brick(b, qlo, qhi) > 0) h = mid; else l = mid + 1;
        }
        const int first = l;
        l = first; h = hi[a] - 1;
        while (l < h) {
            int mid = (l + h + 1) / 2;
            int qlo[3] = {lo[0], lo[1], lo[2]}, qhi[3] = {hi[0], hi[1], hi[2]};
            qlo[a] = mid;
            if (count_in_brick(b, qlo, qhi) > 0) l = mid; else h = mid - 1;
        }
        lo[a] = first;
        hi[a] = l + 1;
    }
    Box out;
    for (int a = 0; a < 3; ++a) { out.lo[a] = lo[a] + o[a]; out.hi[a] = hi[a] + o[a]; }
    return out;
}

namespace {
inline bool same(const Box &a, const Box &b) {
    for (int i = 0; i < 3; ++i)
        if (a.lo[i] != b.lo[i] || a.hi[i] != b.hi[i]) return false;
    return true;
}
}  // namespace

int64_t BrickSet::count(const Box &q0) const {
    Box vol;
    for (int a = 0; a < 3; ++a) vol.hi[a] = n_[a];
    Box q = q0.intersect(vol);
    if (q.is_empty()) return 0;
    int64_t total = 0;
    for_each_overlap(q, [&](int b, const int bc[3]) {
        Box r = q.intersect(tight_[b]);
        if (r.is_empty()) return;
        if (state_[b] == kFull) { total += r.volume(); return; }
        int lo[3], hi[3];
        for (int a = 0; a < 3; ++a) { lo[a] = r.lo[a] - bc[a] * C; hi[a] = r.hi[a] - bc[a] * C; }
        total += count_in_brick(b, lo, hi);
    });
    return total;
}

Box BrickSet::tight(const Box &q0) const {
    Box vol;
    for (int a = 0; a < 3; ++a) vol.hi[a] = n_[a];
    Box q = q0.intersect(vol), out = Box::empty();
    if (q.is_empty()) return out;
    for_each_overlap(q, [&](int b, const int *) {
        Box r = q.intersect(tight_[b]);
        if (r.is_empty()) return;
        // A full brick's cells are all non-empty, and a box holding the brick's whole
        // tight box needs no search.
        if (state_[b] == kFull || same(r, tight_[b])) { out.unite(r); return; }
        const Box &t = tight_[b];
        int cut = -1, cuts = 0;
        for (int a = 0; a < 3; ++a)
            if (r.lo[a] != t.lo[a] || r.hi[a] != t.hi[a]) { cut = a; ++cuts; }
        if (cuts == 1) out.unite(tight_from_slices(b, r, cut));
        else if (r.extent(1) * r.extent(2) <= kRowScan) out.unite(tight_from_rows(b, r));
        else out.unite(tight_in_brick(b, r));
    });
    return out;
}

namespace {
Box box_from(const std::array<int, 6> &v) {
    Box b;
    for (int a = 0; a < 3; ++a) { b.lo[a] = v[a]; b.hi[a] = v[a + 3]; }
    return b;
}
std::array<int, 6> to_array(const Box &b) {
    if (b.is_empty()) return {0, 0, 0, 0, 0, 0};
    return {b.lo[0], b.lo[1], b.lo[2], b.hi[0], b.hi[1], b.hi[2]};
}
}  // namespace

void export_svt(nb::module_ &m) {
    nb::class_<BrickSet>(m, "BrickSet", "Partial SVTs (32^3 bricks of 16-bit counts) of a volume under a TF.")
        .def("__init__",
             [](BrickSet *self, VolumeArray vol, const Classifier &c,
                std::optional<nb::ndarray<const int32_t, nb::ndim<2>, nb::c_contig, nb::device::cpu>> ranges,
                Progress *progress) {
                 VoxelType t = voxel_type(vol);
                 if (t != c.type()) throw std::invalid_argument("classifier was made for another voxel type");
                 VolumeView v = view_of(vol);
                 std::vector<int32_t> kr;
                 if (ranges) kr.assign(ranges->data(), ranges->data() + ranges->size());
                 nb::gil_scoped_release release;
                 new (self) BrickSet(v, t, c, std::move(kr), progress);
             },
             nb::arg("volume"), nb::arg("classifier"), nb::arg("key_ranges") = nb::none(),
             nb::arg("progress").none() = nb::none(),
             "key_ranges: the key_ranges of an earlier BrickSet of the same volume (skips empty bricks unread)")
        .def("__init__",
             [](BrickSet *self, const BrickPool &pool, const Classifier &c,
                std::optional<nb::ndarray<const int32_t, nb::ndim<2>, nb::c_contig, nb::device::cpu>> ranges,
                Progress *progress) {
                 if (pool.type() != c.type()) throw std::invalid_argument("classifier was made for another voxel type");
                 std::vector<int32_t> kr;
                 if (ranges) kr.assign(ranges->data(), ranges->data() + ranges->size());
                 nb::gil_scoped_release release;
                 new (self) BrickSet(pool, c, std::move(kr), progress);
             },
             nb::arg("volume"), nb::arg("classifier"), nb::arg("key_ranges") = nb::none(),
             nb::arg("progress").none() = nb::none(),
             "The same BrickSet from a BrickPool of the volume (bit for bit equal to the dense build)")
        .def("key_ranges",
                     [](const BrickSet &b) {
                         std::vector<int32_t> r = b.key_ranges();
                         size_t k = r.size() / 2;
                         return to_numpy(std::move(r), {k, 2});
                     },
                     "int32 (records, 2): min and max value key over each record's apron (-1: not read)")
        .def_prop_ro("dims", [](const BrickSet &b) { return std::array<int, 3>{b.dims()[0], b.dims()[1], b.dims()[2]}; })
        .def_prop_ro("total", &BrickSet::total, "non-empty voxel cells")
        .def_prop_ro("bricks", &BrickSet::bricks, "32^3 bricks of the box")
        .def_prop_ro("records", &BrickSet::records, "bricks kept: all, or from a pool those near stored voxels")
        .def("record_ids", [](const BrickSet &b) {
                 std::vector<int64_t> ids = b.record_ids();
                 size_t k = ids.size();
                 return to_numpy(std::move(ids), {k});
             }, "int64 (records,): the records' brick ids (x fastest), ascending; key_ranges' rows follow them")
        .def_prop_ro("mixed_bricks", &BrickSet::mixed_bricks)
        .def_prop_ro("full_bricks", &BrickSet::full_bricks)
        .def_prop_ro("table_bytes", &BrickSet::table_bytes)
        .def_prop_ro("classify_ms", [](const BrickSet &b) { return b.times.classify_ms; })
        .def_prop_ro("svt_ms", [](const BrickSet &b) { return b.times.svt_ms; })
        .def("bounds", [](const BrickSet &b) { return to_array(b.bounds()); },
             "tight box [x0,y0,z0,x1,y1,z1] of all non-empty cells (zeros if none)")
        .def("count", [](const BrickSet &b, std::array<int, 6> q) { return b.count(box_from(q)); }, nb::arg("box"))
        .def("tight", [](const BrickSet &b, std::array<int, 6> q) { return to_array(b.tight(box_from(q))); },
             nb::arg("box"), "tight box of the non-empty cells in box (zeros if none)");

    m.def("voxel_cell_mask",
          [](VolumeArray vol, const Classifier &c) {
              VoxelType t = voxel_type(vol);
              if (t != c.type()) throw std::invalid_argument("classifier was made for another voxel type");
              VolumeView v = view_of(vol);
              std::vector<uint8_t> out(size_t(v.n[0]) * v.n[1] * v.n[2], 0);
              {
                  nb::gil_scoped_release release;
                  if (!c.all_empty()) BrickSet::mask(v, t, c, out.data());
              }
              return to_numpy(std::move(out), {size_t(v.n[2]), size_t(v.n[1]), size_t(v.n[0])});
          },
          nb::arg("volume"), nb::arg("classifier"), "uint8 (nz, ny, nx): 1 for every non-empty voxel cell");
    m.def("voxel_cell_mask",
          [](const BrickPool &pool, const Classifier &c) {
              if (pool.type() != c.type()) throw std::invalid_argument("classifier was made for another voxel type");
              const int *n = pool.dims();
              std::vector<uint8_t> out(size_t(n[0]) * n[1] * n[2], 0);
              {
                  nb::gil_scoped_release release;
                  if (!c.all_empty()) BrickSet::mask(pool, c, out.data());
              }
              return to_numpy(std::move(out), {size_t(n[2]), size_t(n[1]), size_t(n[0])});
          },
          nb::arg("volume"), nb::arg("classifier"), "the same mask from a BrickPool of the volume");
}

}  // namespace hyvol
