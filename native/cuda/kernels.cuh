// The march kernels, one translation unit per method (march_<method>.cu) so they build
// in parallel; each picks the instance for a filter, counter switch and voxel type.
#pragma once
#include "march.cuh"

namespace hyvol {

using KernelFn = void (*)(LaunchArgs);

KernelFn kernel_naive(bool hw, bool count, int type);
KernelFn kernel_grid(bool hw, bool count, int type);
KernelFn kernel_kd_shallow(bool hw, bool count, int type);
KernelFn kernel_kd_deep(bool hw, bool count, int type);
KernelFn kernel_hybrid_mm(bool hw, bool count, int type);
KernelFn kernel_hybrid_pc(bool hw, bool count, int type);

// Instances of one method: the hardware filter reads a float texture whatever the voxel
// type, so only the software filter is instantiated per type.
template <int M>
KernelFn pick_kernel(bool hw, bool count, int type) {
    if (hw) return count ? march_kernel<M, true, true, float> : march_kernel<M, true, false, float>;
    switch (type) {
    case U8: return count ? march_kernel<M, false, true, unsigned char> : march_kernel<M, false, false, unsigned char>;
    case U16: return count ? march_kernel<M, false, true, unsigned short> : march_kernel<M, false, false, unsigned short>;
    case I16: return count ? march_kernel<M, false, true, short> : march_kernel<M, false, false, short>;
    default: return count ? march_kernel<M, false, true, float> : march_kernel<M, false, false, float>;
    }
}

}  // namespace hyvol
