// One binding topic per source file: each exports its part of hyvol._core.
#pragma once
#include <nanobind/nanobind.h>

namespace hyvol {
void export_runtime(nanobind::module_ &m);
void export_classify(nanobind::module_ &m);
void export_pool(nanobind::module_ &m);
void export_pool_atlas(nanobind::module_ &m);
void export_pool_records(nanobind::module_ &m);
void export_halves(nanobind::module_ &m);
void export_svt(nanobind::module_ &m);
void export_kdtree(nanobind::module_ &m);
void export_grid(nanobind::module_ &m);
void export_leaf_order(nanobind::module_ &m);
void export_generate(nanobind::module_ &m);
}  // namespace hyvol
