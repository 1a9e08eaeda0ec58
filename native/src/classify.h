// Exact classification of value ranges under a piecewise-linear TF (docs/ARCHITECTURE.md,
// "Classification used by the spatial index").
//
// Voxel values map to integer keys; a key range [kmin, kmax] (the keys of a dual cell's
// smallest and largest voxel) holds a value with alpha > 0 iff first_nz[kmin] <= kmax * mult,
// an O(1) test. Integer types (8/16 bit) are exact: key k owns bin 2k (the value itself) and
// bin 2k+1 (the open segment to the next integer), so mult = 2. Float types use K closed
// bins (conservative), mult = 1: one below and one above the part of the data range the TF's
// range covers, and K - 2 uniform bins over that part.
#pragma once
#include "volume_view.h"
#include <cmath>
#include <cstdint>
#include <vector>

namespace hyvol {

class Classifier {
public:
    Classifier(std::vector<double> alpha, double vmin, double vmax, VoxelType type, double data_lo,
               double data_hi, int float_bins);

    VoxelType type() const { return type_; }
    int mult() const { return mult_; }
    int keys() const { return int(first_nz_.size()); }
    const int32_t *first_nz() const { return first_nz_.data(); }
    bool all_empty() const { return first_nz_.empty() || first_nz_[0] > (keys() - 1) * mult_; }
    bool range_nonempty(int kmin, int kmax) const { return first_nz_[kmin] <= kmax * mult_; }

    // The non-zero bin runs that meet the key range [kmin, kmax], as key bounds: a dual cell
    // with keys [mn, mx] inside that range is non-empty iff mx >= lo[i] && mn <= hi[i] for some
    // i. Returns the count, or -1 when there are more than `cap` (then use range_nonempty).
    int runs_in(int kmin, int kmax, int32_t *lo, int32_t *hi, int cap) const;

    // Key of a float value (integer types compute theirs inline in the brick kernel): 0 below
    // the TF-covered part [key_lo, key_hi] of the data range, keys() - 1 above it, the even
    // bins 1 .. keys() - 2 inside it.
    int float_key(double v) const {
        const int n = keys();
        if (n == 1 || v < key_lo_) return 0;
        if (v > key_hi_) return n - 1;
        double b = (v - key_lo_) * scale_;
        return b >= double(n - 3) ? n - 2 : 1 + int(b);
    }
    int key_of(double v) const;
    // Exact max alpha of the TF over the value interval [lo, hi] (same arithmetic as tf.py).
    double max_alpha(double lo, double hi) const;
    // The same value-to-key map: per-brick key ranges of one stay valid for the other (a
    // float TF whose range changed moves the bins).
    bool same_keys(const Classifier &o) const {
        return type_ == o.type_ && mult_ == o.mult_ && key_lo_ == o.key_lo_ && key_hi_ == o.key_hi_ &&
               scale_ == o.scale_ && keys() == o.keys();
    }
    // Same occupancy for every key range (a TF edit that changes no zero/non-zero bin).
    bool same_occupancy(const Classifier &o) const { return same_keys(o) && first_nz_ == o.first_nz_; }

private:
    double entry_coord(double v) const { return (v - vmin_) * (double(alpha_.size()) / (vmax_ - vmin_)) - 0.5; }
    double alpha_at(double v) const;
    double max_entries(int i0, int i1) const;  // max of alpha_[i0..i1], i0 <= i1

    std::vector<double> alpha_;
    std::vector<std::vector<double>> sparse_;  // sparse_[l][i] = max alpha_[i, i + 2^l)
    double vmin_, vmax_;
    VoxelType type_;
    double key_lo_ = 0.0, key_hi_ = 0.0, scale_ = 0.0;
    int mult_ = 2;
    std::vector<int32_t> first_nz_;
    std::vector<int32_t> run_lo_, run_hi_;  // non-zero bin runs [lo, hi], ascending
};

}  // namespace hyvol
