// The CUDA engine's host interface: plain C++, so the nanobind bindings (bindings.cpp)
// compile with the host compiler and never see CUDA headers.
#pragma once
#include <cstddef>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "params.h"

namespace hyvol {

// The device cannot hold what was asked of it; Python turns this into DeviceError.
struct DeviceOutOfMemory : std::runtime_error {
    using std::runtime_error::runtime_error;
};
// Any other CUDA failure (no driver, launch error), one line naming the call.
struct DeviceFailure : std::runtime_error {
    using std::runtime_error::runtime_error;
};

// (ok, reason): whether a CUDA device can be used here. Never throws.
bool device_status(std::string &why);
std::string device_name();
// Free and total bytes of the current device, for the budget checked before an upload.
// False (and zeros) where the device cannot say.
bool device_memory(size_t &free_bytes, size_t &total_bytes);


// Page-locked host buffers for finished frames. The card copies into them at full bus speed
// (a 1920x1080 float RGBA frame: 0.6 ms pinned, 2.5 ms pageable, and 50 ms into fresh pageable
// memory at 2160x2160 for its page faults; bench/probes/image_copy.cu), and the array that holds
// one gives it back here when it is freed, so a stream of frames allocates once. Shared by the
// engine and the arrays, which may outlive it.
class HostFrames {
public:
    ~HostFrames();
    float *take(size_t bytes);          // a buffer of at least `bytes`; throws DeviceOutOfMemory
    void give(float *p, size_t bytes);  // kept for reuse while under kKeepBytes, else freed
    static constexpr size_t kKeepBytes = size_t(512) << 20;

private:
    std::mutex m_;
    std::vector<std::pair<size_t, float *>> free_;
    size_t kept_ = 0;
};

class Engine {
public:
    Engine();
    ~Engine();
    Engine(const Engine &) = delete;
    Engine &operator=(const Engine &) = delete;

    // Volume (nz, ny, nx), x fastest. `texture` keeps a 3-D texture (hw filter),
    // `linear` a copy in linear memory (sw filter). The spacing comes in double so that the
    // extent, 1 / spacing and the cell size round to the floats the Warp backend gets.
    void set_volume(const void *data, int type, int nx, int ny, int nz, const double spacing[3],
                    bool texture, bool linear);
    // A brick pool (native/src/pool.h) of a volume of dims (nx, ny, nz): its atlas
    // (native/src/pool_atlas.h, atlas_dims texels) and table, which the hw filter filters and
    // the sw filter reads texel by texel; or, for the sw filter alone, the compact payload (kept
    // sub-bricks * 64 voxels) and records (native/src/pool_records.h) with their table
    // `sw_top`/`sw_sub`. Where both are given the sw filter reads the atlas. Both tables have
    // `regions` top entries (x, y, z) and the given sub entries.
    struct PoolUpload {
        int type;
        int dims[3];
        double spacing[3];
        float background;
        int shift;
        int regions[3];
        const int *sw_top, *sw_sub;
        size_t sw_sub_n;
        const void *payload;
        size_t payload_voxels;
        const unsigned long long *mask;  // per record: 8 bricks' kept 4^3 sub-bricks, and base (8 per record)
        const int *base;                 // their first sub-bricks' indices
        size_t records;
        const int *hw_top, *hw_sub;
        size_t hw_sub_n;
        const void *atlas;
        int atlas_dims[3];
        int atlas_tile;                  // bricks per atlas tile edge (1 or 2)
    };
    void set_pool(const PoolUpload &p);
    void set_tf(const float *rgba, int n, float vmin, float vmax);
    void set_buffer(int which, const void *data, size_t bytes);
    void set_grid(int gx, int gy, int gz, int tree_p);
    void set_leaf_count(int n) { n_leaves_ = n; }

    // Renders the frame into host arrays (image: width*height*4 floats; counters may be
    // null), marching only the pixels in lit and clearing those of the rest an earlier frame
    // may have left non-zero. Returns the time of the launches in milliseconds.
    float render(const FrameDesc &f, const PixelRect &lit, int method, bool hw, float *image, int *samples,
                 int *steps, int *nonempty);

    size_t bytes_uploaded() const { return bytes_uploaded_; }
    const std::shared_ptr<HostFrames> &frames() const { return frames_; }
    size_t device_bytes() const;

private:
    void release_volume();
    void set_geometry(int type, int nx, int ny, int nz, const double spacing[3]);
    void upload_texture(const void *data, int type, int nx, int ny, int nz);
    void upload_table(int which, const void *data, size_t bytes);
    void release_tf();
    VolumeDesc vol_{};
    TfDesc tf_{};
    GridDesc grid_{};
    float spacing_[3] = {1.0f, 1.0f, 1.0f};
    int n_leaves_ = 0;
    bool pool_ = false;              // voxels_ hold a pool's compact payload, or the texture its atlas
    PoolDesc pool_desc_{};
    enum { SW_TOP = 0, SW_SUB = 1, HW_TOP = 2, HW_SUB = 3, SW_MASK = 4, SW_BASE = 5 };
    void *pool_tables_[6] = {};
    size_t pool_table_bytes_ = 0;
    void *voxels_ = nullptr;         // linear copy
    void *vol_array_ = nullptr;      // cudaArray_t
    unsigned long long vol_tex_ = 0; // cudaTextureObject_t
    unsigned long long atlas_pt_tex_ = 0;  // the atlas read texel by texel (the sw filter on a pool)
    void *tf_table_ = nullptr;
    void *tf_array_ = nullptr;
    unsigned long long tf_tex_ = 0;
    void *buffers_[N_BUFFERS] = {};
    size_t buffer_bytes_[N_BUFFERS] = {};  // allocated
    size_t node_bytes_ = 0;                 // in use by the k-d tree
    void *out_ = nullptr;            // image + counters on the device
    size_t out_bytes_ = 0;
    // The image pixels of out_ the last frame may have left non-zero (its lit ones), for frames
    // of dirty_size_; outside them out_'s image is clear. dirty_size_ -1: not known.
    PixelRect dirty_{0, 0, 0, 0};
    int dirty_size_[2] = {-1, -1};
    size_t voxel_bytes_ = 0, array_bytes_ = 0;
    size_t bytes_uploaded_ = 0;
    void *start_ = nullptr, *stop_ = nullptr;  // cudaEvent_t
    void *march_stream_ = nullptr;  // cudaStream_t
    std::shared_ptr<HostFrames> frames_ = std::make_shared<HostFrames>();
};

}  // namespace hyvol
