#include "bindings.h"

NB_MODULE(_core, m) {
    m.doc() = "hyvol's native core: classification, partial SVTs, k-d trees and grids";
    hyvol::export_runtime(m);
    hyvol::export_classify(m);
    hyvol::export_pool(m);
    hyvol::export_pool_atlas(m);
    hyvol::export_pool_records(m);
    hyvol::export_halves(m);
    hyvol::export_svt(m);
    hyvol::export_kdtree(m);
    hyvol::export_grid(m);
    hyvol::export_leaf_order(m);
    hyvol::export_generate(m);
}
