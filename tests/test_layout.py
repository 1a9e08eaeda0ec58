"""The house's layout rules that code can check: the benchmarks use hyvol's public surface only
(no native module, no CLI internals), and scripts outside the package take the benchmarks'
helpers from ``hyvol.bench``'s public names, never its ``_`` modules."""
import ast
import pathlib

import hyvol.bench

ROOT = pathlib.Path(__file__).resolve().parent.parent
PRIVATE = ("_core", "_cuda", "_native", "commands")


def imports(path: pathlib.Path):
    """(module, names) of every import in a file, relative ones resolved against hyvol.bench."""
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, ()
        elif isinstance(node, ast.ImportFrom):
            mod = node.module or ""
            if node.level == 1:
                mod = "hyvol.bench" + ("." + mod if mod else "")
            elif node.level == 2:
                mod = "hyvol" + ("." + mod if mod else "")
            yield mod, tuple(a.name for a in node.names)


def test_the_benchmarks_use_no_native_module_or_cli_internals():
    found = []
    for path in sorted(pathlib.Path(hyvol.bench.__file__).parent.glob("*.py")):
        for mod, names in imports(path):
            parts = mod.split(".")
            if parts[0] == "hyvol" and (any(p in PRIVATE for p in parts[1:]) or
                                        (len(parts) == 1 and any(n in PRIVATE for n in names))):
                found.append(f"{path.name}: {mod} {names}")
    assert not found, found


def test_scripts_outside_the_package_use_the_benchmarks_public_names():
    found = []
    for path in sorted([*ROOT.glob("bench/probes/*.py"), *ROOT.glob("tools/*.py")]):
        for mod, names in imports(path):
            if mod.startswith("hyvol.bench._") or (mod == "hyvol.bench" and any(n.startswith("_") for n in names)):
                found.append(f"{path.relative_to(ROOT)}: {mod} {names}")
    assert not found, found
    assert {"load_scene", "scene_tf", "scene_camera", "frame_ms", "machine_fields"} <= set(hyvol.bench.__all__)
