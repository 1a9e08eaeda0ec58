// Float volumes whose every value is a half (OpenVDB can write grids so) go to the card as
// halves; this finds out and converts in one parallel pass, where numpy's cast and compare
// ran at a fraction of the memory's speed. Exactness is decided on the bits: a float is a half
// where its exponent is in the half's range and the mantissa bits a half has no room for are
// zero (normal halves: the low 13; subnormal halves: more, by how far below 2^-14 it lies).
#include "bindings.h"
#include <nanobind/ndarray.h>
#include <algorithm>
#include <atomic>
#include <cstdint>
#include <cstring>

namespace nb = nanobind;

namespace hyvol {

namespace {

// The half holding float bits f exactly, or false where none does.
inline bool exact_half(uint32_t f, uint16_t &h) {
    const uint16_t sign = uint16_t(f >> 16 & 0x8000u);
    const int e = int(f >> 23 & 0xffu) - 127;  // unbiased; -127: zero or a float subnormal
    const uint32_t man = f & 0x7fffffu;
    if ((f & 0x7fffffffu) == 0) {
        h = sign;
        return true;
    }
    if (e >= -14 && e <= 15) {  // a normal half
        if (man & 0x1fffu) return false;
        h = uint16_t(sign | uint32_t(e + 15) << 10 | man >> 13);
        return true;
    }
    if (e >= -24 && e < -14) {  // a subnormal half: (1.man) 2^e = m 2^-24
        const uint32_t full = man | 0x800000u;
        const int drop = -e - 1;  // 14 .. 23 bits
        if (full & ((1u << drop) - 1u)) return false;
        h = uint16_t(sign | full >> drop);
        return true;
    }
    return false;  // too large, too small (float subnormals included), inf or nan
}

}  // namespace

bool float_halves(const float *in, uint16_t *out, size_t n) {
    std::atomic<bool> ok{true};
    constexpr long kChunk = 1 << 16;
    const long chunks = long((n + kChunk - 1) / kChunk);
#pragma omp parallel for schedule(dynamic, 4)
    for (long c = 0; c < chunks; ++c) {
        if (!ok.load(std::memory_order_relaxed)) continue;  // one miss decides it
        const size_t lo = size_t(c) * kChunk, hi = std::min(n, lo + size_t(kChunk));
        bool all = true;
        for (size_t i = lo; i < hi; ++i) {
            uint32_t f;
            std::memcpy(&f, in + i, 4);
            all &= exact_half(f, out[i]);
        }
        if (!all) ok.store(false, std::memory_order_relaxed);
    }
    return ok.load();
}

void export_halves(nb::module_ &m) {
    m.def("float_halves",
          [](nb::ndarray<const float, nb::c_contig, nb::device::cpu> values,
             nb::ndarray<uint16_t, nb::c_contig, nb::device::cpu> out) {
              if (out.size() != values.size()) throw nb::value_error("out must have one entry per value");
              nb::gil_scoped_release release;
              return float_halves(values.data(), out.data(), values.size());
          },
          nb::arg("values"), nb::arg("out"),
          "Writes into out (uint16, as many entries as values) the half bits of each float32 value and "
          "returns True where every value is exactly a half (out is then those values as float16); False "
          "as soon as one is not (out is then partly written). Signed zeros keep their sign.");
}

}  // namespace hyvol
