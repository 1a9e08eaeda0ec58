// Facts about the native build that the Python side reports (hyvol info, bench rows).
#include "bindings.h"
#include <omp.h>

namespace nb = nanobind;

namespace hyvol {
void export_runtime(nb::module_ &m) {
    m.def("omp_max_threads", []() { return omp_get_max_threads(); },
          "Number of OpenMP threads the native core uses.");
    m.def("set_num_threads", [](int n) { omp_set_num_threads(n > 0 ? n : 1); },
          nb::arg("n"), "Set the number of OpenMP threads of the native core.");
}
}  // namespace hyvol
