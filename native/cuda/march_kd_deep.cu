#include "kernels.cuh"

namespace hyvol {
KernelFn kernel_kd_deep(bool hw, bool count, int type, int pool) { return pick_kernel<KD_DEEP>(hw, count, type, pool); }
}  // namespace hyvol
