#include "pool_records.h"
#include "bindings.h"
#include "ndarray_out.h"

namespace nb = nanobind;

namespace hyvol {

PoolRecords build_records(const BrickPool &pool) {
    PoolRecords r;
    const BrickTable &t = pool.table();
    const std::vector<int64_t> ids = t.with_halo(r.halo);
    r.stored = ids.size() - r.halo;
    r.table.size_for(t.n);
    r.table.fill(ids);
    const size_t n = ids.size();
    r.mask.assign(n, 0);
    r.base.assign(8 * n, 0);
    pool.visit([&](const auto &p) {
#pragma omp parallel for schedule(static)
        for (long i = 0; i < long(n); ++i) {
            const int32_t *c = &r.table.coords[3 * i];
            uint64_t m = 0;
            for (int d = 0; d < 8; ++d) {
                const int bx = c[0] + (d & 1), by = c[1] + (d >> 1 & 1), bz = c[2] + (d >> 2);
                if (bx >= t.bricks[0] || by >= t.bricks[1] || bz >= t.bricks[2]) continue;
                const int32_t s = t.slot(bx, by, bz);
                if (s < 0) continue;
                m |= uint64_t(p.mask[size_t(s)]) << (8 * d);
                r.base[8 * size_t(i) + d] = p.base[size_t(s)];
            }
            r.mask[size_t(i)] = m;
        }
    });
    r.table.coords.clear();  // the records need no coordinates once built
    return r;
}

void export_pool_records(nb::module_ &m) {
    m.def("pool_records",
          [](const BrickPool &pool) {
              PoolRecords r;
              {
                  nb::gil_scoped_release release;
                  r = build_records(pool);
              }
              const BrickTable &t = r.table;
              const size_t n = r.mask.size();
              nb::dict d;
              d["top"] = to_numpy(std::vector<int32_t>(t.top), {size_t(t.regions[2]), size_t(t.regions[1]), size_t(t.regions[0])});
              d["sub"] = to_numpy(std::vector<int32_t>(t.sub), {t.sub.size()});
              d["shift"] = t.shift;
              d["mask"] = to_numpy(std::move(r.mask), {n});
              d["base"] = to_numpy(std::move(r.base), {n, size_t(8)});
              d["stored"] = r.stored;
              d["halo"] = r.halo;
              return d;
          },
          nb::arg("pool"),
          "The pool's lookup as one record per brick a trilinear footprint's lower corner can lie in "
          "(stored bricks and their background -x/-y/-z neighbours), for a sampler that reads one record "
          "per sample: dict of top and sub (the pool's two-level table holding record indices, -1 where "
          "all is background), shift, mask (uint64 per record: byte d is the kept-sub-brick mask of the "
          "brick's neighbour d, bit 0 +x, bit 1 +y, bit 2 +z; 0 for background), base (per record, the "
          "8 neighbours' first sub-brick in the payload), stored and halo (records of each kind).");
}

}  // namespace hyvol
