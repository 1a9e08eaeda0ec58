#include "kernels.cuh"

namespace hyvol {
KernelFn kernel_hybrid_mm(bool hw, bool count, int type, int pool) { return pick_kernel<HYBRID_MM>(hw, count, type, pool); }
}  // namespace hyvol
