"""The extension zip: built by Blender's builder, installed and enabled the way a user does."""
import io
import pathlib
import zipfile


def test_zip_holds_addon_manifest_and_wheels(extension_zip):
    names = set(zipfile.ZipFile(extension_zip).namelist())
    assert "blender_manifest.toml" in names and "__init__.py" in names and "engine.py" in names
    wheels = sorted(n.split("/")[1] for n in names if n.startswith("wheels/"))
    assert [w.split("-")[0] for w in wheels] == ["hyvol", "hyvol", "warp_lang"]
    # Blender bundles its own numpy; a second one would conflict with it.
    assert not any("numpy" in n for n in wheels)
    # One engine for Blender 4.2-5.0 (Python 3.11), one for 5.1 and later (Python 3.13).
    assert {"hyvol-0.1.0-cp311-cp311-linux_x86_64.whl", "hyvol-0.1.0-cp313-cp313-linux_x86_64.whl"} <= set(wheels)


def test_install_enable_uses_bundled_engine(blender):
    r = blender.install_result
    assert r["install_op"] == ["FINISHED"]
    assert r["enabled"] == ["bl_ext.user_default.hyvol"]
    ext = pathlib.Path(r["user_dir"])
    # The engine and Warp come from the extension's wheels, not from the checkout.
    assert pathlib.Path(r["hyvol_file"]).is_relative_to(ext)
    assert pathlib.Path(r["warp_file"]).is_relative_to(ext)
    # The engine wheel Blender picked fits its Python, and runs on its numpy.
    assert r["hyvol_module"].endswith(".cpython-313-x86_64-linux-gnu.so" if blender.version >= (5, 1) else ".cpython-311-x86_64-linux-gnu.so")
    assert r["numpy"].startswith("2." if blender.version >= (5, 1) else "1.26")


def test_register_unregister_twice(blender):
    states = blender.install_result["states"]
    on = {"operator": True, "engine": True, "panel": True, "props": True}
    off = {k: False for k in on}
    assert states == [on, off, on, off, on]


def test_each_engine_wheel_ships_the_cpu_kernels_compiled(extension_zip):
    z = zipfile.ZipFile(extension_zip)
    for name in (n for n in z.namelist() if n.startswith("wheels/hyvol-")):
        inner = zipfile.ZipFile(io.BytesIO(z.read(name)))
        shipped = [n for n in inner.namelist() if n.startswith("hyvol/rendering/warp_aot/")]
        assert sorted(pathlib.PurePosixPath(n).suffix for n in shipped) == [".meta", ".o"], name


def test_the_engine_wheels_leave_the_benchmarks_out(extension_zip):
    z = zipfile.ZipFile(extension_zip)
    names = [n for n in z.namelist() if n.startswith("wheels/hyvol-")]
    assert len(names) == 2
    for name in names:
        inner = zipfile.ZipFile(io.BytesIO(z.read(name)))
        files = inner.namelist()
        assert "hyvol/rendering/__init__.py" in files and "hyvol/cli.py" in files
        assert not [n for n in files if n.startswith("hyvol/bench/") or n == "hyvol/commands/bench.py"], name
        record = next(n for n in files if n.endswith(".dist-info/RECORD"))
        listed = {line.split(",")[0] for line in inner.read(record).decode().splitlines() if line}
        assert listed == set(files), name          # RECORD lists exactly what the wheel holds
