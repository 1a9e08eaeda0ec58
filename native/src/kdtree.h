// Greedy top-down k-d tree over the non-empty voxel cells of a BrickSet (plane sweeping with
// cost = volume of the left tight box + volume of the right tight box; every node keeps its
// tight box). Output: the flat node array of docs/ARCHITECTURE.md, breadth first, so the two
// children of a node are consecutive rows, low side first.
#pragma once
#include "svt.h"
#include <vector>

namespace hyvol {

struct KdParams {
    double min_child_fraction = 0.0;  // a split must leave both children >= this * root volume
    double min_split_fraction = 0.0;  // only a node >= this * root volume is split (the paper's halting)
    int64_t min_child_volume = 0;     // ... and >= this many voxel cells
    int raster = 4;                   // candidate planes at multiples of this many voxels
    int max_bins = 64;                // at most this many slabs per axis (coarser raster on top levels); 0 = off
    bool all_axes = true;             // sweep every axis (else only the node's longest)
    int max_height = kStack;          // levels at most: nodes at the last one stay leaves
};

struct KdTree {
    std::vector<int32_t> nodes;  // M * 8: x0 y0 z0 x1 y1 z1 first_child axis
    int height = 0;
    double sweep_ms = 0;
    int64_t slab_queries = 0;
};

KdTree build_kdtree(const BrickSet &bricks, const KdParams &p);

}  // namespace hyvol
