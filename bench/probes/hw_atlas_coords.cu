// Whether a brick atlas can keep the texture unit's trilinear filter bit for bit: the same
// texels read at a coordinate moved by a whole number of texels must give the same value.
// The texture is periodic in x (period 64), so tex(x) and tex(x + 64 m) read the same texels;
// they differ only where the shifted float rounds the coordinate's fraction differently.
// Counts, per variant, the samples whose value is not bitwise tex(x):
//   raw      x + 64 m as a float add;
//   floor s  x floored to a multiple of 2^-s first (then the add is exact below 2^(23 - s));
//   round 8  x rounded to the nearest multiple of 2^-8 first, against tex(x);
//   snapped  x rounded so, shifted, against tex of the rounded x unshifted: what the engine's
//            hw samplers do (native/cuda/march.cuh hw_snap), and it must count 0;
//   clamp    tex(x) for x < 0.5 against tex(0.5), the low edge the atlas clamps to.
// Build and run: nvcc -O2 -o /tmp/probe bench/probes/hw_atlas_coords.cu && /tmp/probe
#include <cstdio>
#include <cstdint>
#include <cmath>
#include <vector>
#include <cuda_runtime.h>

constexpr int X = 4096, Y = 8, Z = 8, P = 64;
constexpr int N = 1 << 24;

__device__ uint32_t mix(uint32_t h) {
    h ^= h >> 16; h *= 0x7feb352d; h ^= h >> 15; h *= 0x846ca68b; h ^= h >> 16;
    return h;
}
__device__ float unit(uint32_t h) { return float(mix(h) >> 8) * (1.0f / 16777216.0f); }

__global__ void probe(cudaTextureObject_t t, unsigned long long *bad) {
    int i = blockIdx.x * blockDim.x + threadIdx.x;
    if (i >= N) return;
    float x = 1.5f + unit(3 * i) * 61.0f, y = 0.5f + unit(3 * i + 1) * 7.0f, z = 0.5f + unit(3 * i + 2) * 7.0f;
    // near a weight step, and never below texel 1: the shifted reads have no clamped edge
    if (i & 1) x = floorf(x) + (floorf(unit(7 * i) * 256.0f) + (i & 2 ? 0.9999f : 0.0001f)) / 256.0f;
    float ref = tex3D<float>(t, x, y, z);
    const int ms[4] = {1, 15, 31, 62};
    for (int j = 0; j < 4; ++j) {
        float d = float(64 * ms[j]);
        if (__float_as_uint(tex3D<float>(t, x + d, y, z)) != __float_as_uint(ref)) atomicAdd(bad + j, 1ull);
        for (int s = 8; s <= 14; ++s) {
            float k = ldexpf(1.0f, s);
            float xs = floorf(x * k) / k;
            if (__float_as_uint(tex3D<float>(t, xs + d, y, z)) != __float_as_uint(ref)) atomicAdd(bad + 4 + 4 * (s - 8) + j, 1ull);
        }
    }
    // x rounded to the nearest multiple of 2^-8 (ties to even), then shifted: exact
    for (int j = 0; j < 4; ++j) {
        float xr = rintf(x * 256.0f) / 256.0f + float(64 * ms[j]);
        if (__float_as_uint(tex3D<float>(t, xr, y, z)) != __float_as_uint(ref)) atomicAdd(bad + 44 + j, 1ull);
        float x0 = rintf(x * 256.0f) / 256.0f, y0 = rintf(y * 256.0f) / 256.0f, z0 = rintf(z * 256.0f) / 256.0f;
        if (__float_as_uint(tex3D<float>(t, x0 + float(64 * ms[j]), y0, z0)) != __float_as_uint(tex3D<float>(t, x0, y0, z0)))
            atomicAdd(bad + 48 + j, 1ull);
    }
    float xl = unit(11 * i) * 0.5f;
    if (__float_as_uint(tex3D<float>(t, xl, y, z)) != __float_as_uint(tex3D<float>(t, 0.5f, y, z))) atomicAdd(bad + 40, 1ull);
    float xh = 63.5f + unit(13 * i) * 0.5f + 4032.0f;  // the texture's last texel + [0, 0.5)
    if (__float_as_uint(tex3D<float>(t, xh, y, z)) != __float_as_uint(tex3D<float>(t, 4095.5f, y, z))) atomicAdd(bad + 41, 1ull);
}

int main() {
    std::vector<float> h(size_t(X) * Y * Z);
    uint32_t s = 12345;
    std::vector<float> cell(P * Y * Z);
    for (auto &c : cell) { s = s * 1664525u + 1013904223u; c = float(s >> 8) / 16777216.0f * 100.0f; }
    for (int z = 0; z < Z; ++z) for (int y = 0; y < Y; ++y) for (int x = 0; x < X; ++x)
        h[(size_t(z) * Y + y) * X + x] = cell[(z * Y + y) * P + x % P];
    cudaChannelFormatDesc ch = cudaCreateChannelDesc<float>();
    cudaArray_t arr;
    cudaMalloc3DArray(&arr, &ch, make_cudaExtent(X, Y, Z));
    cudaMemcpy3DParms cp{};
    cp.srcPtr = make_cudaPitchedPtr(h.data(), X * sizeof(float), X, Y);
    cp.dstArray = arr;
    cp.extent = make_cudaExtent(X, Y, Z);
    cp.kind = cudaMemcpyHostToDevice;
    cudaMemcpy3D(&cp);
    cudaResourceDesc rd{};
    rd.resType = cudaResourceTypeArray;
    rd.res.array.array = arr;
    cudaTextureDesc td{};
    for (int i = 0; i < 3; ++i) td.addressMode[i] = cudaAddressModeClamp;
    td.filterMode = cudaFilterModeLinear;
    td.readMode = cudaReadModeElementType;
    cudaTextureObject_t t;
    cudaCreateTextureObject(&t, &rd, &td, nullptr);
    unsigned long long *bad;
    cudaMalloc(&bad, 64 * sizeof(unsigned long long));
    cudaMemset(bad, 0, 64 * sizeof(unsigned long long));
    probe<<<N / 256, 256>>>(t, bad);
    unsigned long long b[64];
    cudaMemcpy(b, bad, sizeof b, cudaMemcpyDeviceToHost);
    cudaDeviceProp prop;
    cudaGetDeviceProperties(&prop, 0);
    printf("device %s, %d samples per variant (half of them within 1e-4 texel of a 1/256 weight step)\n", prop.name, N);
    printf("shift (texels)      %8d %8d %8d %8d\n", 64, 64 * 15, 64 * 31, 64 * 62);
    printf("raw                 %8llu %8llu %8llu %8llu\n", b[0], b[1], b[2], b[3]);
    for (int s = 8; s <= 14; ++s)
        printf("floor 2^-%-2d         %8llu %8llu %8llu %8llu\n", s, b[4 + 4 * (s - 8)], b[5 + 4 * (s - 8)], b[6 + 4 * (s - 8)], b[7 + 4 * (s - 8)]);
    printf("round 2^-8          %8llu %8llu %8llu %8llu\n", b[44], b[45], b[46], b[47]);
    printf("snapped             %8llu %8llu %8llu %8llu\n", b[48], b[49], b[50], b[51]);
    printf("clamp low x<0.5 vs 0.5: %llu; high x>n-0.5 vs n-0.5: %llu\n", b[40], b[41]);
    return 0;
}
