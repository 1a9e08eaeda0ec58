// The kernels' traversal pieces run on their own, for tests against brute-force oracles
// (tests/gpu/test_traversal_pieces_cuda.py): the same device functions the march calls.
#pragma once

namespace hyvol {

// Per ray i (origin o[3i..], direction d[3i..], t in [0, 1e30]): box_hit's (t0, t1) in
// out[2i..] for the box [lo, hi]; t1 < t0 where the ray misses.
void box_hits(const float *o, const float *d, int n, const float lo[3], const float hi[3], float *out);

// Per query i: range_max's alpha over the TF entries values in [lo[i], hi[i]] can
// interpolate, from a tree of P leaves over n_entries entries spanning [vmin, vmax].
void range_maxes(const float *tree, int P, int n_entries, float vmin, float vmax, const float *lo,
                 const float *hi, int n, float *out);

}  // namespace hyvol
