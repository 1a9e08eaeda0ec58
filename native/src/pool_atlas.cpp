#include "pool_atlas.h"
#include "bindings.h"
#include "ndarray_out.h"
#include <nanobind/stl/string.h>
#include <cmath>
#include <string>

namespace nb = nanobind;

namespace hyvol {

namespace {

constexpr int S = kAtlasSlot;
constexpr int kMaxSlotsXY = kAtlasMaxTexels / S;            // 1820: fits the 11-bit fields
constexpr int kMaxSlotsZ = std::min(kMaxSlotsXY, 1023);     // the 10-bit field

}  // namespace

PoolAtlas build_atlas(const BrickPool &pool, int group) {
    PoolAtlas a;
    const BrickTable &t = pool.table();
    std::vector<int64_t> ids = t.with_halo(a.halo);
    a.stored = ids.size() - a.halo;
    a.table.size_for(t.n);
    a.table.fill(ids);  // sub: index into ids per slotted brick, -1 elsewhere; coords per index
    // Slots go to aligned groups of group^3 bricks, each brick at its place in its group's
    // block of slots, so bricks next to each other in the volume are next to each other in
    // the atlas (a warp whose samples straddle them reads neighbouring texels). Group 0 of the
    // atlas holds the background slot.
    const int g = std::max(1, group);
    std::vector<int64_t> gid(ids.size());
    const int gd[3] = {(t.bricks[0] + g - 1) / g, (t.bricks[1] + g - 1) / g, (t.bricks[2] + g - 1) / g};
    for (size_t i = 0; i < ids.size(); ++i) {
        const int32_t *c = &a.table.coords[3 * i];
        gid[i] = (int64_t(c[2] / g) * gd[1] + c[1] / g) * gd[0] + c[0] / g;
    }
    std::vector<int64_t> groups(gid);
    std::sort(groups.begin(), groups.end());
    groups.erase(std::unique(groups.begin(), groups.end()), groups.end());
    const size_t n = groups.size() + 1;  // group 0: background
    const int max_xy = kMaxSlotsXY / g, max_z = kMaxSlotsZ / g;
    int gs[3];
    gs[0] = std::clamp(int(std::ceil(std::cbrt(double(n)))), 1, max_xy);
    gs[1] = std::clamp(int(std::ceil(std::sqrt(double((n + gs[0] - 1) / gs[0])))), 1, max_xy);
    const size_t layer = size_t(gs[0]) * gs[1];
    const size_t z = (n + layer - 1) / layer;
    if (z > size_t(max_z))
        throw std::invalid_argument(std::to_string(ids.size()) + " bricks do not fit one 3-D texture (at most " +
                                    std::to_string(layer * max_z * g * g * g - 1) + ")");
    gs[2] = int(z);
    for (int k = 0; k < 3; ++k) a.slots[k] = gs[k] * g;
    std::vector<int32_t> where(ids.size());  // packed slot position of ids[i]
    for (size_t i = 0; i < ids.size(); ++i) {
        const size_t q = size_t(std::lower_bound(groups.begin(), groups.end(), gid[i]) - groups.begin()) + 1;
        const int32_t *c = &a.table.coords[3 * i];
        where[i] = int32_t(PoolAtlas::pack(int(q % gs[0]) * g + c[0] % g, int(q / gs[0] % gs[1]) * g + c[1] % g,
                                           int(q / layer) * g + c[2] % g));
    }
    for (int32_t &e : a.table.sub) e = e < 0 ? int32_t(PoolAtlas::pack(0, 0, 0)) : where[size_t(e)];

    const int X = a.dim(0), Y = a.dim(1), Z = a.dim(2);
    a.voxels = pool.with_windows([&](const auto &win) -> BrickPool::Payload {
        using T = typename std::decay_t<decltype(win)>::Value;
        BrickPayload<T> out;
        out.background = win.background;
        out.voxels.assign(size_t(X) * Y * Z, win.background);
#pragma omp parallel
        {
            typename std::decay_t<decltype(win)>::Scratch scratch;
            T brick[S * S * S];
            const int w[3] = {S, S, S};
#pragma omp for schedule(dynamic, 64)
            for (long i = 0; i < long(ids.size()); ++i) {
                const int32_t *c = &a.table.coords[3 * i];
                const int lo[3] = {c[0] * kPoolBrick, c[1] * kPoolBrick, c[2] * kPoolBrick};
                if (!win.gather(lo, w, scratch, brick)) continue;  // cannot happen for a slotted brick
                const uint32_t w = uint32_t(where[size_t(i)]);
                const size_t ox = size_t(w & 2047u) * S, oy = size_t(w >> 11 & 2047u) * S, oz = size_t(w >> 22) * S;
                for (int zz = 0; zz < S; ++zz)
                    for (int yy = 0; yy < S; ++yy)
                        std::copy(brick + (zz * S + yy) * S, brick + (zz * S + yy + 1) * S,
                                  out.voxels.data() + ((oz + zz) * Y + oy + yy) * X + ox);
            }
        }
        return out;
    });
    return a;
}

void export_pool_atlas(nb::module_ &m) {
    m.def("pool_atlas",
          [](const BrickPool &pool, int group) {
              if (group < 1 || group > 8) throw nb::value_error("group must be 1 to 8");
              PoolAtlas a;
              {
                  nb::gil_scoped_release release;
                  a = build_atlas(pool, group);
              }
              const BrickTable &t = a.table;
              nb::dict d;
              d["top"] = to_numpy(std::vector<int32_t>(t.top), {size_t(t.regions[2]), size_t(t.regions[1]), size_t(t.regions[0])});
              d["sub"] = to_numpy(std::vector<int32_t>(t.sub), {t.sub.size()});
              d["shift"] = t.shift;
              d["slots"] = nb::make_tuple(a.slots[0], a.slots[1], a.slots[2]);
              d["stored"] = a.stored;
              d["halo"] = a.halo;
              std::visit([&](auto &p) {
                  d["voxels"] = to_numpy(std::move(p.voxels), {size_t(a.dim(2)), size_t(a.dim(1)), size_t(a.dim(0))});
              }, a.voxels);
              return d;
          },
          nb::arg("pool"), nb::arg("group") = 1,
          "The pool as a 3-D texture atlas of 9^3 slots (8^3 voxels + a +x/+y/+z apron), for the hardware "
          "filter: dict of voxels (9 sz, 9 sy, 9 sx), top and sub (the pool's two-level table holding packed "
          "slot positions sx | sy << 11 | sz << 22; a top of -1 means slot 0, all background), shift, "
          "slots (sx, sy, sz), stored and halo (slots of stored bricks, and of background bricks next to them). "
          "group: slots go to aligned blocks of group^3 bricks, each brick at its place in its block.");
}

}  // namespace hyvol
