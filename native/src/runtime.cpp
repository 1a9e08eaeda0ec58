// Facts about the native build that the Python side reports (hyvol info, bench rows).
#include "bindings.h"
#include "contract_export.h"
#include "progress.h"
#include <nanobind/stl/string.h>
#include <omp.h>
#include <string>
#ifndef _WIN32
#include <dlfcn.h>
#endif

namespace nb = nanobind;

namespace hyvol {
void export_runtime(nb::module_ &m) {
    m.def("contract", &contract_dict, "The ids and sizes every part of hyvol shares (native/src/contract.h).");
    m.def("omp_max_threads", []() { return omp_get_max_threads(); },
          "Number of OpenMP threads the native core uses.");
    m.def("set_num_threads", [](int n) { omp_set_num_threads(n > 0 ? n : 1); },
          nb::arg("n"), "Set the number of OpenMP threads of the native core.");

    // dlopen through ctypes holds the interpreter lock for as long as the loader reads and
    // relocates the library (Warp's 260 MB core: 0.1-0.4 s, a frozen UI when the viewport's worker
    // thread loads it). Opened here first, with the lock released, the later ctypes load finds it
    // resident and returns at once. The handle is kept for the life of the process, as ctypes does.
    m.def("preload_library", [](const std::string &path) -> bool {
#ifdef _WIN32
        (void)path;
        return false;
#else
        nb::gil_scoped_release release;
        return dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL) != nullptr;
#endif
    }, nb::arg("path"), "Load a shared library without holding the interpreter lock; False where it cannot.");
    nb::exception<Cancelled>(m, "Cancelled");
    nb::class_<Progress>(m, "Progress",
                         "Progress of long native calls that take it (units done of total) and their stop switch.")
        .def(nb::init<>())
        .def_prop_ro("done", [](const Progress &p) { return p.done.load(); })
        .def_prop_ro("total", [](const Progress &p) { return p.total.load(); })
        .def_prop_ro("stopped", &Progress::stopped)
        .def("stop", [](Progress &p) { p.stop.store(true); }, "Ask the call to stop; it raises Cancelled.");
}
}  // namespace hyvol
