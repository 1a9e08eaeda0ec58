// Facts about the native build that the Python side reports (hyvol info, bench rows).
#include "bindings.h"
#include "contract_export.h"
#include "progress.h"
#include <omp.h>

namespace nb = nanobind;

namespace hyvol {
void export_runtime(nb::module_ &m) {
    m.def("contract", &contract_dict, "The ids and sizes every part of hyvol shares (native/src/contract.h).");
    m.def("omp_max_threads", []() { return omp_get_max_threads(); },
          "Number of OpenMP threads the native core uses.");
    m.def("set_num_threads", [](int n) { omp_set_num_threads(n > 0 ? n : 1); },
          nb::arg("n"), "Set the number of OpenMP threads of the native core.");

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
