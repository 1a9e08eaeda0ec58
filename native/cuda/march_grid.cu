#include "kernels.cuh"

namespace hyvol {
KernelFn kernel_grid(bool hw, bool count, int type) { return pick_kernel<GRID>(hw, count, type); }
}  // namespace hyvol
