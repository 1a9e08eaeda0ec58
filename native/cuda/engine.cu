// Device state of the CUDA engine: what stays on the card between frames, and the one
// launch path every frame goes through.
#include <cuda_runtime.h>

#include <algorithm>
#include <cstring>
#include <string>

#include "../src/range_tree.h"
#include "engine.h"
#include "kernels.cuh"

namespace hyvol {
namespace {

void check(cudaError_t e, const char *what) {
    if (e == cudaSuccess) return;
    cudaGetLastError();  // clear the sticky-free error so the next call starts clean
    std::string msg = std::string(what) + ": " + cudaGetErrorString(e);
    if (e == cudaErrorMemoryAllocation) throw DeviceOutOfMemory("out of GPU memory (" + msg + ")");
    throw DeviceFailure("CUDA error in " + msg);
}

void *device_alloc(size_t bytes, const char *what) {
    void *p = nullptr;
    check(cudaMalloc(&p, bytes ? bytes : 1), what);
    return p;
}

KernelFn kernel_for(int method, bool hw, bool count, int type, int pool, bool blocks, bool skip) {
    switch (method) {
    case NAIVE: return kernel_naive(hw, count, type, pool);
    case GRID: return kernel_grid(hw, count, type, pool);
    case KD_SHALLOW: return kernel_kd_shallow(hw, count, type, pool);
    case KD_DEEP: return kernel_kd_deep(hw, count, type, pool);
    case HYBRID_MM: return kernel_hybrid_mm(hw, count, type, pool);
    case HYBRID_PC:
        if (blocks) return kernel_hybrid_pc_blocks(hw, count, type, pool);
        return skip ? kernel_hybrid_pc_skip(hw, count, type, pool) : kernel_hybrid_pc(hw, count, type, pool);
    default: throw DeviceFailure("unknown method id " + std::to_string(method));
    }
}

size_t voxel_size(int type) { return type == U8 ? 1 : (type == F32 ? 4 : 2); }

}  // namespace

bool device_status(std::string &why) {
    int n = 0;
    cudaError_t e = cudaGetDeviceCount(&n);
    if (e != cudaSuccess) {
        cudaGetLastError();
        why = cudaGetErrorString(e);
        return false;
    }
    if (n == 0) {
        why = "no CUDA device";
        return false;
    }
    void *p = nullptr;
    e = cudaMalloc(&p, 16);
    if (e != cudaSuccess) {
        cudaGetLastError();
        why = std::string("the CUDA device does not work: ") + cudaGetErrorString(e);
        return false;
    }
    cudaFree(p);
    why = "ok";
    return true;
}

bool device_memory(size_t &free_bytes, size_t &total_bytes) {
    free_bytes = total_bytes = 0;
    if (cudaMemGetInfo(&free_bytes, &total_bytes) == cudaSuccess) return true;
    cudaGetLastError();
    return false;
}

std::string device_name() {
    cudaDeviceProp prop{};
    int dev = 0;
    if (cudaGetDevice(&dev) != cudaSuccess || cudaGetDeviceProperties(&prop, dev) != cudaSuccess) return "none";
    return prop.name;
}

HostFrames::~HostFrames() {
    for (auto &f : free_) cudaFreeHost(f.second);
}

float *HostFrames::take(size_t bytes) {
    {
        std::lock_guard<std::mutex> lock(m_);
        // The smallest kept buffer that fits: a viewport's coarse and full frames differ in size.
        size_t best = free_.size();
        for (size_t i = 0; i < free_.size(); ++i)
            if (free_[i].first >= bytes && (best == free_.size() || free_[i].first < free_[best].first)) best = i;
        if (best < free_.size()) {
            float *p = free_[best].second;
            kept_ -= free_[best].first;
            free_.erase(free_.begin() + std::ptrdiff_t(best));
            return p;
        }
    }
    void *p = nullptr;
    cudaError_t e = cudaMallocHost(&p, bytes ? bytes : 1);
    if (e != cudaSuccess) {
        cudaGetLastError();
        throw DeviceOutOfMemory(std::string("out of page-locked host memory for a frame (") + cudaGetErrorString(e) + ")");
    }
    return static_cast<float *>(p);
}

void HostFrames::give(float *p, size_t bytes) {
    {
        std::lock_guard<std::mutex> lock(m_);
        if (kept_ + bytes <= kKeepBytes) {
            free_.emplace_back(bytes, p);
            kept_ += bytes;
            return;
        }
    }
    cudaFreeHost(p);
}

Engine::Engine() {
    cudaEvent_t a, b;
    check(cudaEventCreate(&a), "cudaEventCreate");
    check(cudaEventCreate(&b), "cudaEventCreate");
    start_ = a;
    stop_ = b;
    // A blocking stream: it waits for the uploads, which run on the default stream.
    cudaStream_t m;
    check(cudaStreamCreate(&m), "cudaStreamCreate");
    march_stream_ = m;
}

Engine::~Engine() {
    release_volume();
    release_tf();
    for (auto &b : buffers_) cudaFree(b);
    cudaFree(out_);
    cudaEventDestroy(static_cast<cudaEvent_t>(start_));
    cudaEventDestroy(static_cast<cudaEvent_t>(stop_));
    cudaStreamDestroy(static_cast<cudaStream_t>(march_stream_));
}

void Engine::release_volume() {
    if (vol_tex_) cudaDestroyTextureObject(vol_tex_);
    if (atlas_pt_tex_) cudaDestroyTextureObject(atlas_pt_tex_);
    atlas_pt_tex_ = 0;
    if (vol_array_) cudaFreeArray(static_cast<cudaArray_t>(vol_array_));
    cudaFree(voxels_);
    vol_tex_ = 0;
    vol_array_ = voxels_ = nullptr;
    voxel_bytes_ = array_bytes_ = 0;
    for (auto &t : pool_tables_) {
        cudaFree(t);
        t = nullptr;
    }
    pool_table_bytes_ = 0;
    pool_ = false;
}

void Engine::release_tf() {
    if (tf_tex_) cudaDestroyTextureObject(tf_tex_);
    if (tf_array_) cudaFreeArray(static_cast<cudaArray_t>(tf_array_));
    cudaFree(tf_table_);
    tf_tex_ = 0;
    tf_array_ = tf_table_ = nullptr;
}

void Engine::set_geometry(int type, int nx, int ny, int nz, const double spacing[3]) {
    vol_.nx = nx;
    vol_.ny = ny;
    vol_.nz = nz;
    vol_.type = type;
    vol_.extent = {float(nx * spacing[0]), float(ny * spacing[1]), float(nz * spacing[2])};
    vol_.inv_spacing = {float(1.0 / spacing[0]), float(1.0 / spacing[1]), float(1.0 / spacing[2])};
    for (int a = 0; a < 3; ++a) spacing_[a] = float(spacing[a]);
    // Normalised reads return v / 255, v / 65535, v / 32767 (int16: -32768 reads as -1).
    vol_.hw_scale = type == U8 ? 255.0f : type == U16 ? 65535.0f : type == I16 ? 32767.0f : 1.0f;
}

// A texture over a 3-D array with clamp addressing, unnormalised coordinates.
static cudaTextureObject_t array_texture(cudaArray_t arr, cudaTextureFilterMode filter, cudaTextureReadMode read) {
    cudaResourceDesc rd{};
    rd.resType = cudaResourceTypeArray;
    rd.res.array.array = arr;
    cudaTextureDesc td{};
    for (int i = 0; i < 3; ++i) td.addressMode[i] = cudaAddressModeClamp;
    td.filterMode = filter;
    td.readMode = read;
    td.normalizedCoords = 0;
    cudaTextureObject_t tex = 0;
    check(cudaCreateTextureObject(&tex, &rd, &td, nullptr), "cudaCreateTextureObject(volume)");
    return tex;
}

// A 3-D texture of (nx, ny, nz) voxels with the hardware trilinear filter and clamp addressing.
void Engine::upload_texture(const void *data, int type, int nx, int ny, int nz) {
    cudaChannelFormatDesc ch = type == U8    ? cudaCreateChannelDesc<unsigned char>()
                               : type == U16 ? cudaCreateChannelDesc<unsigned short>()
                               : type == I16 ? cudaCreateChannelDesc<short>()
                               : type == F16 ? cudaCreateChannelDescHalf()
                                             : cudaCreateChannelDesc<float>();
    cudaArray_t arr = nullptr;
    check(cudaMalloc3DArray(&arr, &ch, make_cudaExtent(nx, ny, nz)), "cudaMalloc3DArray(volume)");
    vol_array_ = arr;
    size_t bytes = size_t(nx) * ny * nz * voxel_size(type);
    array_bytes_ = bytes;
    cudaMemcpy3DParms cp{};
    cp.srcPtr = make_cudaPitchedPtr(const_cast<void *>(data), nx * voxel_size(type), nx, ny);
    cp.dstArray = arr;
    cp.extent = make_cudaExtent(nx, ny, nz);
    cp.kind = cudaMemcpyHostToDevice;
    check(cudaMemcpy3D(&cp), "cudaMemcpy3D(volume)");
    bytes_uploaded_ += bytes;
    vol_tex_ = array_texture(arr, cudaFilterModeLinear,
                             type == F32 || type == F16 ? cudaReadModeElementType : cudaReadModeNormalizedFloat);
}

void Engine::upload_table(int which, const void *data, size_t bytes) {
    pool_tables_[which] = device_alloc(bytes, "cudaMalloc(pool table)");
    pool_table_bytes_ += bytes;
    if (bytes) check(cudaMemcpy(pool_tables_[which], data, bytes, cudaMemcpyHostToDevice), "cudaMemcpy(pool table)");
    bytes_uploaded_ += bytes;
}

void Engine::set_volume(const void *data, int type, int nx, int ny, int nz, const double spacing[3],
                        bool texture, bool linear) {
    release_volume();
    set_geometry(type, nx, ny, nz, spacing);
    size_t bytes = size_t(nx) * ny * nz * voxel_size(type);
    try {
        if (linear) {
            voxels_ = device_alloc(bytes, "cudaMalloc(volume)");
            check(cudaMemcpy(voxels_, data, bytes, cudaMemcpyHostToDevice), "cudaMemcpy(volume)");
            voxel_bytes_ = bytes;
            bytes_uploaded_ += bytes;
        }
        if (texture) upload_texture(data, type, nx, ny, nz);
    } catch (...) {
        release_volume();
        throw;
    }
}

void Engine::set_pool(const PoolUpload &p) {
    // The kernels index the tables with 32-bit arithmetic (march.cuh, pool_entry).
    const size_t top_entries = size_t(p.regions[0]) * p.regions[1] * p.regions[2];
    if (std::max({top_entries, p.payload ? p.sw_sub_n : 0, p.atlas ? p.hw_sub_n : 0}) >> 32)
        throw DeviceFailure("the pool's table has 2^32 entries or more");
    release_volume();
    set_geometry(p.type, p.dims[0], p.dims[1], p.dims[2], p.spacing);
    const int tile = p.atlas ? p.atlas_tile : 1;
    pool_desc_ = {p.shift, p.regions[0], p.regions[1], p.background, kPoolBrick * tile + 1, kPoolBrick * tile - 1};
    const size_t top_n = size_t(p.regions[0]) * p.regions[1] * p.regions[2];
    try {
        if (p.payload) {
            const size_t bytes = p.payload_voxels * voxel_size(p.type);
            voxels_ = device_alloc(bytes, "cudaMalloc(pool)");
            if (bytes) check(cudaMemcpy(voxels_, p.payload, bytes, cudaMemcpyHostToDevice), "cudaMemcpy(pool)");
            voxel_bytes_ = bytes;
            bytes_uploaded_ += bytes;
            upload_table(SW_TOP, p.sw_top, top_n * sizeof(int));
            upload_table(SW_SUB, p.sw_sub, p.sw_sub_n * sizeof(int));
            upload_table(SW_MASK, p.mask, p.records * sizeof(unsigned long long));
            upload_table(SW_BASE, p.base, p.records * 8 * sizeof(int));
        }
        if (p.atlas) {
            upload_texture(p.atlas, p.type, p.atlas_dims[0], p.atlas_dims[1], p.atlas_dims[2]);
            // The same texels, read one by one as stored, for the sw filter's own blend.
            atlas_pt_tex_ = array_texture(static_cast<cudaArray_t>(vol_array_), cudaFilterModePoint,
                                          cudaReadModeElementType);
            upload_table(HW_TOP, p.hw_top, top_n * sizeof(int));
            upload_table(HW_SUB, p.hw_sub, p.hw_sub_n * sizeof(int));
        }
        pool_ = true;
    } catch (...) {
        release_volume();
        throw;
    }
}

void Engine::set_tf(const float *rgba, int n, float vmin, float vmax) {
    release_tf();
    tf_.n = n;
    tf_.vmin = vmin;
    tf_.scale = tf_scale(n, vmin, vmax);
    tf_.floor = tf_floor(rgba + 3, 4, n, vmin, tf_.scale);
    size_t bytes = size_t(n) * 4 * sizeof(float);
    tf_table_ = device_alloc(bytes, "cudaMalloc(tf)");
    check(cudaMemcpy(tf_table_, rgba, bytes, cudaMemcpyHostToDevice), "cudaMemcpy(tf)");
    cudaChannelFormatDesc ch = cudaCreateChannelDesc<float4>();
    cudaArray_t arr = nullptr;
    check(cudaMallocArray(&arr, &ch, n, 0), "cudaMallocArray(tf)");
    tf_array_ = arr;
    check(cudaMemcpy2DToArray(arr, 0, 0, rgba, bytes, bytes, 1, cudaMemcpyHostToDevice), "cudaMemcpyToArray(tf)");
    bytes_uploaded_ += 2 * bytes;
    cudaResourceDesc rd{};
    rd.resType = cudaResourceTypeArray;
    rd.res.array.array = arr;
    cudaTextureDesc td{};
    td.addressMode[0] = cudaAddressModeClamp;
    td.filterMode = cudaFilterModeLinear;
    td.readMode = cudaReadModeElementType;
    td.normalizedCoords = 1;
    cudaTextureObject_t tex = 0;
    check(cudaCreateTextureObject(&tex, &rd, &td, nullptr), "cudaCreateTextureObject(tf)");
    tf_tex_ = tex;
}

void Engine::set_buffer(int which, const void *data, size_t bytes) {
    if (which < 0 || which >= N_BUFFERS) throw DeviceFailure("unknown buffer id");
    if (bytes > buffer_bytes_[which] || !buffers_[which]) {
        // Until the new contents are in, the counts that index this buffer must not reach
        // past it (a failed allocation leaves it null).
        if (which == NODES) node_bytes_ = 0;
        if (which == LEAVES) n_leaves_ = 0;
        cudaFree(buffers_[which]);
        buffers_[which] = nullptr;
        buffer_bytes_[which] = 0;
        buffers_[which] = device_alloc(bytes, "cudaMalloc(index)");
        buffer_bytes_[which] = bytes;
    }
    if (bytes) check(cudaMemcpy(buffers_[which], data, bytes, cudaMemcpyHostToDevice), "cudaMemcpy(index)");
    if (which == NODES) node_bytes_ = bytes;
    bytes_uploaded_ += bytes;
}

void Engine::set_grid(int gx, int gy, int gz, int tree_p) {
    grid_.gx = gx;
    grid_.gy = gy;
    grid_.gz = gz;
    // 16 * spacing, as the Warp backend has it: exact in float, so both put the faces on the same floats.
    grid_.cell = {kCell * spacing_[0], kCell * spacing_[1], kCell * spacing_[2]};
    grid_.sub_cell = {kSubCell * spacing_[0], kSubCell * spacing_[1], kSubCell * spacing_[2]};
    grid_.bx = (gx + kCellBlock - 1) / kCellBlock;
    grid_.by = (gy + kCellBlock - 1) / kCellBlock;
    grid_.bz = (gz + kCellBlock - 1) / kCellBlock;
    constexpr float kBlock = float(kCellBlock * kCell);
    grid_.block = {kBlock * spacing_[0], kBlock * spacing_[1], kBlock * spacing_[2]};
    grid_.tree_p = tree_p;
}

size_t Engine::device_bytes() const {
    size_t s = voxel_bytes_ + array_bytes_ + pool_table_bytes_ + out_bytes_;
    for (size_t b : buffer_bytes_) s += b;
    return s;
}

// Clears the pixels of dirty outside lit: those an earlier frame may have left non-zero
// where no ray of this one can reach (counters null when off).
static __global__ void clear_unlit(float4 *image, int *samples, int *steps, int *nonempty, int width, PixelRect dirty,
                            PixelRect lit) {
    int ix = dirty.x0 + int(blockIdx.x * blockDim.x + threadIdx.x);
    int iy = dirty.y0 + int(blockIdx.y * blockDim.y + threadIdx.y);
    if (ix >= dirty.x1 || iy >= dirty.y1) return;
    if (ix >= lit.x0 && ix < lit.x1 && iy >= lit.y0 && iy < lit.y1) return;
    size_t o = size_t(iy) * width + ix;
    image[o] = make_float4(0.0f, 0.0f, 0.0f, 0.0f);
    if (samples) samples[o] = steps[o] = nonempty[o] = 0;
}

float Engine::render(const FrameDesc &f, const PixelRect &rect, int method, bool hw, float *image, int *samples,
                     int *steps, int *nonempty) {
    if (hw ? !vol_tex_ : !(voxels_ || atlas_pt_tex_)) throw DeviceFailure("the volume is not on the device for this filter");
    if (!tf_table_ || !tf_tex_) throw DeviceFailure("the transfer function is not on the device");
    if (method < 0 || method >= N_METHODS) throw DeviceFailure("unknown method id " + std::to_string(method));
    for (int b = 0; b < N_BUFFERS; ++b) {
        if (!(kNeeds[method] & buffer_bit(Buffer(b))) || buffers_[b]) continue;
        if ((b == LEAVES && n_leaves_ == 0) || (b == NODES && node_bytes_ == 0)) continue;  // a TF with nothing visible
        throw DeviceFailure(std::string("the ") + kBufferNames[b] + " are not on the device for " + kMethodNames[method]);
    }
    bool count = samples && steps && nonempty;
    size_t px = size_t(f.width) * f.height;
    size_t need = px * (sizeof(float4) + (count ? 3 * sizeof(int) : 0));
    if (need > out_bytes_) {
        cudaFree(out_);
        out_ = nullptr;
        out_bytes_ = 0;
        out_ = device_alloc(need, "cudaMalloc(image)");
        out_bytes_ = need;
        dirty_size_[0] = dirty_size_[1] = -1;
    }
    const dim3 block(kBlockX, kBlockY);
    // The lit pixels, their origin on the whole frame's lattice of blocks, so that each block
    // marches the pixels it would in a launch over the whole frame (off it, nbody 2048^3's
    // frame took 8 % longer, not 4 % less).
    PixelRect lit{std::max(rect.x0, 0), std::max(rect.y0, 0), std::min(rect.x1, f.width), std::min(rect.y1, f.height)};
    if (lit.x0 >= lit.x1 || lit.y0 >= lit.y1) lit = PixelRect{0, 0, 0, 0};  // no ray meets the box
    lit.x0 -= lit.x0 % int(block.x);
    lit.y0 -= lit.y0 % int(block.y);
    LaunchArgs A{};
    A.f = f;
    A.lit = lit;
    A.vol = vol_;
    A.tf = tf_;
    A.grid = grid_;
    A.voxels = voxels_;
    A.vol_tex = vol_tex_;
    A.pool = pool_desc_;
    const bool atlas = hw || atlas_pt_tex_;  // the sw filter reads the atlas's texels where it is up
    A.pool_top = static_cast<const int *>(pool_tables_[atlas ? HW_TOP : SW_TOP]);
    A.pool_sub = static_cast<const int *>(pool_tables_[atlas ? HW_SUB : SW_SUB]);
    A.atlas_pt_tex = atlas_pt_tex_;
    A.pool_mask = static_cast<const unsigned long long *>(pool_tables_[SW_MASK]);
    A.pool_base = static_cast<const int4 *>(pool_tables_[SW_BASE]);
    A.tf_table = static_cast<const float4 *>(tf_table_);
    A.tf_tex = tf_tex_;
    A.leaves = static_cast<const float *>(buffers_[LEAVES]);
    A.n_leaves = n_leaves_;
    A.nodes = static_cast<const int *>(buffers_[NODES]);
    A.n_nodes = int(node_bytes_ / (8 * sizeof(int)));
    A.submask = static_cast<const unsigned long long *>(buffers_[SUBMASK]);
    A.blockmask = static_cast<const unsigned long long *>(buffers_[BLOCKMASK]);
    A.skip = static_cast<const unsigned char *>(buffers_[SKIP]);
    A.cellbox = static_cast<const unsigned *>(buffers_[CELLBOX]);
    A.minmax = static_cast<const float2 *>(buffers_[MINMAX]);
    A.tree = static_cast<const float *>(buffers_[TREE]);
    A.image = static_cast<float4 *>(out_);
    A.samples = count ? reinterpret_cast<int *>(A.image + px) : nullptr;
    A.steps = count ? A.samples + px : nullptr;
    A.nonempty = count ? A.steps + px : nullptr;

    const int held = !pool_ ? kPoolNone : atlas_pt_tex_ ? kPoolAtlas : kPoolCompact;
    KernelFn k = kernel_for(method, hw, count, vol_.type, held, f.blocks != 0, f.skip != 0);
    size_t smem = (method == GRID || method == HYBRID_MM) ? (2 * size_t(grid_.tree_p) - 1) * sizeof(float) : 0;
    if (smem > 48 * 1024)
        check(cudaFuncSetAttribute(k, cudaFuncAttributeMaxDynamicSharedMemorySize, int(smem)),
              "cudaFuncSetAttribute(range tree in shared memory)");
    // One launch for the frame's lit pixels, then one copy into the page-locked frame (HostFrames).
    // Marching in four bands of rows, each band's copy overlapping the next band's march, saved
    // 0.12-0.34 ms of a call but made the march itself 14-37 % slower, measured side by side
    // (one H200; 2160^2 and 1920x1080; nbody 1024^3, bonsai, aneurism).
    auto march = static_cast<cudaStream_t>(march_stream_);
    std::string what = std::string("march_kernel<") + kMethodNames[method] + (hw ? ", hw" : ", sw") +
                       (held == kPoolAtlas ? ", atlas" : held == kPoolCompact ? ", compact pool" : "") + ">";
    dim3 grid((lit.x1 - lit.x0 + block.x - 1) / block.x, (lit.y1 - lit.y0 + block.y - 1) / block.y);
    // Pixels no ray of this frame reaches are cleared only where an earlier frame may have left
    // them non-zero (a counted frame clears its counters whole), so a frame of a still camera
    // launches nothing for them: a thread per pixel, even one that only writes zeros, cost
    // about 0.03 ms of a 2160^2 frame (bench/probes/lit_pixels.py).
    const bool known = !count && dirty_size_[0] == f.width && dirty_size_[1] == f.height;
    const PixelRect dirty = known ? dirty_ : PixelRect{0, 0, f.width, f.height};
    const bool covered = dirty.x0 >= dirty.x1 || dirty.y0 >= dirty.y1 ||
                         (lit.x0 <= dirty.x0 && dirty.x1 <= lit.x1 && lit.y0 <= dirty.y0 && dirty.y1 <= lit.y1);
    dirty_size_[0] = dirty_size_[1] = -1;   // not known until the launches are through
    auto start = static_cast<cudaEvent_t>(start_), stop = static_cast<cudaEvent_t>(stop_);
    check(cudaEventRecord(start, march), "cudaEventRecord");
    if (!covered) {
        dim3 cb(32, 8), cg((dirty.x1 - dirty.x0 + cb.x - 1) / cb.x, (dirty.y1 - dirty.y0 + cb.y - 1) / cb.y);
        clear_unlit<<<cg, cb, 0, march>>>(A.image, A.samples, A.steps, A.nonempty, f.width, dirty, lit);
        check(cudaGetLastError(), "clear_unlit");
    }
    if (grid.x > 0 && grid.y > 0) {
        k<<<grid, block, smem, march>>>(A);
        check(cudaGetLastError(), what.c_str());
    }
    check(cudaEventRecord(stop, march), "cudaEventRecord");
    check(cudaMemcpyAsync(image, A.image, px * sizeof(float4), cudaMemcpyDeviceToHost, march),
          "cudaMemcpyAsync(image)");
    check(cudaEventSynchronize(stop), what.c_str());
    float ms = 0.0f;
    check(cudaEventElapsedTime(&ms, start, stop), "cudaEventElapsedTime");
    check(cudaStreamSynchronize(march), "cudaMemcpyAsync(image)");
    dirty_ = lit;
    dirty_size_[0] = f.width;
    dirty_size_[1] = f.height;
    if (count) {
        check(cudaMemcpy(samples, A.samples, px * sizeof(int), cudaMemcpyDeviceToHost), "cudaMemcpy(samples)");
        check(cudaMemcpy(steps, A.steps, px * sizeof(int), cudaMemcpyDeviceToHost), "cudaMemcpy(steps)");
        check(cudaMemcpy(nonempty, A.nonempty, px * sizeof(int), cudaMemcpyDeviceToHost), "cudaMemcpy(nonempty)");
    }
    return ms;
}

}  // namespace hyvol
