#include "kernels.cuh"

namespace hyvol {
KernelFn kernel_hybrid_pc_skip(bool hw, bool count, int type, int pool) {
    return pick_kernel<kHybridPcSkip>(hw, count, type, pool);
}
}  // namespace hyvol
