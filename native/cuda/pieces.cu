// Launches of single traversal pieces for tests (pieces.h); never on a frame's path.
#include <cuda_runtime.h>

#include <string>

#include "../src/range_tree.h"
#include "engine.h"
#include "march.cuh"
#include "pieces.h"

namespace hyvol {
namespace {

void must(cudaError_t e, const char *what) {
    if (e != cudaSuccess) {
        cudaGetLastError();
        throw DeviceFailure(std::string("CUDA error in ") + what + ": " + cudaGetErrorString(e));
    }
}

// Device copies of host arrays that free themselves.
struct Scratch {
    void *p = nullptr;
    Scratch(const void *host, size_t bytes) {
        must(cudaMalloc(&p, bytes ? bytes : 1), "cudaMalloc(test input)");
        if (host) must(cudaMemcpy(p, host, bytes, cudaMemcpyHostToDevice), "cudaMemcpy(test input)");
    }
    ~Scratch() { cudaFree(p); }
    template <typename T>
    T *as() const { return static_cast<T *>(p); }
};

__global__ void box_hits_kernel(const float *o, const float *d, int n, float3 lo, float3 hi, float2 *out) {
    int i = blockIdx.x * blockDim.x + threadIdx.x;
    if (i >= n) return;
    Ray r;
    r.o = make_float3(o[3 * i], o[3 * i + 1], o[3 * i + 2]);
    r.d = make_float3(d[3 * i], d[3 * i + 1], d[3 * i + 2]);
    r.inv = make_float3(inverse(r.d.x), inverse(r.d.y), inverse(r.d.z));   // make_ray's rule
    r.t0 = 0.0f;
    r.t1 = 1.0e30f;
    const float l[3] = {lo.x, lo.y, lo.z}, h[3] = {hi.x, hi.y, hi.z};
    out[i] = box_hit(r, l, h);
}

__global__ void range_max_kernel(const float *tree, int P, TfDesc tf, const float *lo, const float *hi, int n,
                                 float *out) {
    int i = blockIdx.x * blockDim.x + threadIdx.x;
    if (i < n) out[i] = range_max(tf, tree, P, lo[i], hi[i]);
}

void finish(const char *what) {
    must(cudaGetLastError(), what);
    must(cudaDeviceSynchronize(), what);
}

}  // namespace

void box_hits(const float *o, const float *d, int n, const float lo[3], const float hi[3], float *out) {
    Scratch go(o, sizeof(float) * 3 * n), gd(d, sizeof(float) * 3 * n), gout(nullptr, sizeof(float) * 2 * n);
    box_hits_kernel<<<(n + 127) / 128, 128>>>(go.as<float>(), gd.as<float>(), n, make_float3(lo[0], lo[1], lo[2]),
                                              make_float3(hi[0], hi[1], hi[2]), gout.as<float2>());
    finish("box_hits");
    must(cudaMemcpy(out, gout.p, sizeof(float) * 2 * n, cudaMemcpyDeviceToHost), "cudaMemcpy(box_hits)");
}

void range_maxes(const float *tree, int P, int n_entries, float vmin, float vmax, const float *lo, const float *hi,
                 int n, float *out) {
    TfDesc tf{};
    tf.n = n_entries;
    tf.vmin = vmin;
    tf.scale = tf_scale(n_entries, vmin, vmax);
    Scratch gt(tree, sizeof(float) * (2 * size_t(P) - 1)), glo(lo, sizeof(float) * n), ghi(hi, sizeof(float) * n),
        gout(nullptr, sizeof(float) * n);
    range_max_kernel<<<(n + 127) / 128, 128>>>(gt.as<float>(), P, tf, glo.as<float>(), ghi.as<float>(), n,
                                               gout.as<float>());
    finish("range_maxes");
    must(cudaMemcpy(out, gout.p, sizeof(float) * n, cudaMemcpyDeviceToHost), "cudaMemcpy(range_maxes)");
}

}  // namespace hyvol
