#include "kernels.cuh"

namespace hyvol {
KernelFn kernel_kd_shallow(bool hw, bool count, int type, int pool) { return pick_kernel<KD_SHALLOW>(hw, count, type, pool); }
}  // namespace hyvol
