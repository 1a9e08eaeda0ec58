// Wald's iterative range tree over the TF's alphas, queried by the C++ index (grid.cpp: which
// cells a range-tree grid skips) and by the CUDA kernels (march.cuh: the same test per cell
// on the card), so both answer from one expression in one float arithmetic. The Warp kernel
// has its own copy in its own language (hyvol/rendering/warp_kernels.py, range_max).
//
// Layout: level 0 holds the P >= n entries (zero-padded), each next level the pairwise
// maxima, 2P - 1 floats in all.
#pragma once
#include <cmath>

#include "hostdev.h"

namespace hyvol {

// Entries per value unit, as the kernels get it: the quotient in double, rounded once to float.
__hostdev__ inline float tf_scale(int n, float vmin, float vmax) {
    return float(double(n) / (double(vmax) - double(vmin)));
}

// The TF entries a value in [lo, hi] can interpolate (ARCHITECTURE.md: entries
// [clamp(floor(x(lo))), clamp(ceil(x(hi)))], x(v) = (v - vmin) scale - 0.5, scale = n / range).
// Clamped in float first: near the type's extremes the product overflows to inf, and
// converting inf to int is undefined.
__hostdev__ inline void tf_entry_span(float lo, float hi, float vmin, float scale, int n, int &a, int &b) {
    const float top = float(n - 1);
    a = int(floorf(fminf(fmaxf((lo - vmin) * scale - 0.5f, 0.0f), top)));
    b = int(ceilf(fminf(fmaxf((hi - vmin) * scale - 0.5f, 0.0f), top)));
}

// Max over entries [a, b] (inclusive) of a tree with P leaves: a walk up the levels that
// takes a right child on the left end and a left child on the right end, O(log P).
__hostdev__ inline float range_tree_max(const float *tree, int P, int a, int b) {
    float m = 0.0f;
    int off = 0, size = P;
    while (a <= b) {
        if (a & 1) m = fmaxf(m, tree[off + a++]);
        if (!(b & 1)) m = fmaxf(m, tree[off + b--]);
        a >>= 1;
        b >>= 1;
        off += size;
        size >>= 1;
    }
    return m;
}

}  // namespace hyvol
