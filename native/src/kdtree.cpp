#include "kdtree.h"
#include "bindings.h"
#include "ndarray_out.h"
#include <chrono>
#include <cmath>
#include <nanobind/stl/tuple.h>
#include <string>
#include <utility>

namespace nb = nanobind;

namespace hyvol {
namespace {

struct Split {
    int axis = -1;
    int64_t cost = 0;
    Box left, right;
};

// One axis of one node: its slab boundaries (raster planes inside the node, plus the node's
// faces) and where its slabs' tight boxes sit in the level's slab array.
struct Sweep {
    int node, axis;
    size_t first;
    std::vector<int> bounds;
};

int raster_for(int extent, const KdParams &p) {
    int r = std::max(1, p.raster);
    // Binning: the top levels' nodes are large; a coarser raster bounds their slab count.
    if (p.max_bins > 0)
        while ((extent + r - 1) / r > p.max_bins) r *= 2;
    return r;
}

// The sweeps of a level's nodes (every axis, or each node's longest).
std::vector<Sweep> plan(const std::vector<Box> &boxes, const KdParams &p, size_t &slabs) {
    std::vector<Sweep> out;
    slabs = 0;
    for (int i = 0; i < int(boxes.size()); ++i) {
        const Box &b = boxes[i];
        int longest = 0;
        for (int a = 1; a < 3; ++a)
            if (b.extent(a) > b.extent(longest)) longest = a;
        for (int a = 0; a < 3; ++a) {
            if (!p.all_axes && a != longest) continue;
            const int r = raster_for(b.extent(a), p), first = (b.lo[a] / r + 1) * r;
            if (first >= b.hi[a]) continue;
            Sweep s{i, a, slabs, {}};
            s.bounds.push_back(b.lo[a]);
            for (int x = first; x < b.hi[a]; x += r) s.bounds.push_back(x);
            s.bounds.push_back(b.hi[a]);
            slabs += s.bounds.size() - 1;
            out.push_back(std::move(s));
        }
    }
    return out;
}

// A child's tight box smaller than the leaf minimum grows about its centre to a cube of the
// minimum's edge, kept inside its half of the node (so the children stay apart): a lone voxel
// far from the rest becomes one small leaf, not a reason to keep the node whole.
Box grown(Box b, const Box &half, int64_t min_volume) {
    if (b.volume() >= min_volume) return b;
    int e = 1;
    while (int64_t(e) * e * e < min_volume) ++e;
    for (int a = 0; a < 3; ++a) {
        const int need = e - b.extent(a);
        if (need <= 0) continue;
        b.lo[a] -= need / 2;
        b.hi[a] += need - need / 2;
        const int shift = std::max(0, half.lo[a] - b.lo[a]) - std::max(0, b.hi[a] - half.hi[a]);
        b.lo[a] = std::max(half.lo[a], b.lo[a] + shift);
        b.hi[a] = std::min(half.hi[a], b.hi[a] + shift);
    }
    return b;
}

// Prefix and suffix unions of one sweep's slab boxes give both tight boxes of every plane in
// O(slabs). Only a plane that lowers the cost below the node's own volume counts; ties keep
// the lower axis and, within an axis, the lower plane.
// grow_to: the leaf minimum (kd-deep's 8^3); min_volume: no child below it (that, or the
// shallow tree's share of the root).
void best_plane(const Sweep &s, const Box &node, const std::vector<Box> &slab, int64_t grow_to, int64_t min_volume,
                Split &best) {
    const int m = int(s.bounds.size()) - 1;
    std::vector<Box> prefix(m);
    Box run = Box::empty();
    for (int i = 0; i < m; ++i) { run.unite(slab[s.first + i]); prefix[i] = run; }
    Box right0 = Box::empty();
    for (int j = m - 1; j >= 1; --j) {
        right0.unite(slab[s.first + j]);
        if (prefix[j - 1].is_empty() || right0.is_empty()) continue;
        Box lhalf = node, rhalf = node;
        lhalf.hi[s.axis] = rhalf.lo[s.axis] = s.bounds[j];
        const Box left = grown(prefix[j - 1], lhalf, grow_to), right = grown(right0, rhalf, grow_to);
        const int64_t vl = left.volume(), vr = right.volume();
        if (vl < min_volume || vr < min_volume) continue;
        if (vl + vr < best.cost || (vl + vr == best.cost && best.axis == s.axis)) {
            best.axis = s.axis;
            best.cost = vl + vr;
            best.left = left;
            best.right = right;
        }
    }
}

}  // namespace

KdTree build_kdtree(const BrickSet &bs, const KdParams &p) {
    auto t0 = std::chrono::steady_clock::now();
    KdTree t;
    const Box root = bs.bounds();
    if (root.is_empty()) return t;
    const int64_t min_volume =
        std::max<int64_t>(p.min_child_volume, int64_t(std::ceil(p.min_child_fraction * double(root.volume()))));
    const int64_t min_split = int64_t(std::ceil(p.min_split_fraction * double(root.volume())));
    struct Node {
        Box box;
        int first_child = -1, axis = -1;
    };
    std::vector<Node> nodes{{root}};
    std::vector<int> frontier{0};
    std::vector<Box> boxes, slab;
    while (!frontier.empty()) {
        // A tree deeper than the kernels' stack would have subtrees they cannot reach: the
        // last level's nodes stay leaves, which only marches more samples (exact either way).
        if (++t.height >= p.max_height) break;
        boxes.clear();
        for (int i : frontier) boxes.push_back(nodes[i].box);
        size_t total = 0;
        std::vector<Sweep> sweeps = plan(boxes, p, total);
        std::vector<std::pair<int, int>> where(total);  // slab -> (sweep, index in sweep)
        for (int k = 0; k < int(sweeps.size()); ++k)
            for (size_t j = 0; j + 1 < sweeps[k].bounds.size(); ++j) where[sweeps[k].first + j] = {k, int(j)};
        slab.assign(total, Box::empty());
        // One parallel loop per level over every slab of every node: the tight-box queries are
        // the whole cost, and a single region keeps the threads' start-up off the per-node path.
#pragma omp parallel for schedule(dynamic, 2) if (total >= 16)
        for (long i = 0; i < long(total); ++i) {
            const Sweep &s = sweeps[where[i].first];
            Box q = boxes[s.node];
            q.lo[s.axis] = s.bounds[where[i].second];
            q.hi[s.axis] = s.bounds[where[i].second + 1];
            slab[i] = bs.tight(q);
        }
        t.slab_queries += int64_t(total);
        std::vector<Split> splits(frontier.size());
        for (size_t i = 0; i < frontier.size(); ++i) splits[i].cost = boxes[i].volume();
        for (const auto &s : sweeps)
            if (boxes[s.node].volume() >= min_split) best_plane(s, boxes[s.node], slab, p.min_child_volume, min_volume, splits[s.node]);
        std::vector<int> next;
        for (size_t i = 0; i < frontier.size(); ++i) {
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
             bool all_axes, int max_height, double min_split_fraction) {
              if (max_height < 1 || max_height > kStack)
                  throw nb::value_error(("max_height must be 1 to " + std::to_string(kStack)).c_str());
              KdParams p{min_child_fraction, min_split_fraction, min_child_volume, raster, max_bins, all_axes,
                         max_height};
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
          nb::arg("max_bins"), nb::arg("all_axes"), nb::arg("max_height") = kStack,
          nb::arg("min_split_fraction") = 0.0,
          "Greedy plane-sweep k-d tree: (nodes int32 (M, 8), height, sweep_ms).");
}

}  // namespace hyvol
