// Leaf order of a flat k-d tree: tree order, and front to back for an eye point. The eye is
// in voxel units; the two children of a node are separated by a plane between the low child's
// upper face and the high child's lower face, so visiting the eye's side first is front to back
// along every ray from the eye (a ray crosses a plane at most once).
#include "bindings.h"
#include "ndarray_out.h"
#include <array>
#include <nanobind/stl/array.h>

namespace nb = nanobind;

namespace hyvol {
namespace {

using Nodes = nb::ndarray<const int32_t, nb::ndim<2>, nb::c_contig, nb::device::cpu>;

template <class Near>
std::vector<int32_t> walk(const Nodes &nodes, Near near_is_low) {
    std::vector<int32_t> out;
    const size_t m = nodes.shape(0);
    if (m == 0) return out;
    if (nodes.shape(1) != 8) throw std::invalid_argument("nodes must have 8 columns");
    const int32_t *n = nodes.data();
    std::vector<int32_t> stack{0};
    while (!stack.empty()) {
        int32_t i = stack.back();
        stack.pop_back();
        if (i < 0 || size_t(i) >= m) throw std::invalid_argument("node index out of range");
        const int32_t *row = n + size_t(i) * 8;
        if (row[7] < 0) { out.push_back(i); continue; }
        const int32_t c = row[6];
        if (c < 0 || size_t(c) + 1 >= m) throw std::invalid_argument("child index out of range");
        const int a = row[7];
        const bool low_first = near_is_low(n + size_t(c) * 8, n + size_t(c + 1) * 8, a);
        stack.push_back(low_first ? c + 1 : c);
        stack.push_back(low_first ? c : c + 1);
    }
    return out;
}

}  // namespace

void export_leaf_order(nb::module_ &m) {
    m.def("leaf_rows",
          [](Nodes nodes) {
              auto out = walk(nodes, [](const int32_t *, const int32_t *, int) { return true; });
              size_t k = out.size();
              return to_numpy(std::move(out), {k});
          },
          nb::arg("nodes"), "Rows of the leaves in tree order (depth first, low side first).");
    m.def("sorted_leaf_rows",
          [](Nodes nodes, std::array<double, 3> eye) {
              auto out = walk(nodes, [&eye](const int32_t *low, const int32_t *high, int a) {
                  double plane = 0.5 * (double(low[a + 3]) + double(high[a]));
                  return eye[a] < plane;
              });
              size_t k = out.size();
              return to_numpy(std::move(out), {k});
          },
          nb::arg("nodes"), nb::arg("eye"), "Rows of the leaves front to back for an eye in voxel units.");
}

}  // namespace hyvol
