// How long a frame's RGBA float32 image takes to come back to the host, by destination:
// pageable memory (what the engine copies into today: a fresh numpy array), pinned memory
// (cudaMallocHost), and pinned then memcpy'd into pageable memory (a staging buffer).
// Sizes: 960x540 (viewport scale 0.5), 1920x1080, 2160x2160. Median of 20 copies each.
// Build and run: nvcc -O2 -o /tmp/image_copy bench/probes/image_copy.cu && /tmp/image_copy
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>
#include <cuda_runtime.h>

static double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

template <class F>
static double time_ms(F &&f, int reps = 20) {
    std::vector<double> t;
    for (int i = 0; i < reps; ++i) {
        auto a = std::chrono::steady_clock::now();
        f();
        auto b = std::chrono::steady_clock::now();
        t.push_back(std::chrono::duration<double, std::milli>(b - a).count());
    }
    return median(t);
}

int main() {
    const int sizes[][2] = {{960, 540}, {1920, 1080}, {2160, 2160}};
    std::printf("image,bytes,pageable_ms,pinned_ms,pinned_then_memcpy_ms,fresh_pageable_ms\n");
    for (auto &s : sizes) {
        size_t bytes = size_t(s[0]) * s[1] * 16;
        void *dev = nullptr, *pinned = nullptr;
        cudaMalloc(&dev, bytes);
        cudaMemset(dev, 1, bytes);
        cudaMallocHost(&pinned, bytes);
        std::vector<char> pageable(bytes, 0);
        double pg = time_ms([&] { cudaMemcpy(pageable.data(), dev, bytes, cudaMemcpyDeviceToHost); });
        double pn = time_ms([&] { cudaMemcpy(pinned, dev, bytes, cudaMemcpyDeviceToHost); });
        double st = time_ms([&] {
            cudaMemcpy(pinned, dev, bytes, cudaMemcpyDeviceToHost);
            std::memcpy(pageable.data(), pinned, bytes);
        });
        // A fresh destination per frame, as numpy.empty gives the engine: first-touch page faults too.
        double fr = time_ms([&] {
            char *p = static_cast<char *>(std::malloc(bytes));
            cudaMemcpy(p, dev, bytes, cudaMemcpyDeviceToHost);
            std::free(p);
        });
        std::printf("%dx%d,%zu,%.3f,%.3f,%.3f,%.3f\n", s[0], s[1], bytes, pg, pn, st, fr);
        cudaFreeHost(pinned);
        cudaFree(dev);
    }
    return 0;
}
