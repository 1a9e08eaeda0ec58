#include "kdtree.h"
#include "bindings.h"
#include "ndarray_out.h"
#include <chrono>
#include <cmath>
#include <nanobind/stl/tuple.h>
#include <omp.h>

namespace nb = nanobind;

namespace hyvol {
namespace {

struct Split {
    int axis = -1;
    int64_t cost = 0;
    Box left, right;
};

// The best plane of a node: for each axis, the tight box of every raster slab (SVT queries,
// in parallel when `parallel`), then prefix and suffix unions give both tight boxes of every
// plane in O(slabs). Only a plane that lowers the cost below the node's own volume counts.
Split best_split(const BrickSet &bs, const Box &node, int64_t min_volume, const KdParams &p, bool parallel) {
    Split best;
    best.cost = node.volume();
    int axes[3] = {0, 1, 2}, naxes = 3;
    if (!p.all_axes) {
        int a = 0;
        for (int i = 1; i < 3; ++i)
            if (node.extent(i) > node.extent(a)) a = i;
        axes[0] = a;
        naxes = 1;
    }
    std::vector<int> bounds;
    std::vector<Box> slab, prefix;
    for (int ai = 0; ai < naxes; ++ai) {
        const int a = axes[ai];
        const int lo = node.lo[a], hi = node.hi[a], extent = hi - lo;
        int r = std::max(1, p.raster);
        // Binning: the top levels' nodes are large; a coarser raster bounds their slab count.
        if (p.max_bins > 0)
            while ((extent + r - 1) / r > p.max_bins) r *= 2;
        const int first = (lo / r + 1) * r;
        if (first >= hi) continue;
        bounds.clear();
        bounds.push_back(lo);
        for (int x = first; x < hi; x += r) bounds.push_back(x);
        bounds.push_back(hi);
        const int m = int(bounds.size()) - 1;
        slab.assign(m, Box::empty());
        auto query = [&](int i) {
            Box q = node;
            q.lo[a] = bounds[i];
            q.hi[a] = bounds[i + 1];
            slab[i] = bs.tight(q);
        };
        if (parallel) {
#pragma omp parallel for schedule(dynamic, 1)
            for (int i = 0; i < m; ++i) query(i);
        } else {
            for (int i = 0; i < m; ++i) query(i);
        }
        prefix.assign(m, Box::empty());
        Box run = Box::empty();
        for (int i = 0; i < m; ++i) { run.unite(slab[i]); prefix[i] = run; }
        Box right = Box::empty();
        for (int j = m - 1; j >= 1; --j) {
            right.unite(slab[j]);
            const Box &left = prefix[j - 1];
            if (left.is_empty() || right.is_empty()) continue;
            int64_t vl = left.volume(), vr = right.volume();
            if (vl < min_volume || vr < min_volume) continue;
            // Ties keep the lower axis and, within an axis, the lower plane.
            if (vl + vr < best.cost || (vl + vr == best.cost && best.axis == a)) {
                best.axis = a;
                best.cost = vl + vr;
                best.left = left;
                best.right = right;
            }
        }
    }
    return best;
}

}  // namespace

KdTree build_kdtree(const BrickSet &bs, const KdParams &p) {
    auto t0 = std::chrono::steady_clock::now();
    KdTree t;
    const Box root = bs.bounds();
    if (root.is_empty()) return t;
    const int64_t min_volume =
        std::max<int64_t>(p.min_child_volume, int64_t(std::ceil(p.min_child_fraction * double(root.volume()))));
    struct Node {
        Box box;
        int first_child = -1, axis = -1;
    };
    std::vector<Node> nodes{{root}};
    std::vector<int> frontier{0};
    const int threads = omp_get_max_threads();
    while (!frontier.empty()) {
        ++t.height;
        const int nf = int(frontier.size());
        std::vector<Split> splits(nf);
        // Few nodes: parallel over each node's slabs; many: parallel over nodes.
        if (nf >= 2 * threads) {
#pragma omp parallel for schedule(dynamic, 1)
            for (int i = 0; i < nf; ++i) splits[i] = best_split(bs, nodes[frontier[i]].box, min_volume, p, false);
        } else {
            for (int i = 0; i < nf; ++i) splits[i] = best_split(bs, nodes[frontier[i]].box, min_volume, p, true);
        }
        std::vector<int> next;
        for (int i = 0; i < nf; ++i) {
            if (splits[i].axis < 0) continue;
            const int c = int(nodes.size());
            nodes[frontier[i]].first_child = c;
            nodes[frontier[i]].axis = splits[i].axis;
            nodes.push_back({splits[i].left});
            nodes.push_back({splits[i].right});
            next.push_back(c);
            next.push_back(c + 1);
        }
        frontier.swap(next);
    }
    t.nodes.reserve(nodes.size() * 8);
    for (const auto &n : nodes) {
        for (int a = 0; a < 3; ++a) t.nodes.push_back(n.box.lo[a]);
        for (int a = 0; a < 3; ++a) t.nodes.push_back(n.box.hi[a]);
        t.nodes.push_back(n.first_child);
        t.nodes.push_back(n.axis);
    }
    t.sweep_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return t;
}

void export_kdtree(nb::module_ &m) {
    m.def("build_kdtree",
          [](const BrickSet &bs, double min_child_fraction, int64_t min_child_volume, int raster, int max_bins,
             bool all_axes) {
              KdParams p{min_child_fraction, min_child_volume, raster, max_bins, all_axes};
              KdTree t;
              {
                  nb::gil_scoped_release release;
                  t = build_kdtree(bs, p);
              }
              size_t rows = t.nodes.size() / 8;
              int height = t.height;
              double ms = t.sweep_ms;
              return std::make_tuple(to_numpy(std::move(t.nodes), {rows, 8}), height, ms);
          },
          nb::arg("bricks"), nb::arg("min_child_fraction"), nb::arg("min_child_volume"), nb::arg("raster"),
          nb::arg("max_bins"), nb::arg("all_axes"),
          "Greedy plane-sweep k-d tree: (nodes int32 (M, 8), height, sweep_ms).");
}

}  // namespace hyvol
