// The march kernels, one translation unit per method (march_<method>.cu) so they build
// in parallel; each picks the instance for a filter, counter switch and voxel type.
#pragma once
#include "march.cuh"

namespace hyvol {

using KernelFn = void (*)(LaunchArgs);

KernelFn kernel_naive(bool hw, bool count, int type, bool pool);
KernelFn kernel_grid(bool hw, bool count, int type, bool pool);
KernelFn kernel_kd_shallow(bool hw, bool count, int type, bool pool);
KernelFn kernel_kd_deep(bool hw, bool count, int type, bool pool);
KernelFn kernel_hybrid_mm(bool hw, bool count, int type, bool pool);
KernelFn kernel_hybrid_pc(bool hw, bool count, int type, bool pool);
KernelFn kernel_hybrid_pc_blocks(bool hw, bool count, int type, bool pool);

template <int M, bool HW, typename T>
KernelFn counted(bool count) {
    return count ? march_kernel<M, HW, true, T> : march_kernel<M, HW, false, T>;
}

// The software filter's instance for a voxel type V, dense or as a pool.
template <int M, typename V>
KernelFn sw_kernel(bool count, bool pool) {
    return pool ? counted<M, false, Bricks<V>>(count) : counted<M, false, V>(count);
}

// Instances of one method: the hardware filter reads a float texture whatever the voxel
// type, so only the software filter is instantiated per type.
template <int M>
KernelFn pick_kernel(bool hw, bool count, int type, bool pool) {
    if (hw) return pool ? counted<M, true, Bricks<float>>(count) : counted<M, true, float>(count);
    switch (type) {
    case U8: return sw_kernel<M, unsigned char>(count, pool);
    case U16: return sw_kernel<M, unsigned short>(count, pool);
    case I16: return sw_kernel<M, short>(count, pool);
    default: return sw_kernel<M, float>(count, pool);
    }
}

}  // namespace hyvol
