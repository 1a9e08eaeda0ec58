#include "pool_atlas.h"
#include "bindings.h"
#include "ndarray_out.h"
#include <nanobind/stl/string.h>
#include <cmath>
#include <limits>
#include <string>

namespace nb = nanobind;

namespace hyvol {

namespace {

// The tiles of t^3 bricks that get a slot, and how the slots are laid out.
struct TilePlan {
    int t = 1;
    int n[3] = {1, 1, 1};       // tiles per axis
    std::vector<int64_t> ids;   // slotted tiles, ascending (z slowest); slot i + 1 holds ids[i]
    size_t stored = 0, halo = 0;
    int slots[3] = {1, 1, 1};
    bool fits = false;

    int side() const { return kPoolBrick * t + 1; }
    int64_t id(int x, int y, int z) const { return (int64_t(z) * n[1] + y) * n[0] + x; }
    void coords(int64_t id, int c[3]) const {
        c[0] = int(id % n[0]);
        c[1] = int(id / n[0] % n[1]);
        c[2] = int(id / (int64_t(n[0]) * n[1]));
    }
    size_t texels() const { return size_t(slots[0]) * slots[1] * slots[2] * side() * side() * side(); }
};

// The slots per axis for k slots: about the fewest in all (within 1/256 of them), of those the
// most even, each axis within the texture's size and the packed fields (11 bits for x and y, 10
// for z). False where none fit.
bool lay_out(size_t k, int side, int out[3]) {
    const int max_xy = std::min(kAtlasMaxTexels / side, 2047), max_z = std::min(kAtlasMaxTexels / side, 1023);
    auto shape = [&](int z, int xyz[3]) {
        const size_t layer = (k + z - 1) / z;
        const int x = std::clamp(int(std::ceil(std::sqrt(double(layer)))), 1, max_xy);
        const size_t y = (layer + x - 1) / x;
        xyz[0] = x, xyz[1] = int(std::min(y, size_t(max_xy) + 1)), xyz[2] = z;
        return y > size_t(max_xy) ? std::numeric_limits<size_t>::max() : size_t(x) * y * z;
    };
    size_t best = std::numeric_limits<size_t>::max();
    int s[3];
    for (int z = 1; z <= max_z; ++z) best = std::min(best, shape(z, s));
    if (best == std::numeric_limits<size_t>::max()) return false;
    int edge = std::numeric_limits<int>::max();
    for (int z = 1; z <= max_z; ++z)
        if (shape(z, s) <= best + best / 256 && std::max({s[0], s[1], s[2]}) < edge) {
            edge = std::max({s[0], s[1], s[2]});
            std::copy(s, s + 3, out);
        }
    return true;
}

// Whether the slot of tile `c` (its voxels and +x/+y/+z apron, edge-clamped) holds a voxel
// other than the background.
template <class W>
bool holds_data(const W &win, const TilePlan &p, const int c[3], typename W::Scratch &s,
                std::vector<typename W::Value> &buf) {
    const int S = p.side(), lo[3] = {c[0] * (S - 1), c[1] * (S - 1), c[2] * (S - 1)}, w[3] = {S, S, S};
    buf.resize(size_t(S) * S * S);
    if (!win.gather(lo, w, s, buf.data())) return false;
    return std::any_of(buf.begin(), buf.end(), [&](auto v) { return v != win.background; });
}

template <class W>
TilePlan plan(const BrickTable &t, const W &win, int tile) {
    TilePlan p;
    p.t = tile;
    for (int a = 0; a < 3; ++a) p.n[a] = (t.bricks[a] + tile - 1) / tile;
    std::vector<int64_t> stored;
    stored.reserve(t.coords.size() / 3);
    for (size_t i = 0; i < t.coords.size(); i += 3)
        stored.push_back(p.id(t.coords[i] / tile, t.coords[i + 1] / tile, t.coords[i + 2] / tile));
    std::sort(stored.begin(), stored.end());
    stored.erase(std::unique(stored.begin(), stored.end()), stored.end());
    std::vector<int64_t> near;  // background tiles a stored tile's voxels can reach through an apron
    for (int64_t id : stored) {
        int c[3];
        p.coords(id, c);
        for (int d = 1; d < 8; ++d) {
            const int x = c[0] - (d & 1), y = c[1] - (d >> 1 & 1), z = c[2] - (d >> 2);
            if (x < 0 || y < 0 || z < 0) continue;
            const int64_t n = p.id(x, y, z);
            if (!std::binary_search(stored.begin(), stored.end(), n)) near.push_back(n);
        }
    }
    std::sort(near.begin(), near.end());
    near.erase(std::unique(near.begin(), near.end()), near.end());
    std::vector<char> keep(near.size());
#pragma omp parallel
    {
        typename W::Scratch s;
        std::vector<typename W::Value> buf;
#pragma omp for schedule(dynamic, 64)
        for (long i = 0; i < long(near.size()); ++i) {
            int c[3];
            p.coords(near[size_t(i)], c);
            keep[size_t(i)] = holds_data(win, p, c, s, buf);
        }
    }
    std::vector<int64_t> halo;
    for (size_t i = 0; i < near.size(); ++i)
        if (keep[i]) halo.push_back(near[i]);
    p.stored = stored.size();
    p.halo = halo.size();
    p.ids.resize(stored.size() + halo.size());
    std::merge(stored.begin(), stored.end(), halo.begin(), halo.end(), p.ids.begin());  // disjoint, both sorted
    p.fits = lay_out(p.ids.size() + 1, p.side(), p.slots);
    return p;
}

}  // namespace

PoolAtlas build_atlas(const BrickPool &pool, int tile) {
    if (tile < 0 || tile > kAtlasMaxTile) throw std::invalid_argument("tile must be 0 (either), 1 or 2");
    const BrickTable &t = pool.table();
    TilePlan p = pool.with_windows([&](const auto &win) {
        if (tile) return plan(t, win, tile);
        TilePlan one = plan(t, win, 1), two = plan(t, win, 2);
        return two.fits && (!one.fits || two.texels() < one.texels()) ? two : one;
    });
    if (!p.fits)
        throw std::invalid_argument(std::to_string(t.coords.size() / 3) + " bricks do not fit one 3-D texture (" +
                                    std::to_string(p.ids.size()) + " slots of " + std::to_string(p.side()) +
                                    "^3 texels needed)");
    PoolAtlas a;
    a.tile = p.t;
    a.stored = p.stored;
    a.halo = p.halo;
    for (int k = 0; k < 3; ++k) a.slots[k] = p.slots[k];
    const size_t layer = size_t(p.slots[0]) * p.slots[1];
    std::vector<uint32_t> where(p.ids.size());  // packed slot position of tile ids[i]
    for (size_t i = 0; i < p.ids.size(); ++i) {
        const size_t q = i + 1;  // slot 0: background
        where[i] = PoolAtlas::pack(int(q % p.slots[0]), int(q / p.slots[0] % p.slots[1]), int(q / layer));
    }
    // Every brick of a slotted tile reads its tile's slot.
    std::vector<std::pair<int64_t, uint32_t>> bricks;
    bricks.reserve(p.ids.size() * size_t(p.t * p.t * p.t));
    for (size_t i = 0; i < p.ids.size(); ++i) {
        int c[3];
        p.coords(p.ids[i], c);
        for (int z = c[2] * p.t; z < std::min((c[2] + 1) * p.t, t.bricks[2]); ++z)
            for (int y = c[1] * p.t; y < std::min((c[1] + 1) * p.t, t.bricks[1]); ++y)
                for (int x = c[0] * p.t; x < std::min((c[0] + 1) * p.t, t.bricks[0]); ++x)
                    bricks.emplace_back(t.brick_id(x, y, z), where[i]);
    }
    std::sort(bricks.begin(), bricks.end());
    std::vector<int64_t> ids(bricks.size());
    for (size_t i = 0; i < bricks.size(); ++i) ids[i] = bricks[i].first;
    a.table.size_for(t.n);
    a.table.fill(ids);  // sub: index into ids per brick of a slotted tile, -1 elsewhere
    for (int32_t &e : a.table.sub) e = int32_t(e < 0 ? PoolAtlas::pack(0, 0, 0) : bricks[size_t(e)].second);

    const int S = a.side(), X = a.dim(0), Y = a.dim(1), Z = a.dim(2);
    a.voxels = pool.with_windows([&](const auto &win) -> BrickPool::Payload {
        using T = typename std::decay_t<decltype(win)>::Value;
        BrickPayload<T> out;
        out.background = win.background;
        out.voxels.assign(size_t(X) * Y * Z, win.background);
#pragma omp parallel
        {
            typename std::decay_t<decltype(win)>::Scratch scratch;
            std::vector<T> slot(size_t(S) * S * S);
            const int w[3] = {S, S, S};
#pragma omp for schedule(dynamic, 64)
            for (long i = 0; i < long(p.ids.size()); ++i) {
                int c[3];
                p.coords(p.ids[size_t(i)], c);
                const int lo[3] = {c[0] * (S - 1), c[1] * (S - 1), c[2] * (S - 1)};
                if (!win.gather(lo, w, scratch, slot.data())) continue;  // cannot happen for a slotted tile
                const uint32_t u = where[size_t(i)];
                const size_t ox = size_t(u & 2047u) * S, oy = size_t(u >> 11 & 2047u) * S, oz = size_t(u >> 22) * S;
                for (int zz = 0; zz < S; ++zz)
                    for (int yy = 0; yy < S; ++yy)
                        std::copy(slot.data() + (size_t(zz) * S + yy) * S, slot.data() + (size_t(zz) * S + yy + 1) * S,
                                  out.voxels.data() + ((oz + zz) * Y + oy + yy) * X + ox);
            }
        }
        return out;
    });
    return a;
}

void export_pool_atlas(nb::module_ &m) {
    m.def("pool_atlas",
          [](const BrickPool &pool, int tile) {
              if (tile < 0 || tile > kAtlasMaxTile) throw nb::value_error("tile must be 0 (either), 1 or 2");
              PoolAtlas a;
              {
                  nb::gil_scoped_release release;
                  a = build_atlas(pool, tile);
              }
              const BrickTable &t = a.table;
              nb::dict d;
              d["top"] = to_numpy(std::vector<int32_t>(t.top), {size_t(t.regions[2]), size_t(t.regions[1]), size_t(t.regions[0])});
              d["sub"] = to_numpy(std::vector<int32_t>(t.sub), {t.sub.size()});
              d["shift"] = t.shift;
              d["tile"] = a.tile;
              d["slots"] = nb::make_tuple(a.slots[0], a.slots[1], a.slots[2]);
              d["stored"] = a.stored;
              d["halo"] = a.halo;
              std::visit([&](auto &p) {
                  d["voxels"] = to_numpy(std::move(p.voxels), {size_t(a.dim(2)), size_t(a.dim(1)), size_t(a.dim(0))});
              }, a.voxels);
              return d;
          },
          nb::arg("pool"), nb::arg("tile") = 0,
          "The pool as a 3-D texture atlas for the hardware filter: the volume in tiles of tile^3 bricks, each "
          "slotted tile a slot of s^3 texels, s = 8 tile + 1 (its voxels and a +x/+y/+z apron). dict of voxels "
          "(s sz, s sy, s sx), top and sub (the pool's two-level table, per brick its tile's packed slot "
          "position sx | sy << 11 | sz << 22; a top of -1 means slot 0, all background), shift, tile, slots "
          "(sx, sy, sz), stored and halo (slots of tiles holding stored bricks, and of background tiles whose "
          "apron holds data). tile: 1 or 2, or 0 for the one whose atlas holds fewer texels.");
}

}  // namespace hyvol
