// hyvol._cuda: the CUDA engine's Python surface (hyvol/rendering/cuda_backend.py is its one user).
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/array.h>

#include "../src/contract_export.h"
#include "engine.h"
#include "pieces.h"

namespace nb = nanobind;
using namespace nb::literals;

namespace {

// nb::ro: volumes are often read-only memory maps of raw files.
using HostArray = nb::ndarray<nb::numpy, nb::ro, nb::c_contig, nb::device::cpu>;
using FloatOut = nb::ndarray<float, nb::numpy, nb::c_contig, nb::device::cpu>;
using IntOut = nb::ndarray<int, nb::numpy, nb::c_contig, nb::device::cpu>;

int voxel_type(const HostArray &a) {
    nb::dlpack::dtype t = a.dtype();
    if (t == nb::dtype<uint8_t>()) return hyvol::U8;
    if (t == nb::dtype<uint16_t>()) return hyvol::U16;
    if (t == nb::dtype<int16_t>()) return hyvol::I16;
    if (t == nb::dtype<float>()) return hyvol::F32;
    if (t == nb::dlpack::dtype{uint8_t(nb::dlpack::dtype_code::Float), 16, 1}) return hyvol::F16;
    throw nb::type_error("volume must be uint8, uint16, int16, float16 or float32");
}

hyvol::Vec3 vec3(nb::handle h) {
    return {nb::cast<float>(h[0]), nb::cast<float>(h[1]), nb::cast<float>(h[2])};
}

}  // namespace

NB_MODULE(_cuda, m) {
    m.doc() = "hyvol's CUDA ray marcher (importable without a GPU; device_status() says whether it works)";
    nb::exception<hyvol::DeviceOutOfMemory>(m, "OutOfDeviceMemory", PyExc_MemoryError);
    nb::exception<hyvol::DeviceFailure>(m, "DeviceFailure", PyExc_RuntimeError);

    // Every call that can wait on the driver lets go of the interpreter: the first one creates
    // the CUDA context (a quarter of a second), and Blender's UI thread must not wait for it.
    m.def("device_status", []() {
        std::string why;
        bool ok;
        {
            nb::gil_scoped_release release;
            ok = hyvol::device_status(why);
        }
        return std::make_pair(ok, why);
    }, "(ok, reason): whether a CUDA device works here.");
    m.def("contract", &hyvol::contract_dict, "native/src/contract.h as this module was compiled with it.");
    m.def("device_name", []() {
        nb::gil_scoped_release release;
        return hyvol::device_name();
    });
    m.def("device_memory", []() -> nb::object {
        size_t free_bytes = 0, total_bytes = 0;
        bool ok;
        {
            nb::gil_scoped_release release;
            ok = hyvol::device_memory(free_bytes, total_bytes);
        }
        if (!ok) return nb::none();
        return nb::make_tuple(free_bytes, total_bytes);
    }, "(free, total) bytes of the current device, or None where it cannot say.");

    using F32In = nb::ndarray<const float, nb::c_contig, nb::device::cpu>;
    m.def("box_hits", [](F32In o, F32In d, nb::handle lo, nb::handle hi, FloatOut out) {
        const size_t n = o.ndim() == 2 ? o.shape(0) : 0;
        if (o.ndim() != 2 || o.shape(1) != 3 || d.ndim() != 2 || d.shape(0) != n || d.shape(1) != 3 ||
            out.ndim() != 2 || out.shape(0) != n || out.shape(1) != 2)
            throw nb::value_error("box_hits takes (n, 3) origins and directions and an (n, 2) output");
        float l[3], h[3];
        for (int a = 0; a < 3; ++a) { l[a] = nb::cast<float>(lo[a]); h[a] = nb::cast<float>(hi[a]); }
        nb::gil_scoped_release release;
        hyvol::box_hits(o.data(), d.data(), int(n), l, h, out.data());
    }, "o"_a, "d"_a, "lo"_a, "hi"_a, "out"_a,
       "Test hook: the kernels' ray-box clip (box_hit) of each ray in [0, 1e30], into out (n, 2).");
    m.def("range_maxes", [](F32In tree, int entries, float vmin, float vmax, F32In lo, F32In hi, FloatOut out) {
        const size_t n = lo.ndim() == 1 ? lo.shape(0) : 0;
        const size_t P = (tree.shape(0) + 1) / 2;
        if (tree.ndim() != 1 || (P & (P - 1)) != 0 || 2 * P - 1 != tree.shape(0) || entries < 1 || size_t(entries) > P)
            throw nb::value_error("range_maxes takes a range tree of 2P - 1 floats over at most P entries");
        if (lo.ndim() != 1 || hi.ndim() != 1 || hi.shape(0) != n || out.ndim() != 1 || out.shape(0) != n)
            throw nb::value_error("range_maxes takes lo, hi and out of one length");
        nb::gil_scoped_release release;
        hyvol::range_maxes(tree.data(), int(P), entries, vmin, vmax, lo.data(), hi.data(), int(n), out.data());
    }, "tree"_a, "entries"_a, "vmin"_a, "vmax"_a, "lo"_a, "hi"_a, "out"_a,
       "Test hook: the kernels' range-tree query (range_max) for each value span [lo, hi], into out.");

    nb::class_<hyvol::Engine>(m, "Engine")
        .def("__init__", [](hyvol::Engine *e) {
            nb::gil_scoped_release release;
            new (e) hyvol::Engine();
        })
        .def("set_volume", [](hyvol::Engine &e, HostArray data, nb::handle spacing, bool texture, bool linear) {
            if (data.ndim() != 3) throw nb::value_error("volume must be 3-D (nz, ny, nx)");
            double sp[3] = {nb::cast<double>(spacing[0]), nb::cast<double>(spacing[1]), nb::cast<double>(spacing[2])};
            int type = voxel_type(data);
            nb::gil_scoped_release release;
            e.set_volume(data.data(), type, int(data.shape(2)), int(data.shape(1)), int(data.shape(0)), sp,
                         texture, linear);
        }, "data"_a, "spacing"_a, "texture"_a, "linear"_a)
        .def("set_pool", [](hyvol::Engine &e, std::array<int, 3> dims, nb::handle spacing, float background, int shift,
                            std::array<int, 3> regions, nb::object sw, nb::object hw) {
            // sw: the compact pool (top, sub, payload, mask, base: the table and records as
            // pool_records gives them) or None; hw: the atlas (top, sub, atlas (z, y, x), tile), which both
            // filters read, or None. Both parts share the voxel type; a part's arrays stay alive for
            // the duration of the call.
            hyvol::Engine::PoolUpload p{};
            for (int a = 0; a < 3; ++a) {
                p.dims[a] = dims[a];
                p.regions[a] = regions[a];
                p.spacing[a] = nb::cast<double>(spacing[a]);
            }
            p.background = background;
            p.shift = shift;
            p.type = -1;
            const size_t top_n = size_t(regions[0]) * regions[1] * regions[2];
            using Table = nb::ndarray<const int32_t, nb::c_contig, nb::device::cpu>;
            Table tables[4];
            HostArray voxels[2];
            auto part = [&](nb::object o, int k, const char *what) {
                if (o.is_none()) return false;
                tables[2 * k] = nb::cast<Table>(o[0]);
                tables[2 * k + 1] = nb::cast<Table>(o[1]);
                voxels[k] = nb::cast<HostArray>(o[2]);
                if (tables[2 * k].size() != top_n) throw nb::value_error((std::string(what) + ": top has the wrong size").c_str());
                int t = voxel_type(voxels[k]);
                if (p.type >= 0 && t != p.type) throw nb::value_error("the pool's payload and atlas differ in voxel type");
                p.type = t;
                return true;
            };
            using Mask = nb::ndarray<const uint64_t, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
            Mask mask;
            Table base;
            if (part(sw, 0, "sw")) {
                mask = nb::cast<Mask>(sw[3]);
                base = nb::cast<Table>(sw[4]);
                if (base.size() != 8 * mask.size()) throw nb::value_error("sw: base needs 8 entries per record's mask");
                p.mask = reinterpret_cast<const unsigned long long *>(mask.data());
                p.base = base.data();
                p.records = mask.size();
                p.sw_top = tables[0].data();
                p.sw_sub = tables[1].data();
                p.sw_sub_n = tables[1].size();
                p.payload = voxels[0].data();
                p.payload_voxels = voxels[0].size();
            }
            if (part(hw, 1, "hw")) {
                if (voxels[1].ndim() != 3) throw nb::value_error("the atlas must be 3-D (z, y, x)");
                p.atlas_tile = nb::cast<int>(hw[3]);
                if (p.atlas_tile < 1 || p.atlas_tile > hyvol::kAtlasMaxTile) throw nb::value_error("hw: the atlas tile must be 1 or 2");
                p.hw_top = tables[2].data();
                p.hw_sub = tables[3].data();
                p.hw_sub_n = tables[3].size();
                p.atlas = voxels[1].data();
                p.atlas_dims[0] = int(voxels[1].shape(2));
                p.atlas_dims[1] = int(voxels[1].shape(1));
                p.atlas_dims[2] = int(voxels[1].shape(0));
            }
            if (p.type < 0) throw nb::value_error("set_pool needs the sw part, the hw part or both");
            nb::gil_scoped_release release;
            e.set_pool(p);
        }, "dims"_a, "spacing"_a, "background"_a, "shift"_a, "regions"_a, "sw"_a.none(), "hw"_a.none())
        .def("set_tf", [](hyvol::Engine &e, nb::ndarray<const float, nb::shape<-1, 4>, nb::c_contig, nb::device::cpu> rgba,
                          float vmin, float vmax) {
            nb::gil_scoped_release release;
            e.set_tf(rgba.data(), int(rgba.shape(0)), vmin, vmax);
        }, "rgba"_a, "vmin"_a, "vmax"_a)
        .def("set_buffer", [](hyvol::Engine &e, int which, HostArray data) {
            nb::gil_scoped_release release;
            e.set_buffer(which, data.data(), data.nbytes());
        }, "which"_a, "data"_a)
        .def("set_grid", &hyvol::Engine::set_grid, "gx"_a, "gy"_a, "gz"_a, "tree_p"_a)
        .def("set_leaf_count", &hyvol::Engine::set_leaf_count, "n"_a)
        .def("render", [](hyvol::Engine &e, nb::dict fr, int method, bool hw,
                          nb::object samples, nb::object steps, nb::object nonempty) {
            hyvol::FrameDesc f{};
            f.eye = vec3(fr["eye"]);
            f.u = vec3(fr["u"]);
            f.v = vec3(fr["v"]);
            f.w = vec3(fr["w"]);
            f.sx = nb::cast<float>(fr["sx"]);
            f.sy = nb::cast<float>(fr["sy"]);
            f.ox = nb::cast<float>(fr["ox"]);
            f.oy = nb::cast<float>(fr["oy"]);
            f.ortho = nb::cast<int>(fr["ortho"]);
            f.x0 = nb::cast<int>(fr["x0"]);
            f.y0 = nb::cast<int>(fr["y0"]);
            f.width = nb::cast<int>(fr["width"]);
            f.height = nb::cast<int>(fr["height"]);
            f.dt = nb::cast<float>(fr["dt"]);
            f.step = nb::cast<float>(fr["step"]);
            f.ert = nb::cast<float>(fr["ert"]);
            f.eps = nb::cast<float>(fr["eps"]);
            f.sub = fr.contains("sub") ? nb::cast<int>(fr["sub"]) : 1;
            f.blocks = fr.contains("blocks") ? nb::cast<int>(fr["blocks"]) : 0;
            f.skip = fr.contains("skip") ? nb::cast<int>(fr["skip"]) : 0;
            // The pixels whose rays can meet the box; without them, every pixel is marched.
            hyvol::PixelRect lit{0, 0, f.width, f.height};
            if (fr.contains("lit")) {
                nb::tuple b = nb::cast<nb::tuple>(fr["lit"]);
                if (b.size() != 4) throw nb::value_error("lit must be (x0, y0, x1, y1)");
                lit = {nb::cast<int>(b[0]), nb::cast<int>(b[1]), nb::cast<int>(b[2]), nb::cast<int>(b[3])};
            }
            int *s = nullptr, *t = nullptr, *ne = nullptr;
            if (!samples.is_none()) {
                IntOut sa = nb::cast<IntOut>(samples), ta = nb::cast<IntOut>(steps), na = nb::cast<IntOut>(nonempty);
                if (sa.size() != size_t(f.width) * f.height || ta.size() != sa.size() || na.size() != sa.size())
                    throw nb::value_error("counters have the wrong size");
                s = sa.data();
                t = ta.data();
                ne = na.data();
            }
            // The image lives in a page-locked buffer that goes back to the engine's frames
            // when the array is freed.
            struct Held {
                std::shared_ptr<hyvol::HostFrames> frames;
                float *data;
                size_t bytes;
            };
            const size_t bytes = size_t(f.width) * size_t(f.height) * 4 * sizeof(float);
            auto *held = new Held{e.frames(), e.frames()->take(bytes), bytes};
            nb::capsule owner(held, [](void *p) noexcept {
                auto *h = static_cast<Held *>(p);
                h->frames->give(h->data, h->bytes);
                delete h;
            });
            float ms;
            {
                nb::gil_scoped_release release;
                ms = e.render(f, lit, method, hw, held->data, s, t, ne);
            }
            FloatOut image(held->data, {size_t(f.height), size_t(f.width), size_t(4)}, owner);
            return nb::make_tuple(ms, image);
        }, "frame"_a, "method"_a, "hw"_a, "samples"_a.none(), "steps"_a.none(), "nonempty"_a.none())
        .def_prop_ro("bytes_uploaded", &hyvol::Engine::bytes_uploaded)
        .def_prop_ro("device_bytes", &hyvol::Engine::device_bytes);
}
