"""`make extension`: build the HyVol extension zip with Blender's own extension builder.

Steps: build the engine wheel from native/ (incremental, no build isolation), collect the
runtime dependency wheels the manifest lists (warp-lang, at the version requirements.txt
pins), assemble the extension folder (the add-on's package, the manifest, wheels/), then
let Blender's ``blender_ext.py`` validate the folder, build the zip under dist/ and
validate the zip. numpy is not bundled: Blender ships its own (1.26 in 4.2-4.5) and a
second copy would conflict with it.

Usage: python tools/build_extension.py [--out DIR] [--stage DIR] [--engine-wheel WHL]

``--engine-wheel`` bundles an engine wheel built elsewhere (e.g. on a machine with a CUDA
compiler, so the extension carries the CUDA engine) instead of building one here.
"""
from __future__ import annotations

import argparse
import pathlib
import re
import shutil
import subprocess
import sys
import tomllib

ROOT = pathlib.Path(__file__).resolve().parent.parent
MANIFEST = ROOT / "blender_manifest.toml"
BLENDER_EXT = "4.5/scripts/addons_core/bl_pkg/cli/blender_ext.py"   # inside the bpy wheel
# Blender's Python: the engine wheel's tag and Warp's platform must match it.
PY_TAG, PLATFORM = "311", "manylinux_2_28_x86_64"


class BuildError(Exception):
    pass


def run(cmd, **kw):
    print("+", " ".join(str(c) for c in cmd), flush=True)
    p = subprocess.run([str(c) for c in cmd], **kw)
    if p.returncode != 0:
        raise BuildError(f"command failed ({p.returncode}): {' '.join(str(c) for c in cmd[:4])} ...")
    return p


def blender_ext_script() -> pathlib.Path:
    import importlib.util
    # Found, not imported: importing bpy would start Blender.
    spec = importlib.util.find_spec("bpy")
    if spec is None or not spec.origin:
        raise BuildError("the bpy wheel is not installed (make setup installs it)")
    path = pathlib.Path(spec.origin).parent / BLENDER_EXT
    if not path.is_file():
        raise BuildError(f"Blender's extension builder not found at {path}")
    return path


def pinned(name: str) -> str:
    for line in (ROOT / "requirements.txt").read_text().splitlines():
        m = re.match(rf"^{re.escape(name)}==(\S+)", line.strip())
        if m:
            return m.group(1)
    raise BuildError(f"requirements.txt pins no version of {name}")


def manifest_wheels() -> list[str]:
    with open(MANIFEST, "rb") as f:
        return [pathlib.PurePosixPath(w).name for w in tomllib.load(f).get("wheels", [])]


def build_engine_wheel(dest: pathlib.Path) -> pathlib.Path:
    for old in dest.glob("hyvol-*.whl"):
        old.unlink()
    run([sys.executable, "-m", "pip", "--disable-pip-version-check", "wheel", "-q",
         "--no-build-isolation", "--no-deps", "-w", dest, ROOT / "native"])
    wheels = list(dest.glob(f"hyvol-*-cp{PY_TAG}-*.whl"))
    if len(wheels) != 1:
        raise BuildError(f"expected one cp{PY_TAG} engine wheel in {dest}, found {[w.name for w in wheels]}")
    return wheels[0]


def given_engine_wheel(path: str, dest: pathlib.Path) -> pathlib.Path:
    src = pathlib.Path(path)
    if not src.is_file() or not src.name.startswith("hyvol-") or f"-cp{PY_TAG}-" not in src.name:
        raise BuildError(f"--engine-wheel must be an existing hyvol cp{PY_TAG} wheel, got {path}")
    for old in dest.glob("hyvol-*.whl"):
        old.unlink()
    shutil.copy2(src, dest / src.name)
    return dest / src.name


def collect_dependency(name: str, dest: pathlib.Path) -> pathlib.Path:
    version = pinned(name)
    stem = name.replace("-", "_")
    have = list(dest.glob(f"{stem}-{version}-*.whl"))
    if not have:
        run([sys.executable, "-m", "pip", "--disable-pip-version-check", "download", "-q", "--no-deps",
             "--only-binary=:all:", "--python-version", PY_TAG, "--platform", PLATFORM,
             "-d", dest, f"{name}=={version}"])
        have = list(dest.glob(f"{stem}-{version}-*.whl"))
    if len(have) != 1:
        raise BuildError(f"expected one {name} {version} wheel in {dest}, found {[w.name for w in have]}")
    return have[0]


def assemble(stage: pathlib.Path, wheels: list[pathlib.Path]) -> None:
    for entry in stage.iterdir() if stage.exists() else []:
        if entry.name != "wheels":
            shutil.rmtree(entry) if entry.is_dir() else entry.unlink()
    shutil.copytree(ROOT / "addon", stage, dirs_exist_ok=True,
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "README.md"))
    shutil.copy2(MANIFEST, stage / MANIFEST.name)
    listed = set(manifest_wheels())
    built = {w.name for w in wheels}
    if listed != built:
        raise BuildError(f"blender_manifest.toml lists wheels {sorted(listed)} but the build made {sorted(built)}; "
                         "update the manifest's wheels")
    for stray in (stage / "wheels").glob("*.whl"):
        if stray.name not in listed:
            stray.unlink()
    if any(n.startswith("numpy-") for n in listed):
        raise BuildError("the extension must not bundle numpy: Blender's own numpy would conflict")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "dist"), help="where the zip goes (default dist/)")
    ap.add_argument("--stage", default=str(ROOT / "build" / "extension"),
                    help="the assembled extension folder (default build/extension/)")
    ap.add_argument("--engine-wheel", help="bundle this hyvol wheel instead of building one from native/")
    args = ap.parse_args(argv)
    stage, out = pathlib.Path(args.stage), pathlib.Path(args.out)
    wheels_dir = stage / "wheels"
    wheels_dir.mkdir(parents=True, exist_ok=True)
    out.mkdir(parents=True, exist_ok=True)
    try:
        engine = given_engine_wheel(args.engine_wheel, wheels_dir) if args.engine_wheel else build_engine_wheel(wheels_dir)
        wheels = [engine, collect_dependency("warp-lang", wheels_dir)]
        assemble(stage, wheels)
        ext = blender_ext_script()
        run([sys.executable, ext, "validate", stage])
        with open(MANIFEST, "rb") as f:
            meta = tomllib.load(f)
        zip_path = out / f"{meta['id']}-{meta['version']}.zip"
        run([sys.executable, ext, "build", "--source-dir", stage, "--output-filepath", zip_path])
        run([sys.executable, ext, "validate", zip_path])
    except BuildError as e:
        print(f"build_extension: error: {e}", file=sys.stderr)
        return 2
    print(zip_path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
