// The march kernels, one translation unit per method (march_<method>.cu) so they build
// in parallel; each picks the instance for a filter, counter switch and voxel type.
#pragma once
#include "march.cuh"

namespace hyvol {

using KernelFn = void (*)(LaunchArgs);

// How a launch's voxels are held: dense, a pool's compact payload, a pool's atlas.
enum { kPoolNone = 0, kPoolCompact = 1, kPoolAtlas = 2 };

KernelFn kernel_naive(bool hw, bool count, int type, int pool);
KernelFn kernel_grid(bool hw, bool count, int type, int pool);
KernelFn kernel_kd_shallow(bool hw, bool count, int type, int pool);
KernelFn kernel_kd_deep(bool hw, bool count, int type, int pool);
KernelFn kernel_hybrid_mm(bool hw, bool count, int type, int pool);
KernelFn kernel_hybrid_pc(bool hw, bool count, int type, int pool);
KernelFn kernel_hybrid_pc_blocks(bool hw, bool count, int type, int pool);
KernelFn kernel_hybrid_pc_skip(bool hw, bool count, int type, int pool);

template <int M, bool HW, typename T>
KernelFn counted(bool count) {
    return count ? march_kernel<M, HW, true, T> : march_kernel<M, HW, false, T>;
}

// The software filter's instance for a voxel type V: dense, compact pool or atlas (kPool*).
template <int M, typename V>
KernelFn sw_kernel(bool count, int pool) {
    return pool == kPoolAtlas     ? counted<M, false, Atlas<V>>(count)
           : pool == kPoolCompact ? counted<M, false, Bricks<V>>(count)
                                  : counted<M, false, V>(count);
}

// Instances of one method: the hardware filter reads a float texture whatever the voxel
// type, so only the software filter is instantiated per type.
template <int M>
KernelFn pick_kernel(bool hw, bool count, int type, int pool) {
    if (hw) return pool != kPoolNone ? counted<M, true, Bricks<float>>(count) : counted<M, true, float>(count);
    switch (type) {
    case U8: return sw_kernel<M, unsigned char>(count, pool);
    case U16: return sw_kernel<M, unsigned short>(count, pool);
    case I16: return sw_kernel<M, short>(count, pool);
    case F16: return sw_kernel<M, __half>(count, pool);
    default: return sw_kernel<M, float>(count, pool);
    }
}

}  // namespace hyvol
