// Voxel kernel of the generated volumes (hyvol.generate): balls and tubes with a falling
// profile, defined in continuous [0,1]^3 scene coordinates and sampled at voxel centres,
// so every resolution shows the same scene. The catalogue of primitives is made in numpy;
// this file only turns it into voxels, fast enough for 2048^3 on a multi-core host.
#include "bindings.h"
#include "ndarray_out.h"

#include <nanobind/ndarray.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <vector>

#include <omp.h>

namespace nb = nanobind;

namespace hyvol {
namespace {

// Columns of the catalogue arrays (float32, one row per primitive).
constexpr int kBallCols = 7;   // cx, cy, cz, radius, peak, core, tail
constexpr int kTubeCols = 10;  // ax, ay, az, bx, by, bz, radius, peak, core, tail

struct Prim {
    float a[3], b[3];  // centre (ball: a == b) or segment end points, scene units
    float radius;      // the value reaches `edge` at this distance
    float peak;        // value at distance 0
    float inv_core2;   // 1 / core^2, core in units of radius: how sharp the cusp is
    float tail;        // faint outskirts reach 0 at (1 + tail) * radius
    bool ball;
    float reach() const { return radius * (1.0f + tail); }
};

// Value at relative distance s = d / radius. Inside (s < 1) it falls from `peak` to just
// above `edge`; the tail falls from edge - 1 to 0, so a TF whose alpha is zero up to
// edge - 1 sees exactly the balls and tubes of radius `radius`.
inline float profile(float s2, const Prim &p, float edge) {
    if (s2 < 1.0f) {
        float w = (1.0f - s2) * (1.0f - s2) / (1.0f + s2 * p.inv_core2);
        return edge + (p.peak - edge) * w;
    }
    if (p.tail <= 0.0f) return 0.0f;
    float s = std::sqrt(s2), t = (1.0f + p.tail - s) / p.tail;
    return t > 0.0f ? (edge - 1.0f) * t * t : 0.0f;
}

// Squared distance from q to segment [a, b].
inline float seg_dist2(const float q[3], const float a[3], const float b[3]) {
    float ab[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
    float aq[3] = {q[0] - a[0], q[1] - a[1], q[2] - a[2]};
    float len2 = ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2];
    float t = len2 > 0.0f ? (aq[0] * ab[0] + aq[1] * ab[1] + aq[2] * ab[2]) / len2 : 0.0f;
    t = std::min(1.0f, std::max(0.0f, t));
    float d[3] = {aq[0] - t * ab[0], aq[1] - t * ab[1], aq[2] - t * ab[2]};
    return d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
}

using Floats = nb::ndarray<const float, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using Voxels = nb::ndarray<uint8_t, nb::ndim<3>, nb::c_contig, nb::device::cpu>;

std::vector<Prim> read_prims(const Floats &balls, const Floats &tubes) {
    if (balls.shape(1) != kBallCols) throw std::invalid_argument("balls must have 7 columns");
    if (tubes.shape(1) != kTubeCols) throw std::invalid_argument("tubes must have 10 columns");
    std::vector<Prim> prims;
    prims.reserve(balls.shape(0) + tubes.shape(0));
    auto core = [](float c) { return 1.0f / std::max(c * c, 1e-12f); };
    for (size_t i = 0; i < balls.shape(0); ++i) {
        const float *r = balls.data() + i * kBallCols;
        prims.push_back({{r[0], r[1], r[2]}, {r[0], r[1], r[2]}, r[3], r[4], core(r[5]), r[6], true});
    }
    for (size_t i = 0; i < tubes.shape(0); ++i) {
        const float *r = tubes.data() + i * kTubeCols;
        prims.push_back({{r[0], r[1], r[2]}, {r[3], r[4], r[5]}, r[6], r[7], core(r[8]), r[9], false});
    }
    for (const Prim &p : prims)
        if (!(p.radius > 0.0f) || !(p.tail >= 0.0f)) throw std::invalid_argument("radius must be > 0, tail >= 0");
    return prims;
}

// Uniform bins over the whole volume in voxel index space; each bin lists the primitives
// whose reach can touch it, so a voxel only visits nearby primitives.
struct Bins {
    int64_t size[3], count[3];
    std::vector<int64_t> start;   // CSR offsets, one per bin + 1
    std::vector<int32_t> items;

    int64_t index(int64_t bx, int64_t by, int64_t bz) const { return (bz * count[1] + by) * count[0] + bx; }
};

Bins make_bins(const std::vector<Prim> &prims, const int64_t dims[3]) {
    Bins bins;
    for (int a = 0; a < 3; ++a) {
        // About 64 bins per axis, never fewer than 8 voxels each, so empty bins become one
        // memset and busy bins hold a handful of primitives.
        bins.size[a] = std::max<int64_t>(8, (dims[a] + 63) / 64);
        bins.count[a] = (dims[a] + bins.size[a] - 1) / bins.size[a];
    }
    const int64_t total = bins.count[0] * bins.count[1] * bins.count[2];
    std::vector<std::vector<int64_t>> touched(prims.size());
    // A bin is touched when its centre lies within reach + its half diagonal of the primitive.
    #pragma omp parallel for schedule(dynamic, 4)
    for (int64_t pi = 0; pi < (int64_t)prims.size(); ++pi) {
        const Prim &p = prims[pi];
        float reach = p.reach();
        int64_t lo[3], hi[3];
        float half_diag2 = 0.0f;
        for (int a = 0; a < 3; ++a) {
            float mn = std::min(p.a[a], p.b[a]) - reach, mx = std::max(p.a[a], p.b[a]) + reach;
            lo[a] = std::max<int64_t>(0, (int64_t)std::floor(mn * dims[a] / bins.size[a]));
            hi[a] = std::min<int64_t>(bins.count[a] - 1, (int64_t)std::floor(mx * dims[a] / bins.size[a]));
            float h = 0.5f * bins.size[a] / dims[a];
            half_diag2 += h * h;
        }
        float lim = reach + std::sqrt(half_diag2);
        for (int64_t bz = lo[2]; bz <= hi[2]; ++bz)
            for (int64_t by = lo[1]; by <= hi[1]; ++by)
                for (int64_t bx = lo[0]; bx <= hi[0]; ++bx) {
                    int64_t b[3] = {bx, by, bz};
                    float c[3];
                    for (int a = 0; a < 3; ++a) c[a] = (b[a] + 0.5f) * bins.size[a] / dims[a];
                    if (seg_dist2(c, p.a, p.b) <= lim * lim) touched[pi].push_back(bins.index(bx, by, bz));
                }
    }
    bins.start.assign(total + 1, 0);
    for (const auto &t : touched)
        for (int64_t b : t) ++bins.start[b + 1];
    for (int64_t b = 0; b < total; ++b) bins.start[b + 1] += bins.start[b];
    bins.items.resize(bins.start[total]);
    std::vector<int64_t> fill(bins.start.begin(), bins.start.end() - 1);
    for (size_t pi = 0; pi < prims.size(); ++pi)  // primitive order within a bin: ascending
        for (int64_t b : touched[pi]) bins.items[fill[b]++] = (int32_t)pi;
    return bins;
}

// Fills data, the z-slab [z0, z0 + nzs) of a volume of (nx, ny, nz_total) voxels.
void fill_slab(uint8_t *data, int64_t nzs, int64_t ny, int64_t nx, int64_t z0, int64_t nz_total,
               const std::vector<Prim> &prims, const Bins &bins, float edge) {
    const float inv[3] = {1.0f / nx, 1.0f / ny, 1.0f / nz_total};

    #pragma omp parallel
    {
        std::vector<float> row(bins.size[0]);
        #pragma omp for schedule(dynamic, 1)
        for (int64_t zs = 0; zs < nzs; ++zs) {
            const int64_t z = z0 + zs, bz = z / bins.size[2];
            const float qz = (z + 0.5f) * inv[2];
            for (int64_t y = 0; y < ny; ++y) {
                const int64_t by = y / bins.size[1];
                const float qy = (y + 0.5f) * inv[1];
                uint8_t *line = data + (zs * ny + y) * nx;
                for (int64_t bx = 0; bx < bins.count[0]; ++bx) {
                    const int64_t x0 = bx * bins.size[0], x1 = std::min(nx, x0 + bins.size[0]);
                    const int64_t b = bins.index(bx, by, bz);
                    if (bins.start[b] == bins.start[b + 1]) {
                        std::memset(line + x0, 0, x1 - x0);
                        continue;
                    }
                    std::fill(row.begin(), row.begin() + (x1 - x0), 0.0f);
                    for (int64_t it = bins.start[b]; it < bins.start[b + 1]; ++it) {
                        const Prim &p = prims[bins.items[it]];
                        const float reach2 = p.reach() * p.reach(), r2 = p.radius * p.radius;
                        int64_t xa = x0, xb = x1;
                        if (p.ball) {
                            // Only the run of x where this row is within reach.
                            float dy = qy - p.a[1], dz = qz - p.a[2], rest = reach2 - dy * dy - dz * dz;
                            if (rest < 0.0f) continue;
                            float h = std::sqrt(rest);
                            xa = std::max(x0, (int64_t)std::floor((p.a[0] - h) * nx - 0.5f));
                            xb = std::min(x1, (int64_t)std::ceil((p.a[0] + h) * nx - 0.5f) + 1);
                        }
                        for (int64_t x = xa; x < xb; ++x) {
                            const float q[3] = {(x + 0.5f) * inv[0], qy, qz};
                            float d2;
                            if (p.ball) {
                                float dx = q[0] - p.a[0], dy = qy - p.a[1], dz = qz - p.a[2];
                                d2 = dx * dx + dy * dy + dz * dz;
                            } else {
                                d2 = seg_dist2(q, p.a, p.b);
                            }
                            if (d2 >= reach2) continue;
                            float v = profile(d2 / r2, p, edge);
                            float &slot = row[x - x0];
                            slot = std::max(slot, v);
                        }
                    }
                    for (int64_t x = x0; x < x1; ++x)
                        line[x] = (uint8_t)std::min(255.0f, std::floor(row[x - x0]));
                }
            }
        }
    }
}

// Fills `out`, the z-slab [z0, z0 + out.shape(0)) of a volume of nz_total slices.
void generate_scene(Voxels out, Floats balls, Floats tubes, int64_t z0, int64_t nz_total, float edge) {
    const int64_t nzs = out.shape(0), ny = out.shape(1), nx = out.shape(2);
    if (nz_total <= 0) nz_total = nzs;
    if (z0 < 0 || z0 + nzs > nz_total) throw std::invalid_argument("slab lies outside the volume");
    const std::vector<Prim> prims = read_prims(balls, tubes);
    const int64_t dims[3] = {nx, ny, nz_total};
    fill_slab(out.data(), nzs, ny, nx, z0, nz_total, prims, make_bins(prims, dims), edge);
}

// The scene at n^3 as its non-zero 8^3 bricks, one slab of 8 slices at a time, so the box is
// never held: (coords (k, 3) as (bx, by, bz), values (k, 8, 8, 8)), the outside of partial
// bricks holding edge voxels as BrickPool.from_bricks takes them.
nb::tuple generate_scene_bricks(Floats balls, Floats tubes, int64_t n, float edge) {
    if (n < 1) throw std::invalid_argument("n must be >= 1");
    const std::vector<Prim> prims = read_prims(balls, tubes);
    std::vector<int32_t> coords;
    std::vector<uint8_t> values;
    {
        nb::gil_scoped_release release;
        const int64_t dims[3] = {n, n, n};
        const Bins bins = make_bins(prims, dims);
        const int64_t nb_ = (n + 7) / 8;
        std::vector<uint8_t> slab(size_t(8) * n * n);
        for (int64_t bz = 0; bz < nb_; ++bz) {
            const int64_t z0 = bz * 8, nzs = std::min<int64_t>(8, n - z0);
            fill_slab(slab.data(), nzs, n, n, z0, n, prims, bins, edge);
            // Per brick row (by): which bricks hold a non-zero voxel, then their voxels.
            std::vector<std::vector<int32_t>> row_coords(nb_);
            std::vector<std::vector<uint8_t>> row_values(nb_);
            #pragma omp parallel for schedule(dynamic, 1)
            for (int64_t by = 0; by < nb_; ++by) {
                const int64_t y0 = by * 8, nys = std::min<int64_t>(8, n - y0);
                for (int64_t bx = 0; bx < nb_; ++bx) {
                    const int64_t x0 = bx * 8, nxs = std::min<int64_t>(8, n - x0);
                    bool any = false;
                    for (int64_t z = 0; z < nzs && !any; ++z)
                        for (int64_t y = 0; y < nys && !any; ++y) {
                            const uint8_t *line = slab.data() + (z * n + y0 + y) * n + x0;
                            for (int64_t x = 0; x < nxs; ++x) any |= line[x] != 0;
                        }
                    if (!any) continue;
                    row_coords[by].insert(row_coords[by].end(), {int32_t(bx), int32_t(by), int32_t(bz)});
                    std::vector<uint8_t> &v = row_values[by];
                    for (int z = 0; z < 8; ++z)
                        for (int y = 0; y < 8; ++y) {
                            const uint8_t *line = slab.data() + (std::min<int64_t>(z, nzs - 1) * n + y0 + std::min<int64_t>(y, nys - 1)) * n + x0;
                            for (int x = 0; x < 8; ++x) v.push_back(line[std::min<int64_t>(x, nxs - 1)]);
                        }
                }
            }
            for (int64_t by = 0; by < nb_; ++by) {
                coords.insert(coords.end(), row_coords[by].begin(), row_coords[by].end());
                values.insert(values.end(), row_values[by].begin(), row_values[by].end());
            }
        }
    }
    const size_t k = coords.size() / 3;
    return nb::make_tuple(to_numpy(std::move(coords), {k, size_t(3)}), to_numpy(std::move(values), {k, size_t(8), size_t(8), size_t(8)}));
}

}  // namespace

void export_generate(nb::module_ &m) {
    m.def("generate_scene_bricks", &generate_scene_bricks, nb::arg("balls"), nb::arg("tubes"), nb::arg("n"),
          nb::arg("edge") = 26.0f,
          "The scene of generate_scene at n^3 as its non-zero 8^3 bricks, without the dense box:\n"
          "(coords int32 (k, 3) as (bx, by, bz), values uint8 (k, 8, 8, 8) [z][y][x]).");
    m.def("generate_scene", &generate_scene, nb::arg("out"), nb::arg("balls"), nb::arg("tubes"),
          nb::arg("z0") = 0, nb::arg("nz_total") = 0, nb::arg("edge") = 26.0f,
          nb::call_guard<nb::gil_scoped_release>(),
          "Fill a uint8 (nz, ny, nx) slab in place with balls (rows cx, cy, cz, radius, peak, core, tail)\n"
          "and tubes (rows ax, ay, az, bx, by, bz, radius, peak, core, tail) in [0,1]^3 scene units;\n"
          "the slab starts at slice z0 of a volume of nz_total slices. Overlaps take the maximum.\n"
          "Inside a radius values exceed `edge`; the tail stays below it.");
}

}  // namespace hyvol
