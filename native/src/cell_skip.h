// Per grid cell, the Chebyshev distance D to the nearest occupied cell (capped at 255): 0 for
// an occupied cell, 1 for an empty one with an occupied neighbour, and for D > 1 every cell of
// the cube [c - (D - 1), c + (D - 1)] per axis is empty. A walk that stands in a cell of D > 1
// leaves that cube in one step instead of one per cell (march.cuh, warp_kernels.py): every cell
// it passes is one the cell-by-cell walk would have skipped, so the samples are the same. Since
// D = 0 is exactly "occupied", the walk that reads it needs no other load to test a cell.
//
// The chessboard distance to the nearest occupied cell is exact from two raster passes with the
// 26-neighbour unit mask (each pass relaxes the 13 neighbours already visited); cells past the
// grid's faces count as empty, so a cube may reach beyond the grid, where the walk ends anyway.
#pragma once
#include <algorithm>
#include <cstdint>
#include <vector>

namespace hyvol {

inline constexpr int kSkipMax = 255;   // distances are stored as uint8

// occupied: gz x gy x gx, x fastest, non-zero where the cell is occupied.
inline std::vector<uint8_t> cell_skip_distances(const uint8_t *occupied, int gx, int gy, int gz) {
    // Distances on the grid padded by one cell of "far" per face, so no neighbour needs a bounds test.
    const int far = kSkipMax;                 // no occupied cell within reach
    const long px = gx + 2, py = gy + 2, pz = gz + 2;
    std::vector<int> d(size_t(px * py * pz), far);
    for (int z = 0; z < gz; ++z)
        for (int y = 0; y < gy; ++y)
            for (int x = 0; x < gx; ++x)
                if (occupied[(size_t(z) * gy + y) * gx + x]) d[size_t(((z + 1) * py + y + 1) * px + x + 1)] = 0;
    // The 13 neighbours before a cell in raster order, as flat offsets; after it, their negatives.
    long off[13];
    int k = 0;
    for (int dz = -1; dz <= 1; ++dz)
        for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx)
                if ((dz * 3 + dy) * 3 + dx < 0) off[k++] = (dz * py + dy) * px + dx;
    auto pass = [&](long i, long sign) {
        int best = d[size_t(i)];
        if (best == 0) return;
        for (long o : off) best = std::min(best, d[size_t(i + sign * o)] + 1);
        d[size_t(i)] = std::min(best, far);
    };
    for (long z = 1; z <= gz; ++z)
        for (long y = 1; y <= gy; ++y)
            for (long x = 1; x <= gx; ++x) pass((z * py + y) * px + x, 1);
    for (long z = gz; z >= 1; --z)
        for (long y = gy; y >= 1; --y)
            for (long x = gx; x >= 1; --x) pass((z * py + y) * px + x, -1);
    std::vector<uint8_t> r(size_t(gx) * gy * gz);
    for (int z = 0; z < gz; ++z)
        for (int y = 0; y < gy; ++y)
            for (int x = 0; x < gx; ++x)
                r[(size_t(z) * gy + y) * gx + x] =
                    uint8_t(std::min(d[size_t(((z + 1) * py + y + 1) * px + x + 1)], kSkipMax));
    return r;
}

}  // namespace hyvol
