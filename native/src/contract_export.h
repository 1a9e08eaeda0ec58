// contract.h as a Python dict: _core.contract() and _cuda.contract(). Each module compiles
// its own copy of the header, and tests/test_contract.py checks the two dicts are equal.
#pragma once
#include <nanobind/nanobind.h>

#include "contract.h"

namespace hyvol {

inline nanobind::dict contract_dict() {
    namespace nb = nanobind;
    nb::list methods, buffers;
    nb::dict needs;
    for (int b = 0; b < N_BUFFERS; ++b) buffers.append(nb::str(kBufferNames[b]));
    for (int m = 0; m < N_METHODS; ++m) {
        methods.append(nb::str(kMethodNames[m]));
        nb::list reads;
        for (int b = 0; b < N_BUFFERS; ++b)
            if (kNeeds[m] & buffer_bit(Buffer(b))) reads.append(nb::str(kBufferNames[b]));
        needs[kMethodNames[m]] = nb::tuple(reads);
    }
    nb::dict d;
    d["methods"] = nb::tuple(methods);
    d["buffers"] = nb::tuple(buffers);
    d["needs"] = needs;
    d["cell"] = kCell;
    d["sub_cell"] = kSubCell;
    d["cell_block"] = kCellBlock;
    d["cell_box_bits"] = kCellBoxBits;
    d["brick"] = kBrick;
    d["pool_brick"] = kPoolBrick;
    d["pool_sub"] = kPoolSub;
    d["atlas_slot"] = kAtlasSlot;
    d["stack"] = kStack;
    return d;
}

}  // namespace hyvol
