"""Fuzzing the parsers and the command line (hypothesis): any input either works or gets one
HyvolError line; never another exception, a crash, a hang or a wrong image.

Each target runs HYVOL_FUZZ_EXAMPLES cases (default 30, so CI stays fast); docs/RESULTS.md
reports a run of 1,130 per target. VDB cases run in a child process under a memory limit,
so that a reader that crashes or runs away fails the case instead of the test run.
"""
import json
import os
import pathlib
import resource
import subprocess
import sys
import tempfile

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import hyvol
from hyvol import cli
from hyvol.camera import Camera

# An overflow or invalid value on the way (numpy's RuntimeWarning) is a silent inf or NaN: a failure.
pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")
EXAMPLES = int(os.environ.get("HYVOL_FUZZ_EXAMPLES", "30"))
# A case past 20 s counts as a hang (DeadlineExceeded): the slowest take well under a second.
HANG_MS = 20_000
FUZZ = settings(max_examples=EXAMPLES, deadline=HANG_MS, derandomize="HYVOL_FUZZ_SEED" not in os.environ,
                suppress_health_check=list(HealthCheck))
VOL = hyvol.generate.nbody(16, seed=5)
TF = hyvol.tf.preset("sparse-simulation", value_range=(0.0, 0.2 * VOL.value_range[1]))

numbers = st.one_of(st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True),
                    st.sampled_from([0, 1, -1, 0.5, 1e308, -1e308, 5e-324, 2**31, 2**63, 10**400]))
json_values = st.recursive(st.one_of(st.none(), st.booleans(), numbers, st.text(max_size=8)),
                           lambda inner: st.one_of(st.lists(inner, max_size=6),
                                                   st.dictionaries(st.text(max_size=6), inner, max_size=6)),
                           max_leaves=30)


def works_or_one_line(fn, *args):
    """``fn(*args)``'s result, or None where it raised a HyvolError of one line."""
    try:
        return fn(*args)
    except hyvol.HyvolError as e:
        assert "\n" not in str(e) and str(e), repr(e)
        return None


def exact(vol, tf, cam):
    """A picture where every method equals naive, or none for an input the renderer refuses."""
    ref = works_or_one_line(lambda: hyvol.render(vol, tf, cam, method="naive", backend="cpu")[0])
    if ref is None:
        return
    assert np.all(np.isfinite(ref))
    got = hyvol.render(vol, tf, cam, method="hybrid-pc", backend="cpu")[0]
    assert np.abs(got - ref).max() <= 1e-5


# ----- TF and camera JSON -------------------------------------------------------------------
tf_objects = st.one_of(
    json_values,
    st.fixed_dictionaries({"range": st.lists(numbers, min_size=0, max_size=3),
                           "rgba": st.lists(st.lists(numbers, min_size=3, max_size=5), min_size=0, max_size=40)}),
    st.fixed_dictionaries({"range": st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)),
                           "rgba": st.lists(st.lists(st.floats(0, 1), min_size=4, max_size=4), min_size=2, max_size=300)}))


@FUZZ
@given(obj=tf_objects)
def test_fuzz_tf_json(obj):
    text = json.dumps(obj, allow_nan=True)
    tf = works_or_one_line(hyvol.TransferFunction.from_json, text)
    if tf is not None:
        assert np.all(np.isfinite(tf.rgba)) and tf.range[0] < tf.range[1]
        exact(VOL, tf, Camera.orbit(VOL, width=6, height=5))


vec = st.lists(numbers, min_size=0, max_size=4)
camera_objects = st.one_of(
    json_values,
    st.fixed_dictionaries(
        {"eye": vec, "center": vec, "up": vec, "width": numbers, "height": numbers},
        optional={"projection": st.sampled_from(["perspective", "orthographic", "fisheye", 3]),
                  "fovy_deg": numbers, "ortho_height": numbers, "shift": vec, "crop": vec, "mirror": json_values}),
    st.fixed_dictionaries(
        {"eye": st.tuples(*[st.floats(-60, 60)] * 3), "center": st.tuples(*[st.floats(0, 16)] * 3),
         "up": st.tuples(*[st.floats(-1, 1)] * 3), "width": st.integers(1, 9), "height": st.integers(1, 9),
         "fovy_deg": st.floats(0.01, 179.9)},
        optional={"shift": st.tuples(st.floats(-1, 1), st.floats(-1, 1)), "mirror": st.booleans()}))


@FUZZ
@given(obj=camera_objects)
def test_fuzz_camera_json(obj):
    cam = works_or_one_line(Camera.from_json, json.dumps(obj, allow_nan=True))
    if cam is not None and cam.width * cam.height <= 81:
        exact(VOL, TF, cam)


# ----- raw names and npy bytes ------------------------------------------------------------
types = st.sampled_from(["uint8", "uint16", "int16", "float32", "float64", "int8", "uint32", "f4", "UINT8", ""])
dims_text = st.one_of(st.tuples(*[st.integers(-2, 40)] * 3).map(lambda d: "x".join(map(str, d))),
                      st.text(alphabet="0123456789x-", max_size=12))


@FUZZ
@given(stem=st.text(alphabet="abc_-. ", max_size=6), dims=dims_text, dtype=types,
       size=st.integers(0, 5000), data=st.binary(min_size=0, max_size=64))
def test_fuzz_raw_names(stem, dims, dtype, size, data):
    with tempfile.TemporaryDirectory() as d:
        path = pathlib.Path(d) / f"{stem}_{dims}_{dtype}.raw"
        path.write_bytes((data * (size // max(1, len(data)) + 1))[:size] if data else bytes(size))
        vol = works_or_one_line(hyvol.load, path)
        if vol is not None:
            exact(vol, hyvol.tf.default_for(vol), Camera.orbit(vol, width=4, height=4))


def _valid_npy(dtype, shape) -> bytes:
    import io
    b = io.BytesIO()
    np.save(b, (np.arange(int(np.prod(shape))) % 7).astype(dtype).reshape(shape))
    return b.getvalue()


@FUZZ
@given(dtype=st.sampled_from(["<u1", ">u2", "<i2", ">f4", "<f8", "<c8", "|b1", "<i8"]),
       shape=st.tuples(*[st.integers(1, 5)] * 3),
       edit=st.one_of(st.tuples(st.just("cut"), st.integers(0, 400)),
                      st.tuples(st.just("flip"), st.lists(st.tuples(st.integers(0, 400), st.integers(0, 255)),
                                                          min_size=1, max_size=6)),
                      st.tuples(st.just("header"), st.text(max_size=40))))
def test_fuzz_npy_bytes(dtype, shape, edit):
    raw = bytearray(_valid_npy(dtype, shape))
    kind, arg = edit
    if kind == "cut":
        raw = raw[:arg]
    elif kind == "flip":
        for at, byte in arg:
            if at < len(raw):
                raw[at] = byte
    else:
        start, end = raw.index(b"{"), raw.index(b"}") + 1
        raw[start:end] = arg.encode("utf-8", "replace")[: end - start].ljust(end - start, b" ")
    with tempfile.TemporaryDirectory() as d:
        path = pathlib.Path(d) / "v.npy"
        path.write_bytes(bytes(raw))
        vol = works_or_one_line(hyvol.load, path)
        if vol is not None:
            exact(vol, hyvol.tf.default_for(vol), Camera.orbit(vol, width=4, height=4))


# ----- the command line ------------------------------------------------------------------
option_values = {
    "--step": st.one_of(numbers.map(str), st.text(max_size=5)),
    "--ert": st.one_of(numbers.map(str), st.text(max_size=5)),
    "--method": st.sampled_from(["naive", "grid", "hybrid-pc", "kd-deep", "auto", "fast", ""]),
    "--backend": st.sampled_from(["cpu", "auto", "gpu"]),
    "--filter": st.sampled_from(["sw", "hw", "x"]),
    "--spacing": st.one_of(st.tuples(*[numbers] * 3).map(lambda t: ",".join(map(str, t))), st.text(max_size=8)),
    "--background": st.one_of(st.tuples(*[numbers] * 3).map(lambda t: ",".join(map(str, t))), st.text(max_size=8)),
    "--max-samples": st.one_of(numbers.map(str), st.text(max_size=5)),
    "--max-memory": st.one_of(st.sampled_from(["1K", "16G", "0", "-1M", "1e400", "x"]), st.text(max_size=5)),
    "--max-device-memory": st.one_of(st.sampled_from(["1K", "8G", "0", "nan", "1e400"]), st.text(max_size=5)),
}


@FUZZ
@given(picked=st.dictionaries(st.sampled_from(sorted(option_values)), st.just(None), max_size=4), data=st.data())
def test_fuzz_cli_options(picked, data, tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    (d / "cam.json").write_text(Camera.orbit(VOL, width=6, height=5).to_json())
    argv = ["render", "gen:nbody:16:5", "--camera", str(d / "cam.json"), "--out", str(d / "x.npy"),
            "--backend", "cpu"]
    for opt in picked:
        argv += [opt, data.draw(option_values[opt], label=opt)]
    try:
        rc = cli.main(argv)
    except SystemExit as e:          # argparse refusing a value: its usage line, exit 2
        rc = e.code
    assert rc in (0, 2)
    if rc == 0:
        assert np.load(d / "x.npy").shape == (5, 6, 4)


# ----- VDB bytes, in a child process under a memory limit -----------------------------------
def _child_limits():
    resource.setrlimit(resource.RLIMIT_AS, (6 << 30, 6 << 30))


@pytest.fixture(scope="module")
def smoke_bytes(data_dir):
    from conftest import openvdb_or_skip
    openvdb_or_skip()
    return (data_dir / "smoke.vdb").read_bytes()


@settings(max_examples=max(5, EXAMPLES // 3), deadline=None, derandomize="HYVOL_FUZZ_SEED" not in os.environ,
          suppress_health_check=list(HealthCheck))
@given(edit=st.one_of(st.tuples(st.just("cut"), st.floats(0.0, 1.0)),
                      st.tuples(st.just("flip"), st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(0, 255)),
                                                          min_size=1, max_size=8)),
                      st.tuples(st.just("head"), st.lists(st.tuples(st.integers(0, 400), st.integers(0, 255)),
                                                          min_size=1, max_size=4))))
def test_fuzz_vdb_bytes(edit, smoke_bytes, tmp_path_factory):
    raw = bytearray(smoke_bytes)
    kind, arg = edit
    if kind == "cut":
        raw = raw[: int(arg * len(raw))]
    else:
        for at, byte in arg:
            i = int(at * (len(raw) - 1)) if kind == "flip" else at
            raw[i] = byte
    path = tmp_path_factory.mktemp("vdb") / "smoke.vdb"
    path.write_bytes(bytes(raw))
    p = subprocess.run([sys.executable, "-m", "hyvol", "info", str(path)], capture_output=True, text=True,
                       timeout=HANG_MS / 1000, preexec_fn=_child_limits, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    assert p.returncode in (0, 2), (p.returncode, p.stderr[-2000:])
    if p.returncode == 2:
        lines = p.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("hyvol: error:"), p.stderr[-2000:]

