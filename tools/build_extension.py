"""`make extension`: build the HyVol extension zip with Blender's own extension builder.

Steps: build the engine wheels from native/ (incremental, no build isolation): a cp311
wheel with this interpreter for Blender 4.2-5.0 and a cp313 wheel with Python 3.13
for Blender 5.1 and later; collect the runtime dependency wheels the manifest lists
(warp-lang, at the version requirements/common.txt pins); assemble the extension folder
(the add-on's package, the manifest, wheels/); then let Blender's ``blender_ext.py``
validate the folder, build the zip under dist/ and validate the zip. Blender installs the
wheels that match its Python. numpy is not bundled: Blender ships its own (1.26 up to
5.0, 2.x from 5.1), the engine works with either, and a second copy would conflict.

Usage: python tools/build_extension.py [--out DIR] [--stage DIR] [--python313 PY]
                                       [--engine-wheel WHL ...]

``--engine-wheel`` bundles an engine wheel built elsewhere (e.g. on a machine with a CUDA
compiler, so the extension carries the CUDA engine) instead of building that tag here.
"""
from __future__ import annotations

import argparse
import pathlib
import re
import shutil
import subprocess
import sys
import tomllib
import zipfile

ROOT = pathlib.Path(__file__).resolve().parent.parent
MANIFEST = ROOT / "blender_manifest.toml"
BLENDER_EXT = "4.5/scripts/addons_core/bl_pkg/cli/blender_ext.py"   # inside the bpy wheel
ENV313 = ROOT / ".venv-blender-5.2" / "bin" / "python"
# The engine wheels' tags, one per Python line of Blender, and Warp's platform.
ENGINE_TAGS = ("cp311-cp311", "cp313-cp313")
PLATFORM = "manylinux_2_28_x86_64"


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
    for line in (ROOT / "requirements" / "common.txt").read_text().splitlines():
        m = re.match(rf"^{re.escape(name)}==(\S+)", line.strip())
        if m:
            return m.group(1)
    raise BuildError(f"requirements/common.txt pins no version of {name}")


def manifest_wheels() -> list[str]:
    with open(MANIFEST, "rb") as f:
        return [pathlib.PurePosixPath(w).name for w in tomllib.load(f).get("wheels", [])]


def engine_tag(wheel: pathlib.Path) -> str:
    parts = wheel.stem.split("-")
    return "-".join(parts[-3:-1])


def build_engine_wheel(python: str, tag: str, dest: pathlib.Path) -> pathlib.Path:
    for old in dest.glob(f"hyvol-*-{tag}-*.whl"):
        old.unlink()
    run([python, "-m", "pip", "--disable-pip-version-check", "wheel", "-q",
         "--no-build-isolation", "--no-deps", "-w", dest, ROOT / "native"])
    wheels = list(dest.glob(f"hyvol-*-{tag}-*.whl"))
    if len(wheels) != 1:
        raise BuildError(f"{python} built no {tag} engine wheel in {dest} (found {[w.name for w in dest.glob('hyvol-*')]})")
    return wheels[0]


def given_engine_wheel(path: str, dest: pathlib.Path) -> pathlib.Path:
    src = pathlib.Path(path)
    if not src.is_file() or not src.name.startswith("hyvol-") or engine_tag(src) not in ENGINE_TAGS:
        raise BuildError(f"--engine-wheel must be an existing hyvol wheel tagged {' or '.join(ENGINE_TAGS)}, got {path}")
    for old in dest.glob(f"hyvol-*-{engine_tag(src)}-*.whl"):
        old.unlink()
    shutil.copy2(src, dest / src.name)
    return dest / src.name


def python313(given: str | None) -> str:
    py = pathlib.Path(given) if given else ENV313
    if not py.exists():
        raise BuildError(f"the cp313 engine wheel (Blender 5.1+) needs Python 3.13: {py} is missing "
                         "(make setup-blender creates it, or pass --python313)")
    return str(py)


#: What the extension's engine leaves out: the benchmark suites and their command (the engine
#: installed from native/ keeps them; `hyvol bench` is a developer's tool, not Blender's).
LEFT_OUT = ("hyvol/bench/", "hyvol/commands/bench.py")


def without_benchmarks(wheel: pathlib.Path) -> pathlib.Path:
    """``wheel`` rewritten in place without LEFT_OUT, its RECORD to match."""
    tmp = wheel.with_name(wheel.name + ".part")
    with zipfile.ZipFile(wheel) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            if info.filename.startswith(LEFT_OUT):
                continue
            data = src.read(info)
            if info.filename.endswith(".dist-info/RECORD"):
                data = "".join(line for line in data.decode().splitlines(True)
                               if not line.startswith(LEFT_OUT)).encode()
            dst.writestr(info, data)
    tmp.replace(wheel)
    return wheel


def engine_wheels(args, dest: pathlib.Path) -> list[pathlib.Path]:
    """One engine wheel per tag: those given with --engine-wheel, the others built here,
    without the benchmarks."""
    given = {engine_tag(w): w for w in (given_engine_wheel(p, dest) for p in args.engine_wheel)}
    builders = {"cp311-cp311": sys.executable, "cp313-cp313": None}
    out = []
    for tag in ENGINE_TAGS:
        if tag in given:
            out.append(without_benchmarks(given[tag]))
        else:
            out.append(without_benchmarks(build_engine_wheel(builders[tag] or python313(args.python313), tag, dest)))
    return out


def collect_dependency(name: str, dest: pathlib.Path) -> pathlib.Path:
    version = pinned(name)
    stem = name.replace("-", "_")
    have = list(dest.glob(f"{stem}-{version}-*.whl"))
    if not have:
        run([sys.executable, "-m", "pip", "--disable-pip-version-check", "download", "-q", "--no-deps",
             "--only-binary=:all:", "--python-version", "311", "--platform", PLATFORM,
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
    ap.add_argument("--engine-wheel", action="append", default=[],
                    help="bundle this hyvol wheel instead of building its tag from native/ (repeatable)")
    ap.add_argument("--python313", help=f"the Python 3.13 that builds the cp313 wheel (default {ENV313.relative_to(ROOT)})")
    args = ap.parse_args(argv)
    stage, out = pathlib.Path(args.stage), pathlib.Path(args.out)
    wheels_dir = stage / "wheels"
    wheels_dir.mkdir(parents=True, exist_ok=True)
    out.mkdir(parents=True, exist_ok=True)
    try:
        wheels = [*engine_wheels(args, wheels_dir), collect_dependency("warp-lang", wheels_dir)]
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
