#include "classify.h"
#include "bindings.h"
#include "ndarray_out.h"
#include <algorithm>
#include <limits>
#include <nanobind/stl/string.h>

namespace nb = nanobind;

namespace hyvol {

Classifier::Classifier(std::vector<double> alpha, double vmin, double vmax, VoxelType type, double data_lo,
                       double data_hi, int float_bins)
    : alpha_(std::move(alpha)), vmin_(vmin), vmax_(vmax), type_(type) {
    const int n = int(alpha_.size());
    sparse_.push_back(alpha_);
    for (int l = 1; (1 << l) <= n; ++l) {
        const auto &p = sparse_.back();
        std::vector<double> q(n - (1 << l) + 1);
        for (size_t i = 0; i < q.size(); ++i) q[i] = std::max(p[i], p[i + (1 << (l - 1))]);
        sparse_.push_back(std::move(q));
    }

    std::vector<double> bin_max;
    if (type == VoxelType::u8 || type == VoxelType::u16 || type == VoxelType::i16) {
        const int nkeys = type == VoxelType::u8 ? 256 : 65536;
        const double base = type == VoxelType::i16 ? -32768.0 : 0.0;
        mult_ = 2;
        bin_max.assign(2 * nkeys - 1, 0.0);
        for (int k = 0; k < nkeys; ++k) bin_max[2 * k] = alpha_at(base + k);
        for (int k = 0; k + 1 < nkeys; ++k) {
            // Entry centres strictly inside (v, v + 1): the only places the open segment can
            // exceed its two end values (alpha is linear between centres).
            double x0 = entry_coord(base + k), x1 = entry_coord(base + k + 1);
            double i0 = std::floor(x0) + 1.0, i1 = std::ceil(x1) - 1.0;
            i0 = std::max(i0, 0.0);
            i1 = std::min(i1, double(n - 1));
            if (i0 <= i1) bin_max[2 * k + 1] = max_entries(int(i0), int(i1));
        }
    } else {
        // Float keys: the first and the last bin hold the values below and above the part of
        // the data range inside the TF's range [vmin, vmax] (the TF is constant beyond its
        // ends), the bins between split that part evenly. So outliers far outside the TF's
        // range cost no resolution, and bins scale with the data however small its values.
        mult_ = 1;
        const double a = std::max(data_lo, vmin), b = std::min(data_hi, vmax);
        const int K = (a < b && float_bins >= 3) ? float_bins : 1;
        key_lo_ = a;
        key_hi_ = b;
        scale_ = K > 1 ? (K - 2) / (b - a) : 0.0;
        bin_max.assign(K, 0.0);
        if (K == 1) {
            bin_max[0] = max_alpha(data_lo, data_hi);
        } else {
            const double width = (b - a) / (K - 2);
            // Widen every bin a little, relative to the values' magnitude, so rounding in
            // float_key() can never put a value in a bin whose maximum did not account for it.
            const double pad = std::max(width * 1e-6, 1e-12 * (std::fabs(a) + std::fabs(b)));
            bin_max[0] = max_alpha(std::min(data_lo, a) - pad, a + pad);
            bin_max[K - 1] = max_alpha(b - pad, std::max(data_hi, b) + pad);
            for (int k = 1; k + 1 < K; ++k) bin_max[k] = max_alpha(a + (k - 1) * width - pad, a + k * width + pad);
        }
    }
    // first_nz over bins, then read at each key's first bin.
    const int nb_ = int(bin_max.size());
    std::vector<int32_t> next(nb_ + 1, std::numeric_limits<int32_t>::max());
    for (int b = nb_ - 1; b >= 0; --b) next[b] = bin_max[b] > 0.0 ? b : next[b + 1];
    const int nkeys = mult_ == 2 ? (nb_ + 1) / 2 : nb_;
    first_nz_.resize(nkeys);
    for (int k = 0; k < nkeys; ++k) first_nz_[k] = next[k * mult_];
    for (int b = 0; b < nb_;) {
        if (bin_max[b] > 0.0) {
            int e = b;
            while (e + 1 < nb_ && bin_max[e + 1] > 0.0) ++e;
            run_lo_.push_back(b);
            run_hi_.push_back(e);
            b = e + 1;
        } else {
            ++b;
        }
    }
}

int Classifier::runs_in(int kmin, int kmax, int32_t *lo, int32_t *hi, int cap) const {
    const int b0 = kmin * mult_, b1 = kmax * mult_;
    // First run that ends at or after b0.
    auto it = std::lower_bound(run_hi_.begin(), run_hi_.end(), b0);
    int count = 0;
    for (size_t i = size_t(it - run_hi_.begin()); i < run_lo_.size() && run_lo_[i] <= b1; ++i) {
        if (count == cap) return -1;
        // bins [2mn, 2mx] meet [a, b] iff 2mx >= a and 2mn <= b, i.e. in keys mx >= ceil(a/m), mn <= floor(b/m)
        lo[count] = (run_lo_[i] + mult_ - 1) / mult_;
        hi[count] = run_hi_[i] / mult_;
        ++count;
    }
    return count;
}

double Classifier::alpha_at(double v) const {
    const int n = int(alpha_.size());
    double x = std::clamp(entry_coord(v), 0.0, double(n - 1));
    int i0 = std::min(int(std::floor(x)), n - 2);
    double w = x - i0;
    return alpha_[i0] * (1.0 - w) + alpha_[i0 + 1] * w;
}

double Classifier::max_entries(int i0, int i1) const {
    int len = i1 - i0 + 1, l = 0;
    while ((2 << l) <= len) ++l;
    return std::max(sparse_[l][i0], sparse_[l][i1 - (1 << l) + 1]);
}

double Classifier::max_alpha(double lo, double hi) const {
    const int n = int(alpha_.size());
    double m = std::max(alpha_at(lo), alpha_at(hi));
    double i0 = std::max(std::ceil(entry_coord(lo)), 0.0), i1 = std::min(std::floor(entry_coord(hi)), double(n - 1));
    if (i0 <= i1) m = std::max(m, max_entries(int(i0), int(i1)));
    return m;
}

int Classifier::key_of(double v) const {
    switch (type_) {
        case VoxelType::u8:
        case VoxelType::u16: return int(v);
        case VoxelType::i16: return int(v) + 32768;
        default: return float_key(v);
    }
}

void export_classify(nb::module_ &m) {
    nb::class_<Classifier>(m, "Classifier",
                           "Exact O(1) test whether a value range holds alpha > 0 under a TF.")
        .def("__init__",
             [](Classifier *self, nb::ndarray<const float, nb::ndim<1>, nb::c_contig, nb::device::cpu> alpha,
                double vmin, double vmax, const std::string &dtype, double data_lo, double data_hi,
                int float_bins) {
                 std::vector<double> a(alpha.data(), alpha.data() + alpha.shape(0));
                 if (a.size() < 2) throw std::invalid_argument("a TF needs at least 2 entries");
                 new (self) Classifier(std::move(a), vmin, vmax, voxel_type(dtype), data_lo, data_hi, float_bins);
             },
             nb::arg("alpha"), nb::arg("vmin"), nb::arg("vmax"), nb::arg("dtype"), nb::arg("data_lo"),
             nb::arg("data_hi"), nb::arg("float_bins") = 65536)
        .def_prop_ro("all_empty", &Classifier::all_empty)
        .def("same_occupancy", &Classifier::same_occupancy, nb::arg("other"))
        .def("same_keys", &Classifier::same_keys, nb::arg("other"))
        .def("range_nonempty",
             [](const Classifier &c, nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu> lo,
                nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu> hi) {
                 size_t n = std::min(lo.shape(0), hi.shape(0));
                 std::vector<uint8_t> out(n);
                 for (size_t i = 0; i < n; ++i) {
                     int a = c.key_of(lo.data()[i]), b = c.key_of(hi.data()[i]);
                     out[i] = c.range_nonempty(std::min(a, b), std::max(a, b));
                 }
                 return to_numpy(std::move(out), {n});
             },
             nb::arg("lo"), nb::arg("hi"),
             "Whether each value range [lo, hi] may hold alpha > 0 (the index's binned test).")
        .def("max_alpha", &Classifier::max_alpha, nb::arg("lo"), nb::arg("hi"),
             "Exact max alpha over [lo, hi].");
}

}  // namespace hyvol
