#include "kernels.cuh"

namespace hyvol {
KernelFn kernel_naive(bool hw, bool count, int type) { return pick_kernel<NAIVE>(hw, count, type); }
}  // namespace hyvol
