"""hyvol.render / hyvol.Renderer: backend choice, state across frames, bad input; `hyvol render`."""
import json

import numpy as np
import pytest

import hyvol
from conftest import run_cli
from hyvol.camera import Camera
from hyvol.rendering import cuda_status
from hyvol.errors import CameraError, DeviceError, MethodError


@pytest.fixture(scope="module")
def nbody():
    return hyvol.generate.nbody(64)


@pytest.fixture(scope="module")
def bonsai(data_dir):
    return hyvol.load(data_dir / "bonsai_256x256x256_uint8.raw")


def test_auto_falls_back_to_the_cpu_with_one_warning_line(nbody, capfd):
    ok, why = cuda_status()
    if ok:
        pytest.skip("a CUDA device works here")
    tf = hyvol.tf.default_for(nbody)
    img, st, counts = hyvol.render(nbody, tf, Camera.orbit(nbody, width=8, height=8), method="naive")
    assert st["backend"] == "cpu" and counts is None and st["samples"] is None
    err = capfd.readouterr().err.strip().splitlines()
    assert len([line for line in err if "rendering on the CPU" in line]) == 1
    with pytest.raises(DeviceError, match="CUDA backend unavailable"):
        hyvol.render(nbody, tf, Camera.orbit(nbody, width=8, height=8), backend="cuda")


def test_stats_have_the_design_keys(nbody):
    tf = hyvol.tf.default_for(nbody)
    _, st, counts = hyvol.render(nbody, tf, Camera.orbit(nbody, width=12, height=10), method="hybrid-pc",
                                 backend="cpu", counters=True)
    from hyvol.rendering import STATS_KEYS
    assert set(STATS_KEYS) <= set(st)
    assert (st["width"], st["height"]) == (12, 10)
    assert counts["samples"].shape == counts["steps"].shape == (10, 12)
    assert st["samples"] == counts["samples"].sum() and st["steps"] == counts["steps"].sum()
    assert st["leaves"] > 0 and st["nodes"] >= st["leaves"] and st["index_bytes"] > 0
    # the whole call on the host clock holds the march
    assert st["frame_ms"] >= st["render_ms"] > 0
    json.dumps(st)


def test_renderer_uploads_the_volume_once_and_only_what_changed(bonsai):
    tf = hyvol.tf.default_for(bonsai)
    r = hyvol.Renderer(bonsai, tf, "hybrid-pc", backend="cpu")
    b = r.backend
    assert b.uploads.count("volume") == 1 and "cell_submask" in b.uploads
    cam_a = Camera.orbit(bonsai, width=16, height=16)
    cam_b = Camera.orbit(bonsai, width=16, height=16, azimuth_deg=200)
    img_a, _, _ = r.render(cam_a)
    b.uploads.clear()
    img_b, _, _ = r.render(cam_b)
    assert set(b.uploads) <= {"leaves"}               # a camera change: the leaf order at most
    assert not np.array_equal(img_a, img_b)
    b.uploads.clear()
    r.render(cam_b)
    assert b.uploads == []                             # the same frame again: nothing
    # A colour-only TF edit keeps the occupancy: the TF table goes up, the index stays.
    rgba = tf.rgba.astype(np.float64)
    rgba[:, :3] = rgba[:, ::-1][:, 1:]
    r.set_tf(hyvol.TransferFunction(rgba, tf.range))
    assert b.uploads == ["tf"]
    # An opacity edit that empties values re-classifies: bits (and maybe leaves) change, never the volume.
    b.uploads.clear()
    rgba2 = tf.rgba.astype(np.float64)
    rgba2[: tf.n // 2, 3] = 0.0
    tf2 = hyvol.TransferFunction(rgba2, tf.range)
    r.set_tf(tf2)
    assert "tf" in b.uploads and "cell_submask" in b.uploads and "volume" not in b.uploads
    img2, _, _ = r.render(cam_b)
    fresh, _, _ = hyvol.render(bonsai, tf2, cam_b, method="naive", backend="cpu")
    assert np.abs(img2 - fresh).max() <= 1e-5


def test_a_camera_that_misses_the_volume_gives_an_empty_image(nbody):
    tf = hyvol.tf.default_for(nbody)
    ext = np.asarray(nbody.extent)
    away = Camera.look_at(ext * 3, ext * 6, (0, 0, 1), 10, 10)   # looking away from the volume
    for method in ("naive", "hybrid-pc", "kd-deep"):
        img, st, counts = hyvol.render(nbody, tf, away, method=method, backend="cpu", counters=True)
        assert img.shape == (10, 10, 4) and not img.any() and not counts["samples"].any()


@pytest.mark.parametrize("kw, err, words", [
    ({"method": "fastest"}, MethodError, "unknown method"),
    ({"backend": "opencl"}, MethodError, "unknown backend"),
    ({"filter": "cubic"}, MethodError, "unknown filter"),
    ({"step": 0}, MethodError, "step"),
    ({"step": float("nan")}, MethodError, "step"),
    ({"ert": 0}, MethodError, "ert"),
    ({"ert": 1.5}, MethodError, "ert"),
    ({"filter": "hw", "backend": "cpu"}, MethodError, "no 'hw' filter"),
])
def test_bad_options_raise_one_line_errors(nbody, kw, err, words):
    tf = hyvol.tf.default_for(nbody)
    with pytest.raises(err) as e:
        hyvol.render(nbody, tf, Camera.orbit(nbody, width=4, height=4), **{"backend": "cpu", **kw})
    assert words in str(e.value) and "\n" not in str(e.value)


def test_not_a_camera_is_a_camera_error(nbody):
    with pytest.raises(CameraError):
        hyvol.render(nbody, hyvol.tf.default_for(nbody), {"eye": [0, 0, 0]}, backend="cpu")


def test_render_accepts_an_index_and_matches_the_volume_path(nbody):
    tf = hyvol.tf.default_for(nbody)
    cam = Camera.orbit(nbody, width=16, height=16)
    index = hyvol.build(nbody, tf, "kd-deep")
    a, st, _ = hyvol.render(index, tf, cam, method="kd-deep", backend="cpu")
    b, _, _ = hyvol.render(nbody, tf, cam, method="kd-deep", backend="cpu")
    assert np.array_equal(a, b) and st["build_ms"] == 0.0


def _write_camera(path, vol, **kw):
    Camera.orbit(vol, width=24, height=20, **kw).save(path)
    return path


def test_cli_render_writes_npy_png_exr_stats_and_counts(tmp_path, data_dir):
    vol_path = data_dir / "bonsai_256x256x256_uint8.raw"
    cam = _write_camera(tmp_path / "cam.json", hyvol.load(vol_path))
    rc, out, err = run_cli("render", vol_path, "--camera", cam, "--method", "hybrid-pc", "--backend", "cpu",
                           "--out", tmp_path / "img.npy", "--stats", tmp_path / "s.json",
                           "--counts", tmp_path / "c.npy")
    assert rc == 0, err
    img = np.load(tmp_path / "img.npy")
    assert img.shape == (20, 24, 4) and img.dtype == np.float32 and img[..., 3].max() > 0.1
    st = json.loads((tmp_path / "s.json").read_text())
    assert st["method"] == "hybrid-pc" and st["width"] == 24 and st["height"] == 20
    counts = np.load(tmp_path / "c.npy")
    assert counts.shape == (2, 20, 24) and counts.dtype == np.int32 and counts[0].sum() == st["samples"]
    # the API renders the same frame
    ref, _, _ = hyvol.render(hyvol.load(vol_path), hyvol.tf.default_for(hyvol.load(vol_path)),
                             Camera.load(cam), method="hybrid-pc", backend="cpu")
    assert np.array_equal(img, ref)
    rc, _, err = run_cli("render", vol_path, "--camera", cam, "--backend", "cpu", "--out", tmp_path / "img.png")
    assert rc == 0, err
    from matplotlib import image as mimage
    png = mimage.imread(tmp_path / "img.png")
    assert png.shape == (20, 24, 4)
    from hyvol.rendering.image_io import to_png_rgba8
    assert np.abs(png * 255 - to_png_rgba8(img)).max() <= 0.51
    try:
        import OpenEXR
    except ImportError:
        return
    rc, _, err = run_cli("render", vol_path, "--camera", cam, "--backend", "cpu", "--out", tmp_path / "img.exr")
    assert rc == 0, err
    with OpenEXR.File(str(tmp_path / "img.exr")) as f:
        exr = f.channels()["RGBA"].pixels
    assert np.array_equal(exr, img)


def test_srgb_png_encoding_of_known_values():
    from hyvol.rendering.image_io import to_png_rgba8
    rgba = np.array([[[0.5, 0.0, 0.0, 0.5], [0.002, 0.0, 1.0, 1.0], [0.0, 0.0, 0.0, 0.0]]], np.float32)
    px = to_png_rgba8(rgba)
    assert px[0, 0].tolist() == [255, 0, 0, 128]       # straight colour 1.0 at alpha 0.5
    assert px[0, 1].tolist() == [7, 0, 255, 255]       # 12.92 * 0.002 * 255 = 6.6
    assert px[0, 2].tolist() == [0, 0, 0, 0]


@pytest.mark.parametrize("change, words", [
    ({"--out": "img.tiff"}, "--out must end in"),
    ({"--camera": "missing.json"}, "camera file not found"),
    ({"--camera": "bad.json"}, "camera"),
    ({"--step": "-1"}, "step"),
    ({"--ert": "2"}, "ert"),
    ({"--backend": "cuda"}, "CUDA"),
])
def test_cli_bad_input_is_one_line_and_exit_2(tmp_path, nbody, change, words):
    (tmp_path / "bad.json").write_text(json.dumps({"eye": [1, 1, 1], "center": [1, 1, 1], "up": [0, 0, 1],
                                                   "width": 4, "height": 4, "fovy_deg": 40}))
    _write_camera(tmp_path / "cam.json", nbody)
    if change.get("--backend") == "cuda" and cuda_status()[0]:
        pytest.skip("a CUDA device works here")
    args = {"--camera": "cam.json", "--out": "img.npy", "--backend": "cpu", **change}
    argv = ["render", "gen:nbody:64"]
    for k, v in args.items():
        argv += [k, str(tmp_path / v) if k in ("--camera", "--out") else v]
    rc, out, err = run_cli(*argv)
    assert rc == 2, (out, err)
    lines = [x for x in err.strip().splitlines() if x.startswith("hyvol: error")]
    assert len(lines) == 1 and words in lines[0] and "Traceback" not in err
    assert not (tmp_path / "img.npy").exists()


def test_cli_never_overwrites_an_input(tmp_path, nbody):
    cam = _write_camera(tmp_path / "cam.json", nbody)
    before = cam.read_text()
    rc, _, err = run_cli("render", "gen:nbody:64", "--camera", cam, "--backend", "cpu", "--out",
                         tmp_path / "x.npy", "--stats", cam)
    assert rc == 2 and "overwrite" in err and cam.read_text() == before


def test_auto_renders_with_the_method_it_picks_and_equals_naive(nbody):
    tf = hyvol.tf.default_for(nbody)
    cam = Camera.orbit(nbody, width=20, height=20)
    img, st, _ = hyvol.render(nbody, tf, cam, method="auto", backend="cpu")
    assert st["method"] in ("naive", "grid", "kd-shallow", "kd-deep", "hybrid-mm", "hybrid-pc")
    ref, _, _ = hyvol.render(nbody, tf, cam, method="naive", backend="cpu")
    assert np.abs(img - ref).max() <= 1e-5


def test_a_crop_renders_the_same_pixels_as_the_full_frame(bonsai):
    tf = hyvol.tf.default_for(bonsai)
    full_cam = Camera.orbit(bonsai, width=40, height=30, azimuth_deg=80)
    d = full_cam.to_dict()
    d["crop"] = [7, 5, 29, 23]
    d["shift"] = [0.0, 0.0]
    full, _, _ = hyvol.render(bonsai, tf, full_cam, method="hybrid-pc", backend="cpu")
    part, st, _ = hyvol.render(bonsai, tf, Camera.from_dict(d), method="hybrid-pc", backend="cpu")
    assert part.shape == (18, 22, 4) and (st["width"], st["height"]) == (22, 18)
    assert np.array_equal(part, full[5:23, 7:29])
    # a lens shift of half the larger side moves the picture by half the frame's width
    d = full_cam.to_dict()
    d["shift"] = [0.25, 0.0]
    shifted, _, _ = hyvol.render(bonsai, tf, Camera.from_dict(d), method="hybrid-pc", backend="cpu")
    assert not np.array_equal(shifted, full) and shifted[..., 3].max() > 0.1


def test_bands_over_threads_render_the_same_image(bonsai):
    tf = hyvol.tf.default_for(bonsai)
    cam = Camera.orbit(bonsai, width=24, height=37)
    one, _, c1 = hyvol.Renderer(bonsai, tf, "grid", backend="cpu", threads=1).render(cam, counters=True)
    many, _, c3 = hyvol.Renderer(bonsai, tf, "grid", backend="cpu", threads=3).render(cam, counters=True)
    assert np.array_equal(one, many) and np.array_equal(c1["samples"], c3["samples"])


@pytest.mark.parametrize("method", ["naive", "grid", "kd-deep", "hybrid-pc"])
def test_set_spacing_renders_what_a_volume_of_that_spacing_renders(nbody, method):
    # The add-on folds an object's scale into the spacing of the renderer it keeps.
    tf = hyvol.tf.preset("sparse-simulation", value_range=(0.0, 0.1 * nbody.value_range[1]))
    spacing = (2.0, 1.0, 0.5)
    scaled = hyvol.Volume(nbody.data, spacing=spacing)
    cam = Camera.orbit(scaled, width=24, height=20, azimuth_deg=60)
    r = hyvol.Renderer(nbody, tf, method, backend="cpu")
    r.render(Camera.orbit(nbody, width=8, height=8))
    r.set_spacing(spacing)
    assert r.volume.spacing == spacing and r.volume.data is nbody.data    # no copy of the voxels
    got, st, counts = r.render(cam, counters=True)
    want, _, want_counts = hyvol.Renderer(scaled, tf, method, backend="cpu").render(cam, counters=True)
    assert want[..., 3].max() > 0.2
    assert np.abs(got - want).max() <= 1e-6 and np.array_equal(counts["samples"], want_counts["samples"])
    with pytest.raises(hyvol.errors.VolumeError, match="spacing"):
        r.set_spacing((1.0, 0.0, 1.0))


def test_a_mirrored_camera_sees_the_mirror_image(nbody):
    # The camera of a mirrored volume's space (frame left-handed) on the volume equals the
    # plain camera, mirrored through x = X/2, on the volume flipped along x.
    tf = hyvol.tf.preset("sparse-simulation", value_range=(0.0, 0.1 * nbody.value_range[1]))
    X = nbody.extent[0]
    cam = Camera.look_at((X * 1.7, -40.0, 30.0), (X * 0.4, 30.0, 28.0), (0.1, 0.2, 1.0), width=26, height=19)
    flip = lambda p: (X - p[0], p[1], p[2])  # noqa: E731
    mirrored = Camera.from_dict({**cam.to_dict(), "eye": flip(cam.eye), "center": flip(cam.center),
                                 "up": (-cam.up[0], cam.up[1], cam.up[2]), "mirror": True})
    assert Camera.from_json(mirrored.to_json()).mirror is True
    flipped = hyvol.Volume(np.ascontiguousarray(nbody.data[:, :, ::-1]))
    for method in ("naive", "hybrid-pc"):
        got, _, _ = hyvol.render(flipped, tf, mirrored, method=method, backend="cpu")
        want, _, _ = hyvol.render(nbody, tf, cam, method=method, backend="cpu")
        assert want[..., 3].max() > 0.2
        assert np.abs(got - want).max() <= 1e-4, method
    with pytest.raises(CameraError, match="mirror"):
        Camera.from_dict({**cam.to_dict(), "mirror": "yes"})


def test_render_is_a_plain_function_beside_the_rendering_package():
    import inspect
    import types
    import hyvol.rendering
    assert inspect.isfunction(hyvol.render) and hyvol.render.__module__ == "hyvol.rendering"
    assert isinstance(hyvol.rendering, types.ModuleType) and not callable(hyvol.rendering)
    assert hyvol.Renderer is hyvol.rendering.Renderer
