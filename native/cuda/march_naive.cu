#include "kernels.cuh"

namespace hyvol {
KernelFn kernel_naive(bool hw, bool count, int type, int pool) { return pick_kernel<NAIVE>(hw, count, type, pool); }
}  // namespace hyvol
