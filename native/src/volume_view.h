// A read-only view of a C-ordered (nz, ny, nx) volume and a dispatch over its voxel type.
#pragma once
#include <nanobind/ndarray.h>
#include <cstdint>
#include <stdexcept>
#include <string>

namespace hyvol {

using VolumeArray = nanobind::ndarray<nanobind::ro, nanobind::ndim<3>, nanobind::c_contig, nanobind::device::cpu>;

struct VolumeView {
    const void *data;
    int n[3];  // nx, ny, nz
};

inline VolumeView view_of(const VolumeArray &a) {
    VolumeView v;
    v.data = a.data();
    v.n[0] = int(a.shape(2));
    v.n[1] = int(a.shape(1));
    v.n[2] = int(a.shape(0));
    return v;
}

enum class VoxelType { u8, u16, i16, f32, f64 };

inline VoxelType voxel_type(const VolumeArray &a) {
    namespace nb = nanobind;
    auto d = a.dtype();
    if (d == nb::dtype<uint8_t>()) return VoxelType::u8;
    if (d == nb::dtype<uint16_t>()) return VoxelType::u16;
    if (d == nb::dtype<int16_t>()) return VoxelType::i16;
    if (d == nb::dtype<float>()) return VoxelType::f32;
    if (d == nb::dtype<double>()) return VoxelType::f64;
    throw std::invalid_argument("volume voxel type must be uint8, uint16, int16, float32 or float64");
}

inline VoxelType voxel_type(const std::string &name) {
    if (name == "uint8") return VoxelType::u8;
    if (name == "uint16") return VoxelType::u16;
    if (name == "int16") return VoxelType::i16;
    if (name == "float32") return VoxelType::f32;
    if (name == "float64") return VoxelType::f64;
    throw std::invalid_argument("unknown voxel type " + name);
}

// Calls f(const T *) with the volume's voxels typed.
template <typename F>
auto with_voxels(VoxelType t, const void *p, F &&f) {
    switch (t) {
        case VoxelType::u8: return f(static_cast<const uint8_t *>(p));
        case VoxelType::u16: return f(static_cast<const uint16_t *>(p));
        case VoxelType::i16: return f(static_cast<const int16_t *>(p));
        case VoxelType::f32: return f(static_cast<const float *>(p));
        default: return f(static_cast<const double *>(p));
    }
}

}  // namespace hyvol
