// Which float arithmetic reproduces the texture unit's trilinear filter bit for bit, at
// coordinates on the unit's 1/256 lattice (march.cuh, hw_snap)? Random 8^3 textures (float,
// and 8-bit normalised), random snapped coordinates; each candidate blends the 8 texels with
// the exact weights in its own order and form. Prints, per texture type and candidate, the
// share of samples it matches exactly and its largest difference.
//   nvcc -O3 -arch=sm_90 -o /tmp/hwa bench/probes/hw_filter_arith.cu && /tmp/hwa
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <cuda_runtime.h>

constexpr int N = 8, S = 1 << 20, K = 15;
__device__ bool MEASURED = false;

__device__ float lerp_a(float a, float b, float w) { return __fadd_rn(a, __fmul_rn(w, __fsub_rn(b, a))); }
__device__ float lerp_f(float a, float b, float w) { return fmaf(w, b - a, a); }
__device__ float lerp_c(float a, float b, float w) { return __fadd_rn(__fmul_rn(1.0f - w, a), __fmul_rn(w, b)); }
__device__ float lerp_d(float a, float b, float w) { return fmaf(w, b, __fmul_rn(1.0f - w, a)); }
__device__ float lerp_e(float a, float b, float w) { return fmaf(1.0f - w, a, __fmul_rn(w, b)); }

template <typename L>
__device__ float tri(const float c[8], float wx, float wy, float wz, L lerp, bool zyx) {
    if (!zyx) {
        float c00 = lerp(c[0], c[1], wx), c10 = lerp(c[2], c[3], wx), c01 = lerp(c[4], c[5], wx), c11 = lerp(c[6], c[7], wx);
        return lerp(lerp(c00, c10, wy), lerp(c01, c11, wy), wz);
    }
    float a = lerp(c[0], c[4], wz), b = lerp(c[1], c[5], wz), d = lerp(c[2], c[6], wz), e = lerp(c[3], c[7], wz);
    return lerp(lerp(a, d, wy), lerp(b, e, wy), wx);
}

// Sum of the eight weighted texels, weights as products (x * y * z), in index order.
__device__ float weighted(const float c[8], float wx, float wy, float wz, bool fused) {
    float s = 0.0f;
    for (int i = 0; i < 8; ++i) {
        float w = __fmul_rn(__fmul_rn((i & 1) ? wx : 1.0f - wx, (i & 2) ? wy : 1.0f - wy), (i & 4) ? wz : 1.0f - wz);
        s = fused ? fmaf(w, c[i], s) : __fadd_rn(s, __fmul_rn(w, c[i]));
    }
    return s;
}

// The unit's own weight on each axis, read from float ramps (texel value = its index on that axis).
__device__ cudaTextureObject_t ramp[3];

#include <cuda_fp16.h>
// Corner weights as products, each rounded to 1/256 (mode 0 floor, 1 nearest), or the xy
// product rounded before z (mode 2).
__device__ float qsum(const float c[8], float wx, float wy, float wz, int mode) {
    float s = 0.0f;
    for (int i = 0; i < 8; ++i) {
        float a = (i & 1) ? wx : 1.0f - wx, b = (i & 2) ? wy : 1.0f - wy, d = (i & 4) ? wz : 1.0f - wz;
        float w;
        if (mode == 0) w = floorf(a * b * d * 256.0f) / 256.0f;
        else if (mode == 1) w = rintf(a * b * d * 256.0f) / 256.0f;
        else w = rintf(rintf(a * b * 256.0f) / 256.0f * d * 256.0f) / 256.0f;
        s += w * c[i];
    }
    return s;
}
__device__ float h(float v) { return __half2float(__float2half_rn(v)); }
__device__ float lerp_h(float a, float b, float w) { return h(a + w * (b - a)); }

template <typename T>
__global__ void probe(cudaTextureObject_t lin, const float *texel, const float *coords, unsigned *match, float *maxd) {
    int i = blockIdx.x * blockDim.x + threadIdx.x;
    if (i >= S) return;
    float x = coords[3 * i], y = coords[3 * i + 1], z = coords[3 * i + 2];
    float hw = tex3D<float>(lin, x, y, z);
    float qx = x - 0.5f, qy = y - 0.5f, qz = z - 0.5f;
    int ix = int(floorf(qx)), iy = int(floorf(qy)), iz = int(floorf(qz));
    float wx = qx - ix, wy = qy - iy, wz = qz - iz;
    if (MEASURED) {
        wx = tex3D<float>(ramp[0], x, y, z) - float(ix);
        wy = tex3D<float>(ramp[1], x, y, z) - float(iy);
        wz = tex3D<float>(ramp[2], x, y, z) - float(iz);
        if (i < 8) printf("x %.8f q-frac %.8f unit weight %.8f (x256 %.4f)\n", x, qx - ix, wx, wx * 256.0f);
    }
    float c[8];
    for (int k = 0; k < 8; ++k) {
        int xx = min(max(ix + (k & 1), 0), N - 1), yy = min(max(iy + ((k >> 1) & 1), 0), N - 1), zz = min(max(iz + ((k >> 2) & 1), 0), N - 1);
        c[k] = texel[(zz * N + yy) * N + xx];
    }
    float cand[K] = {tri(c, wx, wy, wz, lerp_a, false), tri(c, wx, wy, wz, lerp_f, false), tri(c, wx, wy, wz, lerp_c, false),
                     tri(c, wx, wy, wz, lerp_d, false), tri(c, wx, wy, wz, lerp_e, false), tri(c, wx, wy, wz, lerp_a, true),
                     tri(c, wx, wy, wz, lerp_f, true), tri(c, wx, wy, wz, lerp_c, true), weighted(c, wx, wy, wz, false),
                     weighted(c, wx, wy, wz, true), qsum(c, wx, wy, wz, 0), qsum(c, wx, wy, wz, 1), qsum(c, wx, wy, wz, 2),
                     tri(c, wx, wy, wz, lerp_h, false), 0.0f};
    {
        float ch[8];
        for (int k = 0; k < 8; ++k) ch[k] = h(c[k]);
        cand[13] = tri(ch, wx, wy, wz, lerp_a, false);
    }
    if (i < 4) printf("hw %.9g exact %.9g wx %g wy %g wz %g c %g %g %g %g %g %g %g %g\n", hw, cand[0], wx, wy, wz, c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]);
    for (int k = 0; k < K; ++k) {
        if (cand[k] == hw) atomicAdd(match + k, 1u);
        float d = fabsf(cand[k] - hw);
        atomicMax(reinterpret_cast<int *>(maxd + k), __float_as_int(d));
    }
}

// The texels as the unit converts them (a point-filtered read of the same array).
__global__ void texels(cudaTextureObject_t pt, float *out) {
    int i = blockIdx.x * blockDim.x + threadIdx.x;
    if (i >= N * N * N) return;
    out[i] = tex3D<float>(pt, float(i % N) + 0.5f, float(i / N % N) + 0.5f, float(i / (N * N)) + 0.5f);
}

// An (N, N, N) array of the host's texels and a texture over it (clamp, unnormalised).
static cudaArray_t upload(const void *host, cudaChannelFormatDesc ch, size_t elem) {
    cudaArray_t arr;
    cudaMalloc3DArray(&arr, &ch, make_cudaExtent(N, N, N));
    cudaMemcpy3DParms cp{};
    cp.srcPtr = make_cudaPitchedPtr(const_cast<void *>(host), N * elem, N, N);
    cp.dstArray = arr;
    cp.extent = make_cudaExtent(N, N, N);
    cp.kind = cudaMemcpyHostToDevice;
    cudaMemcpy3D(&cp);
    return arr;
}

static cudaTextureObject_t texture(cudaArray_t arr, cudaTextureFilterMode filter, cudaTextureReadMode mode) {
    cudaResourceDesc rd{};
    rd.resType = cudaResourceTypeArray;
    rd.res.array.array = arr;
    cudaTextureDesc td{};
    for (int i = 0; i < 3; ++i) td.addressMode[i] = cudaAddressModeClamp;
    td.filterMode = filter;
    td.readMode = mode;
    cudaTextureObject_t t;
    cudaCreateTextureObject(&t, &rd, &td, nullptr);
    return t;
}

template <typename T>
void run(const char *name, cudaChannelFormatDesc ch, cudaTextureReadMode mode) {
    T host[N * N * N];
    float texel[N * N * N];
    srand(7);
    for (int i = 0; i < N * N * N; ++i) {
        if constexpr (sizeof(T) == 1) { host[i] = T(rand() & 255); texel[i] = float(host[i]) / 255.0f; }
        else { host[i] = T(float(rand()) / RAND_MAX * 10.0f - 2.0f); texel[i] = float(host[i]); }
    }
    cudaArray_t arr = upload(host, ch, sizeof(T));
    cudaTextureObject_t tex = texture(arr, cudaFilterModeLinear, mode);
    float *coords_h = new float[3 * S];
    for (int i = 0; i < 3 * S; ++i) coords_h[i] = 0.5f + float(rand() % (7 * 256)) / 256.0f;
    float *dt, *dc, *dm;
    unsigned *dmatch;
    cudaMalloc(&dt, sizeof(texel));
    cudaMalloc(&dc, 3 * S * sizeof(float));
    cudaMalloc(&dm, K * sizeof(float));
    cudaMalloc(&dmatch, K * sizeof(unsigned));
    cudaMemcpy(dt, texel, sizeof(texel), cudaMemcpyHostToDevice);
    cudaTextureObject_t pt = texture(arr, cudaFilterModePoint, mode);
    float conv[N * N * N];
    texels<<<(N * N * N + 255) / 256, 256>>>(pt, dt);
    cudaMemcpy(conv, dt, sizeof(conv), cudaMemcpyDeviceToHost);
    int same = 0;
    for (int i = 0; i < N * N * N; ++i) same += conv[i] == texel[i];
    printf("%s: %d of %d texels read as v / 255 (float) or v\n", name, same, N * N * N);
    cudaMemcpy(dc, coords_h, 3 * S * sizeof(float), cudaMemcpyHostToDevice);
    cudaMemset(dm, 0, K * sizeof(float));
    cudaMemset(dmatch, 0, K * sizeof(unsigned));
    probe<T><<<(S + 255) / 256, 256>>>(tex, dt, dc, dmatch, dm);
    cudaDeviceSynchronize();
    unsigned match[K];
    float maxd[K];
    cudaMemcpy(match, dmatch, sizeof(match), cudaMemcpyDeviceToHost);
    cudaMemcpy(maxd, dm, sizeof(maxd), cudaMemcpyDeviceToHost);
    const char *names[K] = {"xyz a+w(b-a)", "xyz fma(w,b-a,a)", "xyz (1-w)a+wb", "xyz fma(w,b,(1-w)a)", "xyz fma(1-w,a,wb)",
                            "zyx a+w(b-a)", "zyx fma", "zyx (1-w)a+wb", "sum w_i c_i", "sum fma w_i c_i",
                            "sum floor256(w) c", "sum round256(w) c", "sum round256(xy)z", "xyz lerp to half", "half texels xyz"};
    for (int k = 0; k < K - 1; ++k) printf("%s %-22s match %.6f max |d| %.3g\n", name, names[k], double(match[k]) / S, maxd[k]);
    printf("%s: %s\n", name, cudaGetErrorString(cudaGetLastError()));
}

static cudaTextureObject_t ramp_texture(int axis) {
    static float v[3][N * N * N];
    for (int i = 0; i < N * N * N; ++i) v[axis][i] = float(axis == 0 ? i % N : axis == 1 ? i / N % N : i / (N * N));
    return texture(upload(v[axis], cudaCreateChannelDesc<float>(), sizeof(float)), cudaFilterModeLinear,
                   cudaReadModeElementType);
}

int main() {
    cudaTextureObject_t r[3] = {ramp_texture(0), ramp_texture(1), ramp_texture(2)};
    cudaMemcpyToSymbol(ramp, r, sizeof(r));
    for (int m = 0; m < 2; ++m) {
        bool b = m == 1;
        cudaMemcpyToSymbol(MEASURED, &b, sizeof(b));
        printf("== weights %s\n", b ? "as the unit blends the ramps" : "frac(x - 0.5)");
        run<float>("float", cudaCreateChannelDesc<float>(), cudaReadModeElementType);
        run<unsigned char>("unorm8", cudaCreateChannelDesc<unsigned char>(), cudaReadModeNormalizedFloat);
    }
    return 0;
}
