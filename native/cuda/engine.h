// The CUDA engine's host interface: plain C++, so the nanobind bindings (bindings.cpp)
// compile with the host compiler and never see CUDA headers.
#pragma once
#include <cstddef>
#include <stdexcept>
#include <string>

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

// Index structures uploaded separately, so a TF change uploads only what changed.
enum Buffer : int { LEAVES = 0, NODES = 1, OCCUPIED = 2, MINMAX = 3, TREE = 4, N_BUFFERS = 5 };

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
    void set_tf(const float *rgba, int n, float vmin, float vmax);
    void set_buffer(int which, const void *data, size_t bytes);
    void set_grid(int gx, int gy, int gz, int tree_p);
    void set_leaf_count(int n) { n_leaves_ = n; }

    // Renders the frame into host arrays (image: width*height*4 floats; counters may be
    // null). Returns the kernel's time in milliseconds.
    float render(const FrameDesc &f, int method, bool hw, float *image, int *samples, int *steps,
                 int *nonempty);

    size_t bytes_uploaded() const { return bytes_uploaded_; }
    size_t device_bytes() const;

private:
    void release_volume();
    void release_tf();
    VolumeDesc vol_{};
    TfDesc tf_{};
    GridDesc grid_{};
    float spacing_[3] = {1.0f, 1.0f, 1.0f};
    int n_leaves_ = 0;
    void *voxels_ = nullptr;         // linear copy
    void *vol_array_ = nullptr;      // cudaArray_t
    unsigned long long vol_tex_ = 0; // cudaTextureObject_t
    void *tf_table_ = nullptr;
    void *tf_array_ = nullptr;
    unsigned long long tf_tex_ = 0;
    void *buffers_[N_BUFFERS] = {};
    size_t buffer_bytes_[N_BUFFERS] = {};  // allocated
    size_t node_bytes_ = 0;                 // in use by the k-d tree
    void *out_ = nullptr;            // image + counters on the device
    size_t out_bytes_ = 0;
    size_t voxel_bytes_ = 0, array_bytes_ = 0;
    size_t bytes_uploaded_ = 0;
    void *start_ = nullptr, *stop_ = nullptr;  // cudaEvent_t
};

}  // namespace hyvol
