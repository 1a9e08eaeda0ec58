"""The ids and sizes every part of hyvol shares, as native/src/contract.h defines them once.

The C++ core and the CUDA engine compile the header; this module reads it from ``_core`` on
first use, for Python and the Warp kernels. ``tests/test_contract.py`` checks that the CUDA
module, the Warp kernels and the package's public names (``hyvol.METHODS``) agree with it.

``METHODS`` (names in id order) and ``METHOD_IDS``; ``BUFFERS`` (index structures in id order,
named as the Index attributes holding them) and ``BUFFER_IDS``; ``NEEDS`` (the structures each
method reads); ``CELL`` (voxels per grid cell side), ``SUB_CELL`` (per sub-cell side), ``CELL_BLOCK`` (cells per block side), ``CELL_BOX_BITS``
(bits per bound of a cell's tight box), ``BRICK`` (voxel cells per SVT brick side),
``POOL_BRICK`` and ``POOL_SUB`` (voxels per pool brick and kept sub-brick side), ``ATLAS_SLOT``
(hw atlas slot side) and ``STACK`` (k-d tree stack entries of a ray; trees are at most this high).
"""
from __future__ import annotations

_values: dict | None = None


def _load() -> dict:
    global _values
    if _values is None:
        from ._native import core
        c = core().contract()
        methods, buffers = tuple(c["methods"]), tuple(c["buffers"])
        _values = {
            "METHODS": methods, "METHOD_IDS": {m: i for i, m in enumerate(methods)},
            "BUFFERS": buffers, "BUFFER_IDS": {b: i for i, b in enumerate(buffers)},
            "NEEDS": {m: tuple(c["needs"][m]) for m in methods},
            "CELL": c["cell"], "SUB_CELL": c["sub_cell"], "CELL_BLOCK": c["cell_block"],
            "CELL_BOX_BITS": c["cell_box_bits"], "BRICK": c["brick"], "POOL_BRICK": c["pool_brick"], "POOL_SUB": c["pool_sub"],
            "ATLAS_SLOT": c["atlas_slot"], "STACK": c["stack"],
        }
    return _values


def __getattr__(name):
    # Read on first use, so importing a module that names the contract does not load the core.
    values = _load()
    if name not in values:
        raise AttributeError(f"module 'hyvol.contract' has no attribute {name!r}")
    return values[name]
