"""Hostile input: nothing destroyed, nothing crashes, no runaway time or memory, one line each.

Each case here was found by trying to break hyvol; each stays as a regression test.
"""
import json
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import hyvol
from conftest import one_line, run_cli
from hyvol import files, limits
from hyvol.camera import Camera
from hyvol.errors import BudgetError, CameraError, DeviceError, OutputError, TransferFunctionError, VolumeError

CAM = {"eye": [80, 60, 70], "center": [16, 16, 16], "up": [0, 0, 1], "width": 24, "height": 20,
       "projection": "perspective", "fovy_deg": 30}


@pytest.fixture
def scene(tmp_path):
    (tmp_path / "cam.json").write_text(json.dumps(CAM))
    vol = hyvol.generate.nbody(32, seed=2)
    np.save(tmp_path / "vol.npy", vol.data)
    hyvol.tf.preset("sparse-simulation", value_range=(0.0, 0.1 * vol.value_range[1])).save(tmp_path / "tf.json")
    return tmp_path


def render_args(d, *extra):
    return ["render", d / "vol.npy", "--tf", d / "tf.json", "--camera", d / "cam.json", "--backend", "cpu", *extra]


# ----- outputs never touch inputs ---------------------------------------------------------
@pytest.mark.parametrize("option", ["--out", "--stats", "--counts"])
def test_a_hard_link_to_an_input_is_not_overwritten(scene, option):
    os.link(scene / "cam.json", scene / "cam_link.npy")
    before = (scene / "cam.json").read_bytes()
    args = {"--out": scene / "img.npy", "--stats": None, "--counts": None}
    args[option] = scene / "cam_link.npy"
    extra = [x for k, v in args.items() if v for x in (k, v)]
    rc, _, err = run_cli(*render_args(scene, *extra))
    assert rc == 2 and "would overwrite the input" in one_line(err)
    assert (scene / "cam.json").read_bytes() == before and not (scene / "img.npy").exists()


def test_build_outputs_may_not_be_its_inputs(scene):
    before = (scene / "vol.npy").read_bytes()
    rc, _, err = run_cli("build", scene / "vol.npy", "--tf", scene / "tf.json", "--method", "hybrid-pc",
                         "--leaves", scene / "vol.npy")
    assert rc == 2 and "would overwrite the input" in one_line(err) and (scene / "vol.npy").read_bytes() == before
    rc, _, err = run_cli("build", scene / "vol.npy", "--tf", scene / "tf.json", "--method", "hybrid-pc",
                         "--stats", scene / "tf.json")
    assert rc == 2 and "would overwrite the input" in one_line(err)


def test_two_outputs_may_not_name_one_file(scene):
    rc, _, err = run_cli(*render_args(scene, "--out", scene / "a.npy", "--stats", scene / "a.npy"))
    assert rc == 2 and "name the same file" in one_line(err) and not (scene / "a.npy").exists()


def test_out_with_an_upper_case_suffix_is_written_where_it_says(scene):
    rc, out, err = run_cli(*render_args(scene, "--out", scene / "X.NPY", "--counts", scene / "C.NPY"))
    assert rc == 0, err
    assert (scene / "X.NPY").is_file() and not (scene / "X.NPY.npy").exists()
    assert np.load(scene / "X.NPY").shape == (20, 24, 4) and np.load(scene / "C.NPY").shape == (2, 20, 24)


# ----- writes are atomic ------------------------------------------------------------------
def test_a_failed_write_leaves_the_old_file_whole_and_no_partial_file(tmp_path, monkeypatch):
    from hyvol.rendering import image_io
    path = tmp_path / "img.npy"
    good = np.ones((4, 4, 4), np.float32)
    image_io.save_image(path, good)

    def broken_save(f, arr):
        f.write(b"\x93NUMPY partial")
        raise OSError(27, "File too large")
    monkeypatch.setattr(image_io.np, "save", broken_save)
    with pytest.raises(OutputError, match="cannot write .* kept as it was: File too large"):
        image_io.save_image(path, np.zeros((4, 4, 4), np.float32))
    assert np.array_equal(np.load(path), good)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["img.npy"]


def test_a_write_past_the_file_size_limit_keeps_the_previous_output(scene):
    import resource
    out = scene / "img.npy"
    rc, _, err = run_cli(*render_args(scene, "--out", out))
    assert rc == 0, err
    good = out.read_bytes()
    p = subprocess.run([sys.executable, "-m", "hyvol", *map(str, render_args(scene, "--out", out, "--step", "0.5"))],
                       capture_output=True, text=True, timeout=300,
                       preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (2000, 2000)))
    assert p.returncode == 2 and "cannot write" in one_line(p.stderr) and "kept as it was" in p.stderr
    assert out.read_bytes() == good and not [q for q in scene.iterdir() if q.name.startswith(".")]


def test_an_interrupted_write_leaves_the_old_file_whole(tmp_path):
    path = tmp_path / "s.json"
    files.write_json(path, {"old": 1})
    with pytest.raises(KeyboardInterrupt):
        with files.atomic_write(path) as tmp:
            with open(tmp, "w") as f:
                f.write('{"new": ')
            raise KeyboardInterrupt
    assert json.loads(path.read_text()) == {"old": 1} and sorted(p.name for p in tmp_path.iterdir()) == ["s.json"]


def test_concurrent_writers_leave_one_whole_png(scene):
    procs = [subprocess.Popen([sys.executable, "-m", "hyvol", *map(str, render_args(scene, "--out", scene / "x.png"))],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) for _ in range(4)]
    assert [p.wait(timeout=300) for p in procs] == [0, 0, 0, 0]
    from matplotlib.image import imread
    assert imread(scene / "x.png").shape == (20, 24, 4)
    assert sorted(p.name for p in scene.iterdir() if p.name.startswith(".")) == []


def test_a_write_keeps_the_mode_a_plain_open_gives(tmp_path):
    files.write_json(tmp_path / "new.json", {})
    umask = os.umask(0)
    os.umask(umask)
    assert (tmp_path / "new.json").stat().st_mode & 0o777 == 0o666 & ~umask


# ----- budgets: checked before allocating or marching --------------------------------------
@pytest.mark.parametrize("extra, words", [
    (["--step", "1e-9"], "samples per ray"),
    (["--spacing", "1e-50,1,1", "--ert", "1"], "each spacing must be at least 1e-30"),
    (["--spacing", "1e300,1,1"], "each side of the box at most 1e+30"),
    (["--max-samples", "1000"], "budget of 1e+03"),
    (["--max-memory", "1K"], "GiB of host memory"),
    (["--max-memory", "lots"], "memory size looks like"),
])
def test_work_beyond_the_budget_is_refused_in_one_line(scene, extra, words):
    t0 = time.perf_counter()
    rc, _, err = run_cli(*render_args(scene, "--out", scene / "x.npy", *extra))
    assert rc == 2 and words in one_line(err) and not (scene / "x.npy").exists()
    assert time.perf_counter() - t0 < 20


def test_a_lattice_below_float32_resolution_is_refused():
    vol = hyvol.Volume(np.ones((4, 4, 4), np.float32))
    far = Camera.look_at((2e7, 2.0, 2.0), (2.0, 2.0, 2.0), width=4, height=4, fovy_deg=1e-4)
    with pytest.raises(BudgetError, match="float32's resolution"):
        hyvol.render(vol, hyvol.tf.default_for(vol), far, method="naive", backend="cpu", step=0.01)


def test_a_huge_camera_is_refused_before_anything_is_allocated():
    vol = hyvol.generate.nbody(16)
    with pytest.raises(BudgetError, match="GiB of host memory"):
        hyvol.render(vol, hyvol.tf.default_for(vol), Camera.orbit(vol, width=100000, height=20000), backend="cpu")
    with pytest.raises(CameraError, match="more than the 2147483647 pixels"):
        Camera.orbit(vol, width=100000, height=100000)


def test_the_budget_can_be_raised(monkeypatch):
    vol = hyvol.generate.nbody(16)
    cam = Camera.orbit(vol, width=8, height=8)
    monkeypatch.setattr(limits.budget, "max_samples", 10)
    with pytest.raises(BudgetError):
        hyvol.render(vol, hyvol.tf.default_for(vol), cam, backend="cpu")
    monkeypatch.setattr(limits.budget, "max_samples", 10**9)
    img, _, _ = hyvol.render(vol, hyvol.tf.default_for(vol), cam, backend="cpu")
    assert img.shape == (8, 8, 4)


def test_uploads_to_the_card_are_checked_against_its_free_memory_and_the_budget(monkeypatch):
    # The CUDA backend asks limits.check_device before each upload (tests/gpu runs it on a card).
    gib = 2**30
    card = (4 * gib, 80 * gib)
    limits.check_device("volume", 3 * gib, 0, 10 * gib, card)
    limits.check_device("volume", 6 * gib, 3 * gib, 10 * gib, card)       # replaces what it frees
    with pytest.raises(DeviceError, match=r"needs 5 GiB more on the card, which has 4 GiB of 80 GiB free"):
        limits.check_device("volume", 5 * gib, 0, 10 * gib, card)
    limits.check_device("volume", 5 * gib, 0, 10 * gib, None)            # a card that cannot say
    monkeypatch.setattr(limits.budget, "max_device_bytes", 12 * gib)
    limits.check_device("frame", 2 * gib, 0, 10 * gib, None)
    with pytest.raises(BudgetError, match=r"frame would take the card's share to 13 GiB, more than the budget of 12"):
        limits.check_device("frame", 3 * gib, 0, 10 * gib, card)
    assert not isinstance(BudgetError("x"), DeviceError)


def test_max_device_memory_is_a_render_option(scene):
    rc, _, err = run_cli(*render_args(scene, "--out", scene / "x.npy", "--max-device-memory", "lots"))
    assert rc == 2 and "memory size looks like" in one_line(err) and not (scene / "x.npy").exists()


def test_an_x_y_slice_past_the_cpu_backends_2_gib_is_refused():
    # 16385 x 32768 float32 voxels a slice: 2 GiB + 128 KiB of zero pages, never touched.
    vol = hyvol.Volume(np.zeros((1, 16385, 32768), np.float32))
    with pytest.raises(DeviceError, match="x-y slices of at most"):
        hyvol.Renderer(vol, hyvol.tf.default_for(vol), "naive", backend="cpu")


def test_an_axis_of_2_to_the_31_voxels_is_refused():
    with pytest.raises(VolumeError, match="an axis of 2147483648 voxels or more"):
        hyvol.Volume(np.zeros((1, 1, 2**31), np.uint8))


@pytest.mark.parametrize("what, option", [("TF", "--tf"), ("camera", "--camera")])
def test_a_device_as_a_json_input_is_refused_at_once(scene, what, option):
    args = render_args(scene, "--out", scene / "x.npy")
    args[args.index(option) + 1] = "/dev/zero"
    t0 = time.perf_counter()
    rc, _, err = run_cli(*args)
    assert rc == 2 and "not a regular file" in one_line(err) and time.perf_counter() - t0 < 20


def test_ctrl_c_stops_a_cpu_render_within_a_second_and_writes_nothing(scene):
    big = dict(CAM, width=1600, height=1600)
    (scene / "big.json").write_text(json.dumps(big))
    args = [sys.executable, "-m", "hyvol", "render", "gen:nbody:256", "--method", "naive", "--backend", "cpu",
            "--step", "0.05", "--ert", "1", "--camera", str(scene / "big.json"), "--out", str(scene / "x.png")]
    p = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(4.0)        # past start-up and the volume: marching
    assert p.poll() is None, p.communicate()
    t0 = time.perf_counter()
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=30)
    assert time.perf_counter() - t0 < 1.5, err
    assert p.returncode == 130 and "interrupted" in err and "Traceback" not in err
    assert not (scene / "x.png").exists() and not [q for q in scene.iterdir() if q.name.startswith(".")]


# ----- wrong output with exit 0, no longer ---------------------------------------------------
def test_float64_beyond_float32_is_refused():
    data = np.zeros((4, 4, 4), np.float64)
    data[1, 1, 1] = 1e39
    with pytest.raises(VolumeError, match="beyond float32"):
        hyvol.Volume(data)


def _occupancy_and_samples(vol, tf):
    idx = hyvol.build(vol, tf, "hybrid-pc")
    _, st, _ = hyvol.render(idx, tf, Camera.orbit(vol, width=48, height=40), method="hybrid-pc", backend="cpu",
                            counters=True)
    return idx.stats["occupancy"], st["samples"], len(idx.leaves)


def test_classification_is_the_same_at_any_magnitude():
    base = hyvol.Volume(hyvol.generate.nbody(64, seed=1).data.astype(np.float32))
    tf = hyvol.tf.preset("sparse-simulation", value_range=(0.0, 0.1 * base.value_range[1]))
    want = _occupancy_and_samples(base, tf)
    for scale in (1e-15, 1e-24, 1e20):
        vol = hyvol.Volume((base.data * np.float32(scale)).astype(np.float32))
        scaled_tf = hyvol.TransferFunction(tf.rgba, (tf.range[0] * scale, tf.range[1] * scale))
        occ, samples, leaves = _occupancy_and_samples(vol, scaled_tf)
        assert abs(occ - want[0]) <= 1e-3 * want[0] and leaves == want[2], scale
        assert abs(samples - want[1]) <= 1e-3 * want[1], scale


def test_an_outlier_beyond_the_tfs_range_costs_no_resolution():
    base = hyvol.Volume(hyvol.generate.nbody(64, seed=1).data.astype(np.float32))
    tf = hyvol.tf.preset("sparse-simulation", value_range=(0.0, 0.1 * base.value_range[1]))
    want = _occupancy_and_samples(base, tf)
    data = base.data.copy()
    data[0, 0, 0] = 1e30                  # one voxel far past the TF's range (alpha there: its last entry)
    got = _occupancy_and_samples(hyvol.Volume(data), tf)
    # The outlier costs its own neighbourhood (the cells its trilinear reach touches), not the
    # volume: binned over the data range, every value of the TF's range would share one bin
    # and every cell would count as occupied.
    assert got[2] >= want[2]
    assert want[0] <= got[0] <= want[0] + 8 / data.size
    assert got[1] <= 1.5 * want[1]


def test_a_shared_renderer_never_renders_a_mix_of_two_tfs():
    vol = hyvol.generate.nbody(48, seed=3)
    tfs = [hyvol.tf.preset(p, value_range=(0.0, 0.1 * vol.value_range[1])) for p in ("sparse-simulation", "smoke")]
    cam = Camera.orbit(vol, width=32, height=24)
    refs = [hyvol.render(vol, tf, cam, method="hybrid-pc", backend="cpu")[0] for tf in tfs]
    assert np.abs(refs[0] - refs[1]).max() > 1e-2
    r = hyvol.Renderer(vol, tfs[0], "hybrid-pc", backend="cpu")
    stop = threading.Event()

    def edit():
        i = 0
        while not stop.is_set():
            r.set_tf(tfs[i % 2])
            i += 1
    t = threading.Thread(target=edit)
    t.start()
    try:
        frames = [r.render(cam)[0] for _ in range(24)]
    finally:
        stop.set()
        t.join()
    for img in frames:
        assert min(np.abs(img - ref).max() for ref in refs) <= 1e-6


def test_renderers_sharing_an_index_each_render_their_own_tf():
    vol = hyvol.generate.nbody(48, seed=3)
    tfs = [hyvol.tf.preset(p, value_range=(0.0, 0.1 * vol.value_range[1])) for p in ("sparse-simulation", "smoke")]
    cam = Camera.orbit(vol, width=32, height=24)
    refs = [hyvol.render(vol, tf, cam, method="hybrid-pc", backend="cpu")[0] for tf in tfs]
    idx = hyvol.build(vol, tfs[0], "hybrid-pc")
    rs = [hyvol.Renderer(idx, tf, "hybrid-pc", backend="cpu") for tf in tfs]
    out = {0: [], 1: []}

    def run(i):
        for _ in range(8):
            out[i].append(rs[i].render(cam)[0])
    ts = [threading.Thread(target=run, args=(i,)) for i in (0, 1)]
    [t.start() for t in ts]
    [t.join() for t in ts]
    for i in (0, 1):
        assert all(np.abs(img - refs[i]).max() <= 1e-6 for img in out[i])


# ----- tracebacks become one line ------------------------------------------------------------
def test_a_big_endian_npy_renders_with_every_method(tmp_path):
    vol = hyvol.generate.nbody(32, seed=2)
    np.save(tmp_path / "big.npy", vol.data.astype(">u2"))
    big = hyvol.load(tmp_path / "big.npy")
    tf = hyvol.tf.preset("sparse-simulation", value_range=(0.0, 0.1 * vol.value_range[1]))
    cam = Camera.orbit(big, width=16, height=16)
    ref = hyvol.render(big, tf, cam, method="naive", backend="cpu")[0]
    for method in ("grid", "kd-shallow", "kd-deep", "hybrid-mm", "hybrid-pc"):
        assert np.abs(hyvol.render(big, tf, cam, method=method, backend="cpu")[0] - ref).max() <= 1e-5, method


def test_an_npy_with_a_negative_shape_is_one_error(tmp_path):
    np.save(tmp_path / "v.npy", np.zeros((2, 2, 2), np.uint8))
    raw = (tmp_path / "v.npy").read_bytes().replace(b"(2, 2, 2)", b"(2, -2, 2)")
    (tmp_path / "neg.npy").write_bytes(raw)
    with pytest.raises(VolumeError, match="not a readable .npy"):
        hyvol.load(tmp_path / "neg.npy")


@pytest.mark.parametrize("width", [float("nan"), float("inf"), 2**31, -3, 2.5])
def test_camera_widths_that_are_no_pixel_count_are_one_error(width):
    with pytest.raises(CameraError, match="width|pixels"):
        Camera.from_dict({**CAM, "width": width})


@pytest.mark.parametrize("text, words", [
    ('{"range": [0, 1], "rgba": [[0,0,0,' + "1" * 5000 + "]]}", "will not read"),
    ("[" * 100000 + "]" * 100000, "nests too deeply"),
])
def test_json_python_will_not_read_is_one_error(text, words):
    with pytest.raises(TransferFunctionError, match=words):
        hyvol.TransferFunction.from_json(text)
    with pytest.raises(CameraError, match=words):
        Camera.from_json(text)


def test_a_file_beyond_the_json_size_limit_is_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(files, "MAX_TEXT_BYTES", 100)
    (tmp_path / "tf.json").write_text(" " * 200)
    with pytest.raises(TransferFunctionError, match="more than the 100"):
        hyvol.TransferFunction.load(tmp_path / "tf.json")


def test_the_output_error_type_is_the_cli_one_line():
    assert issubclass(OutputError, hyvol.HyvolError) and issubclass(BudgetError, hyvol.HyvolError)


# ----- damaged and oversized VDB files ---------------------------------------------------------
@pytest.mark.parametrize("keep", [200, 0.5, 0.9])
def test_a_truncated_vdb_is_refused_in_one_line(data_dir, tmp_path, keep):
    from conftest import openvdb_or_skip
    openvdb_or_skip()
    raw = (data_dir / "smoke.vdb").read_bytes()
    cut = tmp_path / "cut.vdb"
    cut.write_bytes(raw[: keep if isinstance(keep, int) else int(keep * len(raw))])
    t0 = time.perf_counter()
    rc, _, err = run_cli("info", cut)
    assert rc == 2 and "damaged or truncated" in one_line(err) and time.perf_counter() - t0 < 20


def test_a_vdb_metadata_type_that_disagrees_with_its_size_is_refused_at_once(data_dir, tmp_path):
    # Found by the fuzzer: "vec3i" turned into "vec2i" made OpenVDB read 8 of the value's 12
    # bytes, lose its frame and spend a minute reading garbage as a string length.
    from conftest import openvdb_or_skip
    openvdb_or_skip()
    raw = bytearray((data_dir / "smoke.vdb").read_bytes())
    at = raw.index(b"vec3i")
    raw[at + 3] = ord("2")
    bad = tmp_path / "bad.vdb"
    bad.write_bytes(bytes(raw))
    t0 = time.perf_counter()
    rc, _, err = run_cli("info", bad)
    assert rc == 2 and "of type vec2i holds 12 bytes" in one_line(err) and time.perf_counter() - t0 < 20


def test_a_vdb_whose_voxels_lie_far_apart_is_checked_against_the_budget(tmp_path, ov):
    g = ov.FloatGrid()
    g.name = "density"
    acc = g.getAccessor()
    acc.setValueOn((0, 0, 0), 1.0)
    acc.setValueOn((1289, 1289, 1289), 1.0)
    ov.write(str(tmp_path / "apart.vdb"), grids=[g])
    rc, _, err = run_cli("info", tmp_path / "apart.vdb", "--max-memory", "1G", "--storage", "dense")
    assert rc == 2 and "1290x1290x1290 voxels" in one_line(err) and "budget" in err
    rc, out, err = run_cli("info", tmp_path / "apart.vdb", "--max-memory", "1G")   # auto: read as its bricks
    assert rc == 0 and "storage     sparse" in out, err
    far = ov.FloatGrid()
    far.name = "density"
    acc = far.getAccessor()
    acc.setValueOn((-2**31 + 1, 0, 0), 1.0)
    acc.setValueOn((2**31 - 2, 0, 0), 1.0)
    ov.write(str(tmp_path / "far.vdb"), grids=[far])
    rc, _, err = run_cli("info", tmp_path / "far.vdb", "--storage", "dense")
    assert rc == 2 and "budget" in one_line(err)
    rc, _, err = run_cli("info", tmp_path / "far.vdb")      # 2^32 voxels along x: past the 2^31 an axis may hold
    assert rc == 2 and "2147483648" in one_line(err)
