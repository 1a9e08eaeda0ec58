#include "kernels.cuh"

namespace hyvol {
KernelFn kernel_hybrid_pc_blocks(bool hw, bool count, int type, int pool) {
    return pick_kernel<kHybridPcBlocks>(hw, count, type, pool);
}
}  // namespace hyvol
