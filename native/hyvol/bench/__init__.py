"""Benchmark suites of `hyvol bench`, one module each; shared helpers live in the `_`-prefixed
modules. Scripts outside the package (bench/probes, tools) take the scenes and the CSV rows
from the names below, the same the suites use."""
from ._common import machine_fields, results_dir, write_csv
from ._scenes import camera as scene_camera
from ._scenes import frame_ms, names
from ._scenes import load as load_scene
from ._scenes import tf_for as scene_tf
from .io import _tag as machine_tag

__all__ = ["frame_ms", "load_scene", "machine_fields", "machine_tag", "names", "results_dir", "scene_camera",
           "scene_tf", "write_csv"]
