// The 16^3-voxel grids: per-cell value ranges (min-max grid, with the one-voxel apron that
// trilinear samples near a cell face read), Wald's iterative range tree over the TF alphas, and
// the pre-classified occupancy bits derived from the partial SVTs.
#include "bindings.h"
#include "cell_skip.h"
#include "ndarray_out.h"
#include "pool.h"
#include "progress.h"
#include "range_tree.h"
#include "svt.h"
#include "volume_view.h"
#include <algorithm>
#include <cmath>
#include <limits>

namespace nb = nanobind;

namespace hyvol {
namespace {

// float32 bounds that still contain the exact value (float64 data must not be rounded inwards).
inline float down(double v) { float f = float(v); return double(f) > v ? std::nextafter(f, -INFINITY) : f; }
inline float up(double v) { float f = float(v); return double(f) < v ? std::nextafter(f, INFINITY) : f; }

template <class T>
void minmax_cells(const T *data, const int n[3], int cell, const int g[3], float *out, Progress *progress) {
    const int rows = g[1] * g[2];
    begin(progress, rows);
#pragma omp parallel for schedule(dynamic, 1)
    for (int r = 0; r < rows; ++r) {
        if (!keep_going(progress)) continue;
        const int cy = r % g[1], cz = r / g[1];
        // Samples in cell c interpolate voxels [c*cell - 1, (c+1)*cell] (clamped).
        const int y0 = std::max(0, cy * cell - 1), y1 = std::min(n[1] - 1, (cy + 1) * cell);
        const int z0 = std::max(0, cz * cell - 1), z1 = std::min(n[2] - 1, (cz + 1) * cell);
        std::vector<T> lo_v(data + (size_t(z0) * n[1] + y0) * n[0], data + (size_t(z0) * n[1] + y0 + 1) * n[0]);
        std::vector<T> hi_v(lo_v);
        T *__restrict lo = lo_v.data();
        T *__restrict hi = hi_v.data();
        const int nx = n[0];
        for (int z = z0; z <= z1; ++z)
            for (int y = y0; y <= y1; ++y) {
                const T *__restrict row = data + (size_t(z) * n[1] + y) * n[0];
                for (int x = 0; x < nx; ++x) {
                    lo[x] = row[x] < lo[x] ? row[x] : lo[x];
                    hi[x] = row[x] > hi[x] ? row[x] : hi[x];
                }
            }
        for (int cx = 0; cx < g[0]; ++cx) {
            const int x0 = std::max(0, cx * cell - 1), x1 = std::min(n[0] - 1, (cx + 1) * cell);
            T a = lo[x0], b = hi[x0];
            for (int x = x0 + 1; x <= x1; ++x) { a = std::min(a, lo[x]); b = std::max(b, hi[x]); }
            float *o = out + (size_t(r) * g[0] + cx) * 2;
            o[0] = down(double(a));
            o[1] = up(double(b));
        }
        advance(progress);
    }
    throw_if_stopped(progress);
}

// The same ranges from a brick pool, one gathered window per cell: min and max do not depend
// on the order the voxels are read in, and the window's clamped duplicates are voxels it holds
// anyway. A window that meets no stored brick is the background alone.
template <class T>
void minmax_cells(const PoolWindows<T> &pool, int cell, const int g[3], float *out, Progress *progress) {
    const int rows = g[1] * g[2];
    begin(progress, rows);
    const float bg_lo = down(double(pool.background)), bg_hi = up(double(pool.background));
#pragma omp parallel
    {
        typename PoolWindows<T>::Scratch s;
        const int w[3] = {cell + 2, cell + 2, cell + 2};
        std::vector<T> win(size_t(w[0]) * w[1] * w[2]);
#pragma omp for schedule(dynamic, 1)
        for (int r = 0; r < rows; ++r) {
            if (!keep_going(progress)) continue;
            for (int cx = 0; cx < g[0]; ++cx) {
                const int lo[3] = {cx * cell - 1, (r % g[1]) * cell - 1, (r / g[1]) * cell - 1};
                float *o = out + (size_t(r) * g[0] + cx) * 2;
                if (!pool.gather(lo, w, s, win.data())) { o[0] = bg_lo; o[1] = bg_hi; continue; }
                T a = win[0], b = win[0];
                for (const T v : win) { a = std::min(a, v); b = std::max(b, v); }
                o[0] = down(double(a));
                o[1] = up(double(b));
            }
            advance(progress);
        }
    }
    throw_if_stopped(progress);
}

}  // namespace

// f(cell box) for every cell of edge `cell` over the brick set's volume, in parallel, as a
// (gz, gy, gx) array; zeros without a call where the volume holds no non-empty cell.
template <class V, class F>
nb::ndarray<nb::numpy, V> per_cell(const BrickSet &bs, int cell, F &&f) {
    const int *n = bs.dims();
    int g[3];
    for (int a = 0; a < 3; ++a) g[a] = (n[a] + cell - 1) / cell;
    std::vector<V> out(size_t(g[0]) * g[1] * g[2], V(0));
    {
        nb::gil_scoped_release release;
        if (bs.total() > 0) {
#pragma omp parallel for schedule(dynamic, 16)
            for (int r = 0; r < g[1] * g[2]; ++r)
                for (int cx = 0; cx < g[0]; ++cx) {
                    Box b;
                    b.lo[0] = cx * cell; b.lo[1] = (r % g[1]) * cell; b.lo[2] = (r / g[1]) * cell;
                    for (int a = 0; a < 3; ++a) b.hi[a] = b.lo[a] + cell;
                    out[size_t(r) * g[0] + cx] = f(b);
                }
        }
    }
    return to_numpy(std::move(out), {size_t(g[2]), size_t(g[1]), size_t(g[0])});
}

void export_grid(nb::module_ &m) {
    m.def("cell_minmax",
          [](const BrickPool &pool, int cell, Progress *progress) {
              if (cell < 1) throw std::invalid_argument("cell size must be positive");
              const int *n = pool.dims();
              int g[3];
              for (int a = 0; a < 3; ++a) g[a] = (n[a] + cell - 1) / cell;
              std::vector<float> out(size_t(g[0]) * g[1] * g[2] * 2);
              {
                  nb::gil_scoped_release release;
                  pool.with_windows([&](const auto &w) { minmax_cells(w, cell, g, out.data(), progress); });
              }
              return to_numpy(std::move(out), {size_t(g[2]), size_t(g[1]), size_t(g[0]), 2});
          },
          nb::arg("volume"), nb::arg("cell") = 16, nb::arg("progress").none() = nb::none(),
          "The same grid from a BrickPool of the volume.");
    m.def("cell_minmax",
          [](VolumeArray vol, int cell, Progress *progress) {
              if (cell < 1) throw std::invalid_argument("cell size must be positive");
              VoxelType t = voxel_type(vol);
              VolumeView v = view_of(vol);
              int g[3];
              for (int a = 0; a < 3; ++a) g[a] = (v.n[a] + cell - 1) / cell;
              std::vector<float> out(size_t(g[0]) * g[1] * g[2] * 2);
              {
                  nb::gil_scoped_release release;
                  with_voxels(t, v.data, [&](auto *p) { minmax_cells(p, v.n, cell, g, out.data(), progress); });
              }
              return to_numpy(std::move(out), {size_t(g[2]), size_t(g[1]), size_t(g[0]), 2});
          },
          nb::arg("volume"), nb::arg("cell") = 16, nb::arg("progress").none() = nb::none(),
          "float32 (gz, gy, gx, 2): per cell the min and max value its samples can interpolate "
          "(progress: one unit per row of cells).");

    m.def("tf_floor",
          [](nb::ndarray<const float, nb::shape<-1, 4>, nb::c_contig, nb::device::cpu> rgba, float vmin, float vmax) {
              const int n = int(rgba.shape(0));
              return tf_floor(rgba.data() + 3, 4, n, vmin, tf_scale(n, vmin, vmax));
          },
          nb::arg("rgba"), nb::arg("vmin"), nb::arg("vmax"),
          "The largest value whose samples are transparent in both filters (range_tree.h)");
    m.def("range_tree",
          [](nb::ndarray<const float, nb::ndim<1>, nb::c_contig, nb::device::cpu> alpha) {
              const size_t n = alpha.shape(0);
              size_t p = 1;
              while (p < n) p <<= 1;
              // Level 0 holds the entries padded with zeros; each next level the pairwise maxima.
              std::vector<float> t(2 * p - 1, 0.0f);
              std::copy(alpha.data(), alpha.data() + n, t.begin());
              size_t src = 0, dst = p;
              for (size_t w = p; w > 1; w >>= 1) {
                  for (size_t i = 0; i < w / 2; ++i) t[dst + i] = std::max(t[src + 2 * i], t[src + 2 * i + 1]);
                  src = dst;
                  dst += w / 2;
              }
              size_t len = t.size();
              return to_numpy(std::move(t), {len});
          },
          nb::arg("alpha"), "Wald's iterative range tree: float32 (2P - 1).");

    m.def("grid_cells_empty",
          [](nb::ndarray<const float, nb::ndim<4>, nb::c_contig, nb::device::cpu> minmax,
             nb::ndarray<const float, nb::ndim<1>, nb::c_contig, nb::device::cpu> tree, double vmin, double vmax,
             int entries) {
              if (minmax.shape(3) != 2) throw std::invalid_argument("cell_minmax must end in (min, max)");
              const size_t cells = minmax.shape(0) * minmax.shape(1) * minmax.shape(2);
              const size_t p = (tree.shape(0) + 1) / 2;
              if (entries < 1 || size_t(entries) > p) throw std::invalid_argument("entries does not fit the tree");
              std::vector<uint8_t> out(cells);
              const float *mm = minmax.data(), *t = tree.data();
              {
                  nb::gil_scoped_release release;
                  // The kernels' float arithmetic (range_tree.h), so this answers as the card does.
                  const float lo_v = float(vmin), scale = tf_scale(entries, float(vmin), float(vmax));
                  const int P = int(p);
#pragma omp parallel for schedule(static)
                  for (long c = 0; c < long(cells); ++c) {
                      int lo, hi;
                      tf_entry_span(mm[2 * c], mm[2 * c + 1], lo_v, scale, entries, lo, hi);
                      const float best = range_tree_max(t, P, lo, hi);
                      out[c] = best == 0.0f;
                  }
              }
              return to_numpy(std::move(out), {minmax.shape(0), minmax.shape(1), minmax.shape(2)});
          },
          nb::arg("cell_minmax"), nb::arg("range_tree"), nb::arg("vmin"), nb::arg("vmax"), nb::arg("entries"),
          "uint8 (gz, gy, gx): 1 where the range tree proves the cell's value range empty.");

    m.def("cell_occupied",
          [](const BrickSet &bs, int cell) {
              if (cell < 1) throw std::invalid_argument("cell size must be positive");
              return per_cell<uint8_t>(bs, cell, [&](const Box &b) { return uint8_t(bs.count(b) > 0); });
          },
          nb::arg("bricks"), nb::arg("cell") = 16,
          "uint8 (gz, gy, gx): 1 where the cell holds a non-empty voxel cell (from the SVTs).");

    m.def("cell_submask",
          [](const BrickSet &bs) {
              constexpr int sub = kSubCell, per = kCell / kSubCell;
              static_assert(per * per * per == 64, "one bit per sub-cell of a cell");
              return per_cell<uint64_t>(bs, kCell, [&](const Box &b) {
                  uint64_t m = 0;
                  if (bs.count(b) == 0) return m;   // most cells of a sparse volume
                  for (int i = 0; i < 64; ++i) {
                      Box s;
                      s.lo[0] = b.lo[0] + (i % per) * sub;
                      s.lo[1] = b.lo[1] + (i / per % per) * sub;
                      s.lo[2] = b.lo[2] + (i / (per * per)) * sub;
                      for (int a = 0; a < 3; ++a) s.hi[a] = s.lo[a] + sub;
                      if (bs.count(s) > 0) m |= uint64_t(1) << i;
                  }
                  return m;
              });
          },
          nb::arg("bricks"),
          "uint64 (gz, gy, gx): per 16^3 cell, bit sz * 16 + sy * 4 + sx set where its 4^3 sub-cell "
          "holds a non-empty voxel cell (from the SVTs); a cell is occupied where its mask is not 0.");

    m.def("cell_box",
          [](const BrickSet &bs) {
              return per_cell<uint32_t>(bs, kCell, [&](const Box &b) {
                  const Box t = bs.tight(b);
                  if (t.is_empty()) return uint32_t(0);
                  uint32_t v = 0;
                  for (int a = 0; a < 3; ++a)
                      v |= uint32_t(t.lo[a] - b.lo[a]) << (kCellBoxBits * a) |
                           uint32_t(t.hi[a] - b.lo[a]) << (kCellBoxBits * (a + 3));
                  return v;
              });
          },
          nb::arg("bricks"),
          "uint32 (gz, gy, gx): per 16^3 cell the tight box of its non-empty voxel cells, relative to "
          "the cell, lo x, y, z then hi x, y, z in 5 bits each from bit 0 (from the SVTs); 0 where "
          "the cell is empty.");

    m.def("cell_skip",
          [](nb::ndarray<const uint8_t, nb::ndim<3>, nb::c_contig, nb::device::cpu> occupied) {
              const int gz = int(occupied.shape(0)), gy = int(occupied.shape(1)), gx = int(occupied.shape(2));
              std::vector<uint8_t> out;
              {
                  nb::gil_scoped_release release;
                  out = cell_skip_distances(occupied.data(), gx, gy, gz);
              }
              return to_numpy(std::move(out), {size_t(gz), size_t(gy), size_t(gx)});
          },
          nb::arg("occupied"),
          "uint8 (gz, gy, gx): per cell the Chebyshev distance to the nearest occupied cell, at most "
          "255: 0 exactly where the cell is occupied; cells past the grid's faces count as empty.");
}

}  // namespace hyvol
