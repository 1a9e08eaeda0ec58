"""Add-on tests: Blender (the bpy wheel) runs each check script in its own subprocess.

Every test runs once per Blender line: 4.2 LTS and 4.5 LTS (Python 3.11, numpy 1.26) and
5.2 LTS (Python 3.13, numpy 2), each bpy wheel in its own environment (the Makefile makes
them). The extension is built once per session with tools/build_extension.py and, per
line, installed into a sandboxed Blender user folder through
``bpy.ops.extensions.package_install_files`` — the way a user installs it. The
subprocesses run on an interpreter path that holds bpy and its dependencies but not the
checkout's own hyvol or warp, so the engine the add-on uses is the one Blender picked
from the zip's wheels. A line whose environment is missing is skipped, or fails where
HYVOL_BLENDER_LINES names it (``make test`` names them all).
"""
import json
import os
import pathlib
import re
import subprocess
import sys
import time

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
SCRIPTS = pathlib.Path(__file__).resolve().parent / "scripts"
ADDON_MODULE = "bl_ext.user_default.hyvol"
#: Blender line -> the Python environment holding its bpy wheel.
LINES = {
    "4.2": ROOT / ".venv-blender-4.2" / "bin" / "python",
    "4.5": ROOT / ".venv" / "bin" / "python",
    "5.2": ROOT / ".venv-blender-5.2" / "bin" / "python",
}
REQUIRED = os.environ.get("HYVOL_BLENDER_LINES", "").split()
#: A check script's process must be gone this soon after its last line ran.
EXIT_S = 15.0
DEPRECATION = re.compile(r"^\S+\.py:\d+: DeprecationWarning: ")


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


def _interpreter(venv_python: pathlib.Path) -> tuple[str, pathlib.Path]:
    """The base interpreter behind an environment's python and that environment's site-packages."""
    p = subprocess.run([str(venv_python), "-c", "import sys, sysconfig; print(sys._base_executable); "
                        "print(sysconfig.get_paths()['purelib'])"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    base, site = p.stdout.split("\n")[:2]
    return base, pathlib.Path(site)


def _isolated_site(site: pathlib.Path, dest: pathlib.Path) -> pathlib.Path:
    """A folder of links to an environment's packages, less hyvol and warp."""
    dest.mkdir(parents=True, exist_ok=True)
    for entry in site.iterdir():
        low = entry.name.lower()
        if low.startswith(("hyvol", "warp", "__pycache__", "_hyvol")) or low.endswith(".pth"):
            continue
        (dest / entry.name).symlink_to(entry)
    return dest


class Blender:
    """Runs check scripts under one Blender line's bpy with its sandboxed user folder."""

    def __init__(self, line, python, user_dir, site_dir, tmp_factory):
        self.line, self.python = line, python
        self.version = tuple(int(x) for x in line.split("."))
        self.user_dir, self.site_dir, self.tmp_factory = user_dir, site_dir, tmp_factory

    def with_user_dir(self, user_dir) -> "Blender":
        """The same Blender with another user folder (another machine's installation)."""
        return Blender(self.line, self.python, user_dir, self.site_dir, self.tmp_factory)

    def run(self, script, *args, timeout=300, expect_ok=True, env=None):
        work = self.tmp_factory.mktemp(f"{pathlib.Path(script).stem}-{self.line}")
        out = work / "result.json"
        env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "BLENDER_"))}
        env.update(BLENDER_USER_RESOURCES=str(self.user_dir), PYTHONPATH=str(self.site_dir),
                   HYVOL_TEST_OUT=str(out), HYVOL_TEST_WORK=str(work), HYVOL_ADDON=ADDON_MODULE,
                   HYVOL_ROOT=str(ROOT), HYVOL_DATA=str(ROOT.parent / "shared" / "data"),
                   PYTHONWARNINGS="ignore,default::DeprecationWarning", **(env or {}))
        cmd = [self.python, "-S", "-s", str(SCRIPTS / script), *map(str, args)]
        try:
            p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env, cwd=work)
        except subprocess.TimeoutExpired as e:
            pytest.fail(f"{script} under Blender {self.line} did not finish in {timeout} s (a hang at exit "
                        f"means a class stayed registered)\n{(e.stdout or b'')[-2000:]!r}")
        ended = time.time()
        log = f"--- Blender {self.line}\n--- stdout\n{p.stdout[-4000:]}\n--- stderr\n{p.stderr[-4000:]}"
        if expect_ok:
            assert p.returncode == 0, f"{script} exited {p.returncode} under Blender {self.line}\n{log}"
        # Deprecated Blender API used by the add-on (or by these checks): Blender names it.
        ours = [line for line in p.stderr.splitlines() if DEPRECATION.match(line)
                and (str(self.user_dir) in line or str(ROOT) in line)]
        assert not ours, f"deprecated API under Blender {self.line}:\n" + "\n".join(ours)
        result = json.loads(out.read_text()) if out.exists() else {}
        if "_written_at" in result:
            # A farm waits for the process, not for the script: Blender must also go quickly.
            assert ended - result["_written_at"] < EXIT_S, f"{script} took {ended - result['_written_at']:.1f} s to exit"
        result["_log"], result["_rc"], result["_work"] = log, p.returncode, work
        return result


@pytest.fixture(scope="session", params=sorted(LINES))
def blender(request, tmp_path_factory, extension_zip):
    line = request.param
    venv_python = LINES[line]
    if not venv_python.exists():
        msg = f"Blender {line}: {venv_python.relative_to(ROOT)} is missing (make setup-blender makes it)"
        pytest.fail(msg) if line in REQUIRED else pytest.skip(msg)
    base_python, site = _interpreter(venv_python)
    base = tmp_path_factory.mktemp(f"blender-{line}")
    user = base / "user"
    user.mkdir()
    b = Blender(line, base_python, user, _isolated_site(site, base / "site"), tmp_path_factory)
    res = b.run("install.py", extension_zip, timeout=600)
    assert res["installed"], res["_log"]
    assert res["blender"].startswith(line), (line, res["blender"])
    b.install_result = res
    return b
