#include "bindings.h"

NB_MODULE(_core, m) {
    m.doc() = "hyvol's native core: classification, partial SVTs, k-d trees and grids";
    hyvol::export_runtime(m);
    hyvol::export_generate(m);
}
