"""A native core that cannot load is one line naming the cause, in the API and on the CLI."""
import subprocess
import sys

BLOCK = "import sys; sys.modules['hyvol._core'] = None\n"   # what a wheel for another Python looks like


def _run(code):
    return subprocess.run([sys.executable, "-c", BLOCK + code], capture_output=True, text=True, timeout=120)


def test_the_api_raises_one_hyvol_error_naming_the_core():
    p = _run("import hyvol\n"
             "try:\n    v = hyvol.load('gen:box:16')\n    hyvol.build(v, hyvol.tf.default_for(v), 'hybrid-pc')\n"
             "except hyvol.errors.NativeError as e:\n    print('ERR', e)\n")
    assert p.returncode == 0, p.stderr
    [line] = [ln for ln in p.stdout.splitlines() if ln.startswith("ERR")]
    assert "hyvol._core" in line and "cannot be loaded" in line


def test_the_cli_prints_one_line_and_exits_non_zero(tmp_path):
    p = _run("from hyvol.cli import main\n"
             f"sys.exit(main(['build', 'gen:nbody:32', '--method', 'hybrid-pc', '--stats', {str(tmp_path / 'i.json')!r}]))\n")
    assert p.returncode != 0
    lines = [ln for ln in p.stderr.strip().splitlines() if ln]
    assert len(lines) == 1 and lines[0].startswith("hyvol: error:") and "hyvol._core" in lines[0], p.stderr
    assert "Traceback" not in p.stderr
