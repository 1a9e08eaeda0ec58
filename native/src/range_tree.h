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

// The TF's empty floor: the largest float F such that every sample value v <= F classifies to
// alpha exactly 0, in both filters (-FLT_MAX where the first entry is not transparent). With j
// the first entry whose alpha is > 0, a value whose x(v) = (v - vmin) scale - 0.5 lies at or
// below j - 1 interpolates entries before j only; F keeps x(F) a 64th of an entry below that,
// so the texture unit's coordinate (8 fractional bits) stays on the transparent side too. x is
// monotone in v under rounding, so testing F itself in float arithmetic covers every v <= F.
// The kernels skip the TF lookup (and the sw blend of corners all <= F) for such samples: the
// same zero alpha, for less work.
inline float tf_floor(const float *alpha, int stride, int n, float vmin, float scale) {
    int j = 0;
    while (j < n && !(alpha[size_t(j) * stride] > 0.0f)) ++j;
    if (j == 0) return -3.402823466e38f;
    if (j == n) return 3.402823466e38f;  // nothing is ever visible
    const float target = float(j - 1) - 1.0f / 64.0f;
    auto x = [&](float v) {
        volatile float d = v - vmin;  // one rounding per operation, as the kernels round
        volatile float e = d * scale;
        return e - 0.5f;
    };
    float F = float(double(vmin) + (double(target) + 0.5) / double(scale));
    while (x(F) > target && F > -3.402823466e38f) F = std::nextafter(F, -INFINITY);
    while (x(std::nextafter(F, INFINITY)) <= target && F < 3.402823466e38f) F = std::nextafter(F, INFINITY);
    return F;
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
