#include "kernels.cuh"

namespace hyvol {
KernelFn kernel_hybrid_pc(bool hw, bool count, int type, int pool) { return pick_kernel<HYBRID_PC>(hw, count, type, pool); }
}  // namespace hyvol
