"""Add-on tests: Blender (the bpy wheel) runs each check script in its own subprocess.

The extension is built once per session with tools/build_extension.py and installed into
a sandboxed Blender user folder through ``bpy.ops.extensions.package_install_files`` —
the way a user installs it. The subprocesses run on an interpreter path that holds bpy
and its dependencies but not the checkout's own hyvol or warp, so the engine the add-on
uses is the one bundled in the zip's wheels.
"""
import json
import os
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
SCRIPTS = pathlib.Path(__file__).resolve().parent / "scripts"
ADDON_MODULE = "bl_ext.user_default.hyvol"


def pytest_collection_modifyitems(items):
    for item in items:
        if "tests/addon" in str(item.fspath):
            item.add_marker(pytest.mark.bpy)


@pytest.fixture(scope="session")
def extension_zip(tmp_path_factory):
    given = os.environ.get("HYVOL_EXTENSION_ZIP")
    if given:
        return pathlib.Path(given)
    out = tmp_path_factory.mktemp("dist")
    p = subprocess.run([sys.executable, str(ROOT / "tools" / "build_extension.py"), "--out", str(out)],
                       capture_output=True, text=True, timeout=1200)
    assert p.returncode == 0, f"make extension failed:\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}"
    zips = list(out.glob("hyvol-*.zip"))
    assert len(zips) == 1, zips
    return zips[0]


def _isolated_site(dest: pathlib.Path) -> pathlib.Path:
    """A folder of links to this interpreter's packages, less hyvol and warp."""
    import sysconfig
    site = pathlib.Path(sysconfig.get_paths()["purelib"])
    dest.mkdir(parents=True, exist_ok=True)
    for entry in site.iterdir():
        low = entry.name.lower()
        if low.startswith(("hyvol", "warp", "__pycache__", "_hyvol")) or low.endswith(".pth"):
            continue
        (dest / entry.name).symlink_to(entry)
    return dest


class Blender:
    """Runs check scripts under bpy with the sandboxed user folder."""

    def __init__(self, user_dir, site_dir, tmp_factory):
        self.user_dir, self.site_dir, self.tmp_factory = user_dir, site_dir, tmp_factory

    def run(self, script, *args, timeout=300, expect_ok=True):
        work = self.tmp_factory.mktemp(pathlib.Path(script).stem)
        out = work / "result.json"
        env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "BLENDER_"))}
        env.update(BLENDER_USER_RESOURCES=str(self.user_dir), PYTHONPATH=str(self.site_dir),
                   HYVOL_TEST_OUT=str(out), HYVOL_TEST_WORK=str(work), HYVOL_ADDON=ADDON_MODULE,
                   HYVOL_ROOT=str(ROOT), HYVOL_DATA=str(ROOT.parent / "shared" / "data"),
                   PYTHONWARNINGS="ignore")
        cmd = [sys._base_executable, "-S", "-s", str(SCRIPTS / script), *map(str, args)]
        try:
            p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env, cwd=work)
        except subprocess.TimeoutExpired as e:
            pytest.fail(f"{script} did not finish in {timeout} s (a hang at exit means a class stayed "
                        f"registered)\n{(e.stdout or b'')[-2000:]!r}")
        log = f"--- stdout\n{p.stdout[-4000:]}\n--- stderr\n{p.stderr[-4000:]}"
        if expect_ok:
            assert p.returncode == 0, f"{script} exited {p.returncode}\n{log}"
        result = json.loads(out.read_text()) if out.exists() else {}
        result["_log"], result["_rc"], result["_work"] = log, p.returncode, work
        return result


@pytest.fixture(scope="session")
def blender(tmp_path_factory, extension_zip):
    base = tmp_path_factory.mktemp("blender")
    user, site = base / "user", _isolated_site(base / "site")
    user.mkdir()
    b = Blender(user, site, tmp_path_factory)
    res = b.run("install.py", extension_zip, timeout=600)
    assert res["installed"], res["_log"]
    b.install_result = res
    return b
