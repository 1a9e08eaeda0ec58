"""Compile the Warp CPU kernels ahead of time for the wheel (run by CMakeLists.txt).

Usage: python warp_aot_build.py OUT_DIR CORE_MODULE

Writes ``OUT_DIR/<warp version>/`` with the object and meta files Warp's
``load_aot_module`` reads (rendering/warp_backend.py loads them). The kernels module is
loaded from this source tree under its package name, ``hyvol.rendering.warp_kernels``, with
the native core just built (CORE_MODULE, the path of ``_core``) standing in for the installed
one, since the kernels take their ids and sizes from it (hyvol/contract.py): Warp names the object
after the module and a hash of its kernels, so the runtime finds exactly this build and
ignores it once the kernels change. Warp's hash does not cover its own version, hence
the version folder.
"""
import importlib.machinery
import importlib.util
import pathlib
import sys

import warp as wp

NAME = "hyvol.rendering.warp_kernels"
SOURCE = pathlib.Path(__file__).resolve().parent / "hyvol" / "rendering" / "warp_kernels.py"


def main(out: pathlib.Path, core: pathlib.Path) -> None:
    loader = importlib.machinery.ExtensionFileLoader("hyvol._core", str(core))
    module = importlib.util.module_from_spec(importlib.util.spec_from_loader("hyvol._core", loader))
    loader.exec_module(module)
    sys.modules["hyvol._core"] = module
    wp.config.quiet = True
    wp.init()
    spec = importlib.util.spec_from_file_location(NAME, SOURCE)
    kernels = importlib.util.module_from_spec(spec)
    sys.modules[NAME] = kernels
    spec.loader.exec_module(kernels)
    dest = out / wp.__version__
    dest.mkdir(parents=True, exist_ok=True)
    for old in dest.iterdir():
        old.unlink()
    wp.compile_aot_module(kernels, device="cpu", module_dir=dest)
    for generated in dest.glob("*.cpp"):   # the source Warp generated: not needed to load
        generated.unlink()
    if not list(dest.glob("*.o")):
        sys.exit(f"warp_aot_build: Warp wrote no object file to {dest}")


if __name__ == "__main__":
    main(pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2]))
