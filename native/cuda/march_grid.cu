#include "kernels.cuh"

namespace hyvol {
KernelFn kernel_grid(bool hw, bool count, int type, int pool) { return pick_kernel<GRID>(hw, count, type, pool); }
}  // namespace hyvol
