"""GPU tests: marked `gpu` and skipped where no CUDA device works (CI has none)."""
import os
import pathlib
import sys

import pytest

HERE = pathlib.Path(__file__).resolve().parent
# The float64 reference lives in tests/test_render_reference.py.
sys.path.insert(0, str(HERE.parent))


def pytest_collection_modifyitems(config, items):
    from hyvol.rendering import cuda_status
    ok, why = cuda_status()
    for item in items:
        if HERE in pathlib.Path(str(item.fspath)).resolve().parents:
            item.add_marker(pytest.mark.gpu)
            if not ok:
                item.add_marker(pytest.mark.skip(reason=f"no usable CUDA device: {why}"))


@pytest.fixture(scope="session")
def data_dir():
    # The GPU machine gets a copy of the shared volumes through HYVOL_DATA.
    d = pathlib.Path(os.environ.get("HYVOL_DATA", HERE.parent.parent.parent / "shared" / "data"))
    if not d.is_dir():
        pytest.skip(f"no shared data at {d}")
    return d
