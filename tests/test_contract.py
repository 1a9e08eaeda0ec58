"""native/src/contract.h is the one table of method and buffer ids, what each method reads and
the sizes the index and the kernels share: every copy (the CUDA module, the Warp kernels, the
package's public names, both backends' uploads) agrees with it, and no k-d tree is deeper than
the kernels' stack."""
import numpy as np
import pytest

import hyvol
from hyvol import _core, contract


def test_the_core_exports_the_table():
    c = _core.contract()
    assert c["methods"] == ("naive", "grid", "kd-shallow", "kd-deep", "hybrid-mm", "hybrid-pc")
    assert hyvol.METHODS == contract.METHODS + ("auto",)
    assert set(contract.BUFFERS) == {"leaves", "nodes", "cell_submask", "cell_minmax", "range_tree",
                                   "cell_blockmask", "cell_skip", "cell_box"}
    assert set().union(*contract.NEEDS.values()) == set(contract.BUFFERS)   # every buffer is read by some method
    assert contract.NEEDS["naive"] == ()
    assert (contract.CELL, contract.SUB_CELL, contract.CELL_BLOCK, contract.POOL_BRICK, contract.ATLAS_SLOT) == (16, 4, 4, 8, 9)
    assert contract.BRICK % contract.CELL == 0    # SVT bricks hold whole cells
    assert 2 ** contract.CELL_BOX_BITS > contract.CELL and 6 * contract.CELL_BOX_BITS <= 32  # a box's bounds fit a word


def test_the_cuda_module_was_compiled_with_the_same_table():
    try:
        from hyvol import _cuda
    except ImportError:
        pytest.skip("no CUDA module in this build")
    assert _cuda.contract() == _core.contract()


def test_the_warp_kernels_take_the_table():
    pytest.importorskip("warp")
    from hyvol.rendering import warp_kernels as K
    ids = (K.NAIVE, K.GRID, K.KD_SHALLOW, K.KD_DEEP, K.HYBRID_MM, K.HYBRID_PC)
    assert ids == tuple(contract.METHOD_IDS[m] for m in contract.METHODS)
    assert (K.CELL, K.STACK) == (contract.CELL, contract.STACK)
    assert K.stack_t._length_ == contract.STACK


@pytest.mark.parametrize("method", contract.METHODS)
def test_the_cpu_backend_uploads_what_the_method_reads(method):
    pytest.importorskip("warp")
    vol = hyvol.generate.nbody(48, seed=1)
    tf = hyvol.tf.default_for(vol)
    r = hyvol.Renderer(vol if method == "naive" else hyvol.build(vol, tf, method), tf, method, backend="cpu")
    r.render(hyvol.Camera.orbit(vol, width=16, height=16))
    held = {k for k in r.backend._arrays if k in contract.BUFFERS}
    assert held == set(contract.NEEDS[method])


def test_no_tree_is_deeper_than_the_stack_and_a_capped_one_renders_the_same():
    vol = hyvol.load("gen:clusters-many:64:2")
    tf = hyvol.tf.default_for(vol)
    full = hyvol.build(vol, tf, "kd-deep")
    assert 3 < full.stats["height_tree"] <= contract.STACK
    capped = hyvol.build(vol, tf, "kd-deep", kd=hyvol.index.KdOptions(max_height=3))
    assert capped.stats["height_tree"] == 3 and len(capped.nodes) < len(full.nodes)
    cam = hyvol.Camera.orbit(vol, width=40, height=40)
    pytest.importorskip("warp")
    a, _, ca = hyvol.Renderer(full, tf, "kd-deep", backend="cpu").render(cam, counters=True)
    b, _, cb = hyvol.Renderer(capped, tf, "kd-deep", backend="cpu").render(cam, counters=True)
    n, _, cn = hyvol.Renderer(vol, tf, "naive", backend="cpu").render(cam, counters=True)
    assert np.array_equal(cb["nonempty"], cn["nonempty"])
    assert np.abs(b - n).max() <= 1e-5 and np.abs(a - n).max() <= 1e-5
    with pytest.raises(ValueError, match="max_height"):
        hyvol.build(vol, tf, "kd-deep", kd=hyvol.index.KdOptions(max_height=contract.STACK + 1))
