"""Loading Warp in a worker thread must not hold the interpreter lock for long (Blender's UI
thread waits on it): its native libraries are opened with the lock released before Warp's own
ctypes load, and the collector makes no full pass over the heap while Warp's modules come in.
Each check runs in a fresh process, where Warp is not loaded yet."""
import subprocess
import sys

import pytest

pytest.importorskip("warp")


def fresh(script: str) -> str:
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]
    return p.stdout


def test_the_native_core_opens_a_library_that_ctypes_then_finds_resident():
    out = fresh("""
import importlib.util, os, sys
from hyvol import _native
core = _native.core()
lib = os.path.join(importlib.util.find_spec("warp").submodule_search_locations[0], "bin", "warp.so")
mapped = lambda: any(line.rstrip().endswith("/warp.so") for line in open("/proc/self/maps"))
print("BEFORE", mapped())
print("OPENED", core.preload_library(lib), mapped())
print("MISSING", core.preload_library(lib + ".missing"))
print("WARP_IMPORTED", "warp" in sys.modules)
""")
    assert "BEFORE False" in out and "OPENED True True" in out and "MISSING False" in out
    assert "WARP_IMPORTED False" in out


def test_warp_loads_with_no_full_collection_and_leaves_the_collector_and_switch_interval_as_they_were():
    out = fresh("""
import gc, sys
from hyvol.rendering import warp_backend as wb
full = []
gc.callbacks.append(lambda phase, info: full.append(1) if phase == "start" and info["generation"] == 2 else None)
frozen, interval = gc.get_freeze_count(), sys.getswitchinterval()
assert wb.warp() is not None and wb.kernel_origin in ("shipped", "compiled")
print("FULL", len(full), "ENABLED", gc.isenabled(), "FROZE", gc.get_freeze_count() - frozen,
      "INTERVAL", sys.getswitchinterval() == interval)
""")
    fields = out.split()
    assert fields[fields.index("FULL") + 1] == "0", out
    assert fields[fields.index("ENABLED") + 1] == "True", out
    assert int(fields[fields.index("FROZE") + 1]) > 10000, out
    assert fields[fields.index("INTERVAL") + 1] == "True", out
