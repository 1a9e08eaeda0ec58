// Integer boxes in voxel-cell indices, half-open: [lo, hi) per axis, axis 0 = x.
#pragma once
#include <algorithm>
#include <cstdint>

namespace hyvol {

struct Box {
    int lo[3] = {0, 0, 0};
    int hi[3] = {0, 0, 0};

    static Box empty() {
        Box b;
        for (int a = 0; a < 3; ++a) { b.lo[a] = 1 << 30; b.hi[a] = -(1 << 30); }
        return b;
    }
    bool is_empty() const { return lo[0] >= hi[0] || lo[1] >= hi[1] || lo[2] >= hi[2]; }
    int64_t volume() const {
        if (is_empty()) return 0;
        return int64_t(hi[0] - lo[0]) * (hi[1] - lo[1]) * (hi[2] - lo[2]);
    }
    int extent(int a) const { return hi[a] - lo[a]; }
    void unite(const Box &o) {
        if (o.is_empty()) return;
        for (int a = 0; a < 3; ++a) { lo[a] = std::min(lo[a], o.lo[a]); hi[a] = std::max(hi[a], o.hi[a]); }
    }
    Box intersect(const Box &o) const {
        Box r;
        for (int a = 0; a < 3; ++a) { r.lo[a] = std::max(lo[a], o.lo[a]); r.hi[a] = std::min(hi[a], o.hi[a]); }
        return r;
    }
};

}  // namespace hyvol
