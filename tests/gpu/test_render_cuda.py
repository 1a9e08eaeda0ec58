"""The CUDA engine: the float64 integral, Warp's frames, every method = naive in both filter
modes, hw within 2/255 of sw, counters, state across frames, out of GPU memory.

Needs no Warp: Warp's side is the frames saved in warp_frames.npz (tests/test_render_frames.py
checks on the CPU that Warp still renders exactly those).
"""
import pathlib

import numpy as np
import pytest

import hyvol
from hyvol.camera import Camera
from hyvol import limits
from hyvol.errors import DeviceError
from hyvol.reference import march as reference

HERE = pathlib.Path(__file__).resolve().parent
SKIPPING = ("grid", "kd-shallow", "kd-deep", "hybrid-mm", "hybrid-pc")


@pytest.fixture(scope="module")
def vols(data_dir):
    from hyvol import generate
    out = {"bonsai": hyvol.load(data_dir / "bonsai_256x256x256_uint8.raw"),
           "aneurism": hyvol.load(data_dir / "aneurism_256x256x256_uint8.raw"),
           "nbody": generate.nbody(128)}
    smoke = [p for p in (data_dir / "smoke.npy", data_dir / "smoke.vdb") if p.is_file()]
    for p in smoke:
        try:
            out["smoke"] = hyvol.load(p)
            break
        except hyvol.HyvolError:
            pass
    return out


def test_the_engine_reports_a_device():
    from hyvol import _cuda
    ok, why = _cuda.device_status()
    assert ok, why
    assert _cuda.device_name() != "none"


def test_cuda_sw_naive_matches_the_float64_reference(vols):
    vol = vols["bonsai"]
    tf = hyvol.tf.default_for(vol)
    d = Camera.orbit(vol, width=256, height=256).to_dict()
    d["crop"] = [104, 96, 136, 128]   # the CPU test's window: no ray there ends within an ulp of a lattice point
    cam = Camera.from_dict(d)
    for ert in (0.99, 1.0):
        ref, lattice, oracle = reference(vol, tf, cam, ert=ert)
        img, st, c = hyvol.render(vol, tf, cam, method="naive", backend="cuda", filter="sw", ert=ert, counters=True)
        assert st["backend"] == "cuda" and ref[..., 3].max() > 0.5
        assert np.abs(img - ref).max() <= 1e-4
        if ert == 1.0:
            assert np.array_equal(c["samples"], lattice)


def test_cuda_sw_matches_the_saved_warp_frames(vols):
    from test_render_frames import SCENES, scene
    saved = np.load(HERE / "warp_frames.npz")
    for name in SCENES:
        vol, tf, cam, method, step, ert = scene(name, vols)
        img, _, _ = hyvol.render(vol, tf, cam, method=method, backend="cuda", filter="sw", step=step, ert=ert)
        err = np.abs(img - saved[name]).max()
        assert err <= 1e-4, f"{name}: |cuda - warp| = {err:g}"


def _cams(vol, res):
    ext = np.asarray(vol.extent, dtype=np.float64)
    c = ext / 2
    return {
        "persp": Camera.orbit(vol, width=res, height=res),
        "ortho": Camera.orthographic(c + np.array([1.5, -2.0, 0.7]) * ext, c, (0, 0, 1), res, res,
                                     ortho_height=float(ext.max()) * 1.1),
        "inside": Camera.look_at(c - 0.1 * ext, c + np.array([-0.4, 0.3, 0.25]) * ext, (0, 0, 1), res, res,
                                 fovy_deg=80),
        "grazing": Camera.look_at((c[0], -ext[1], ext[2]), (c[0], c[1], ext[2]), (0, 0, 1), res, res + 1,
                                  fovy_deg=40),
    }


CASES = [  # dataset, tf kind, camera, step, ert
    ("bonsai", "default", "persp", 1.0, 0.99),
    ("bonsai", "dense", "grazing", 1.0, 1.0),
    ("aneurism", "default", "ortho", 0.5, 1.0),
    ("aneurism", "spike", "inside", 2.0, 0.99),
    ("nbody", "default", "inside", 1.0, 1.0),
    ("nbody", "spike", "persp", 0.5, 0.99),
    ("smoke", "default", "persp", 2.0, 0.99),
    ("bonsai", "clear", "ortho", 1.0, 0.99),
]


def _tf(vol, kind):
    from test_render_exact import clear_tf, dense_tf, spike_tf
    return {"default": hyvol.tf.default_for, "dense": dense_tf, "spike": spike_tf, "clear": clear_tf}[kind](vol)


@pytest.mark.parametrize("filt", ["sw", "hw"])
@pytest.mark.parametrize("case", CASES, ids=["-".join(map(str, c)) for c in CASES])
def test_every_method_equals_naive_on_cuda(vols, case, filt):
    name, tf_kind, cam_kind, step, ert = case
    if name not in vols:
        pytest.skip(f"no {name} here")
    vol = vols[name]
    tf = _tf(vol, tf_kind)
    cam = _cams(vol, 96)[cam_kind]
    naive, _, nc = hyvol.render(vol, tf, cam, method="naive", backend="cuda", filter=filt, step=step, ert=ert,
                                counters=True)
    if tf_kind != "clear":
        assert naive[..., 3].max() > 0.01
    if ert == 1.0:
        _, lattice, _ = reference(vol, tf, cam, step=step, ert=ert) if name != "nbody" else (None, None, None)
        if lattice is not None:
            assert np.abs(nc["samples"] - lattice).max() <= 1
    counts = {}
    for method in SKIPPING:
        img, st, c = hyvol.render(vol, tf, cam, method=method, backend="cuda", filter=filt, step=step, ert=ert,
                                  counters=True)
        counts[method] = c
        err = np.abs(img - naive).max()
        assert err <= 1e-5, f"{method} {filt}: max |{method} - naive| = {err:g}"
        # exact: the same non-empty samples as naive, so never fewer samples than the oracle
        assert np.array_equal(c["nonempty"], nc["nonempty"]), method
        assert np.all(c["samples"] >= c["nonempty"]) and np.all(c["samples"] <= nc["samples"])
        if method == "hybrid-pc":
            # The same index with and without its sub-cell walk, each with and without the walk
            # over blocks of 4^3 cells first: exact every way, neither walk takes more samples
            # than the shallow leaves marched whole (the cells lie in them), and the block walk
            # takes the very same ones.
            # The cell walk crossing the empty cubes around empty cells cell by cell (skip off)
            # takes the very same samples as leaving each cube in one step, in fewer steps.
            got, imgs = {}, {}
            for sub in (False, True):
                for blocks, skip in ((False, True), (True, True), (False, False)):
                    r = hyvol.Renderer(vol, tf, method, backend="cuda", filter=filt)
                    r.sub_cells, r.cell_blocks, r.cell_skip = sub, blocks, skip
                    k = sub, blocks, skip
                    imgs[k], _, got[k] = r.render(cam, step=step, ert=ert, counters=True)
                    assert np.abs(imgs[k] - naive).max() <= 1e-5, f"sub_cells={sub} cell_blocks={blocks} skip={skip}"
                    assert np.array_equal(got[k]["nonempty"], nc["nonempty"]), f"sub={sub} blocks={blocks} skip={skip}"
                for other in ((True, True), (False, False)):
                    assert np.array_equal(imgs[sub, False, True], imgs[(sub, *other)]), (sub, other)
                    assert np.array_equal(got[sub, False, True]["samples"], got[(sub, *other)]["samples"]), (sub, other)
                assert got[sub, False, True]["steps"].sum() <= got[sub, False, False]["steps"].sum(), sub
            for sub in (False, True):
                assert np.all(got[sub, False, True]["samples"] <= counts["kd-shallow"]["samples"]), sub


# The texture unit's trilinear weights have 8 fractional bits, so a hw sample is off the sw
# one by up to 1/512 of a voxel's value step. Where values jump 0 -> 255 within a voxel under a
# steep TF (aneurism's vessel walls) that alone moves a pixel by up to about 2/255: a float64
# emulation of 8-bit weights (bench/probes/hw_weights_emulation.py) gives 0.64/255 rounding them and
# 1.74/255 truncating, against 0.31/0.44 on bonsai; the card measured 2.72/255. Hence the wider
# bound there.
HW_BOUND = {"bonsai": 2 / 255, "nbody": 2 / 255, "aneurism": 3 / 255}


def test_hw_filter_stays_near_sw(vols):
    # Compared without early termination: with it, a ray may stop one sample earlier in one
    # mode than in the other, which is termination, not the filter (printed for the record).
    for name, bound in HW_BOUND.items():
        vol = vols[name]
        tf = hyvol.tf.default_for(vol)
        cam = Camera.orbit(vol, width=128, height=128)
        err = {}
        for ert in (1.0, 0.99):
            sw, _, _ = hyvol.render(vol, tf, cam, method="hybrid-pc", backend="cuda", filter="sw", ert=ert)
            hw, _, _ = hyvol.render(vol, tf, cam, method="hybrid-pc", backend="cuda", filter="hw", ert=ert)
            assert sw[..., 3].max() > 0.1
            err[ert] = float(np.abs(hw - sw).max())
        print(f"{name}: max |hw - sw| = {255 * err[1.0]:.2f}/255 (ert off), {255 * err[0.99]:.2f}/255 (ert 0.99)")
        assert err[1.0] <= bound, name


def test_float_volumes_render_on_both_filters(vols):
    vol = vols["bonsai"]
    f32 = hyvol.Volume(vol.data.astype(np.float32), name="bonsai-f32")
    tf = hyvol.tf.default_for(vol)
    cam = Camera.orbit(vol, width=64, height=64)
    a, _, _ = hyvol.render(vol, tf, cam, method="hybrid-pc", backend="cuda")
    b, _, _ = hyvol.render(f32, tf, cam, method="hybrid-pc", backend="cuda")
    assert np.abs(a - b).max() <= 1e-5
    u16 = hyvol.Volume(vol.data.astype(np.uint16) * 257, name="bonsai-u16")
    tf16 = hyvol.TransferFunction(tf.rgba, (0.0, 65535.0))
    for filt in ("sw", "hw"):
        c, _, _ = hyvol.render(u16, tf16, cam, method="naive", backend="cuda", filter=filt)
        assert np.abs(c - a).max() <= (1e-4 if filt == "sw" else 2 / 255)


def test_state_persists_camera_moves_upload_only_the_leaf_order(vols):
    vol = vols["bonsai"]
    tf = hyvol.tf.default_for(vol)
    r = hyvol.Renderer(vol, tf, "hybrid-pc", backend="cuda", filter="hw")
    eng = r.backend.engine
    r.render(Camera.orbit(vol, width=64, height=64))
    before = eng.bytes_uploaded
    r.render(Camera.orbit(vol, width=64, height=64, azimuth_deg=170))
    moved = eng.bytes_uploaded - before
    assert moved <= r.index.leaves.nbytes * 2   # float32 boxes of the new order, nothing else
    rgba = tf.rgba.astype(np.float64)
    rgba[:, 0] *= 0.5
    before = eng.bytes_uploaded
    r.set_tf(hyvol.TransferFunction(rgba, tf.range))
    assert eng.bytes_uploaded - before == 2 * tf.rgba.nbytes   # table + texture, not the volume


def _huge_volume(tmp_path):
    # 256 GiB, more than any card: a sparse file mapped read-only, so the host holds none of it.
    path = tmp_path / "huge.raw"
    shape = (4096, 8192, 8192)
    try:
        with open(path, "wb") as f:
            f.truncate(int(np.prod(shape, dtype=np.int64)))
        data = np.memmap(path, dtype=np.uint8, mode="r", shape=shape)
    except (OSError, ValueError) as e:
        pytest.skip(f"no sparse file here: {e}")
    return hyvol.Volume(data, name="huge")


def _huge_tf():
    # A stated value range: the default TF would read all 256 GiB for the volume's range.
    return hyvol.tf.preset("sparse-simulation", value_range=(0.0, 255.0))


def test_a_volume_past_the_cards_free_memory_is_refused_before_allocating(vols, tmp_path):
    from hyvol import _cuda
    from hyvol.errors import BudgetError
    free, total = _cuda.device_memory()
    assert 0 < free <= total
    huge = _huge_volume(tmp_path)
    with pytest.raises(DeviceError) as e:
        hyvol.Renderer(huge, _huge_tf(), "naive", backend="cuda")
    assert "GiB free" in str(e.value) and "\n" not in str(e.value)
    # A stated budget is checked the same way, and a renderer keeps its volume when it refuses.
    vol = vols["nbody"]
    r = hyvol.Renderer(vol, hyvol.tf.default_for(vol), "naive", backend="cuda")
    before, _, _ = r.render(Camera.orbit(vol, width=16, height=16))
    with limits.overridden(max_device_bytes=r.backend.engine.device_bytes):
        with pytest.raises(BudgetError, match="budget of"):
            r.render(Camera.orbit(vol, width=64, height=64))
    after, _, _ = r.render(Camera.orbit(vol, width=16, height=16))
    assert np.array_equal(before, after)


def test_out_of_gpu_memory_is_one_line(vols, tmp_path):
    from hyvol import _cuda
    huge = _huge_volume(tmp_path)
    tf = _huge_tf()
    # Past the budget's check (a budget of a petabyte), the engine's own cudaMalloc fails.
    with limits.overridden(max_device_bytes=1 << 50):
        with pytest.raises(DeviceError) as e:
            hyvol.Renderer(huge, tf, "naive", backend="cuda")
    assert "out of GPU memory" in str(e.value) and "\n" not in str(e.value)
    # the device still works afterwards
    img, _, _ = hyvol.render(vols["nbody"], hyvol.tf.default_for(vols["nbody"]),
                             Camera.orbit(vols["nbody"], width=16, height=16), method="naive", backend="cuda")
    assert img.shape == (16, 16, 4)
    assert _cuda.device_status()[0]


@pytest.mark.parametrize("filt", ["sw", "hw"])
def test_every_method_equals_naive_from_far_away_on_cuda(vols, filt):
    from test_render_exact import far_cameras, spike_tf
    vol = vols["nbody"]
    tf = spike_tf(vol)
    for dist, cam in far_cameras(vol, 64, 90):
        naive, _, nc = hyvol.render(vol, tf, cam, method="naive", backend="cuda", filter=filt, ert=1.0, counters=True)
        assert naive[..., 3].max() > 0.01
        for method in SKIPPING:
            img, _, cnt = hyvol.render(vol, tf, cam, method=method, backend="cuda", filter=filt, ert=1.0,
                                       counters=True)
            assert np.abs(img - naive).max() <= 1e-5, (dist, method)
            assert np.array_equal(cnt["nonempty"], nc["nonempty"]), (dist, method)


@pytest.mark.parametrize("filt", ["sw", "hw"])
def test_set_spacing_on_the_card_equals_a_volume_of_that_spacing(vols, filt):
    # The add-on's object scale: the same voxels and index, another placement.
    vol = vols["bonsai"]
    tf = hyvol.tf.default_for(vol)
    spacing = (1.5, 1.0, 0.75)
    scaled = hyvol.Volume(vol.data, spacing=spacing)
    cam = Camera.orbit(scaled, width=96, height=80, azimuth_deg=110)
    for method in ("naive", "grid", "kd-deep", "hybrid-pc"):
        r = hyvol.Renderer(vol, tf, method, backend="cuda", filter=filt)
        r.render(Camera.orbit(vol, width=16, height=16))
        r.set_spacing(spacing)
        got, _, _ = r.render(cam)
        want, _, _ = hyvol.Renderer(scaled, tf, method, backend="cuda", filter=filt).render(cam)
        assert want[..., 3].max() > 0.3
        assert np.abs(got - want).max() <= 1e-5, method


@pytest.mark.parametrize("method", ["hybrid-pc", "naive"])
def test_a_sequence_on_the_card_renders_each_frame_as_its_own_file(tmp_path, method):
    """One renderer for every frame (Renderer.set_source, buffers reused) gives each file's
    own picture, frames of other sizes included."""
    from hyvol import sequence
    base = hyvol.generate.nbody(64, seed=7).data
    frames = [np.roll(base, 5 * k, axis=2) for k in range(3)] + [base[:, :40, :50].copy()]
    paths = []
    for k, data in enumerate(frames, start=1):
        paths.append(str(tmp_path / f"f_{k:04d}.npy"))
        np.save(paths[-1], data)
    first = hyvol.load(paths[0])
    tf = hyvol.tf.preset("sparse-simulation", value_range=(0.0, 255.0))
    cam = Camera.orbit(first, width=96, height=80)
    got = [rgba for _, rgba, _, _ in sequence.render_frames(paths, cam, tf, method, backend="cuda")]
    for path, rgba in zip(paths, got):
        one, _, _ = hyvol.render(hyvol.load(path), tf, cam, method=method, backend="cuda")
        assert np.array_equal(rgba, one)
    assert not np.array_equal(got[0], got[1])


def _windows(cam, rows):
    """The camera cut into horizontal windows of `rows` rows (the last one shorter)."""
    d = cam.to_dict()
    out = []
    for y in range(0, cam.height, rows):
        d["crop"] = [0, y, cam.width, min(y + rows, cam.height)]
        out.append(Camera.from_dict(d))
    return out


@pytest.mark.parametrize("filt", ["sw", "hw"])
def test_a_frame_marched_in_bands_is_the_frame_marched_whole(vols, filt):
    # 1024 x 1041 is past the size the engine bands (its copy overlapping the next band), with a
    # last band shorter than the others; windows of 200 rows are each below it, so each marches
    # and copies as one piece. Counters come back band by band too.
    vol = vols["nbody"]
    r = hyvol.Renderer(vol, hyvol.tf.default_for(vol), "hybrid-pc", backend="cuda", filter=filt)
    cam = Camera.orbit(vol, width=1024, height=1041, azimuth_deg=35)
    whole, _, counts = r.render(cam, counters=True)
    parts = [r.render(c, counters=True) for c in _windows(cam, 200)]
    assert np.array_equal(whole, np.concatenate([p[0] for p in parts]))
    for k in ("samples", "steps", "nonempty"):
        assert np.array_equal(counts[k], np.concatenate([p[2][k] for p in parts])), k
    assert whole[..., 3].max() > 0


def test_each_frame_is_its_own_array(vols):
    # Frames come back in page-locked buffers the engine reuses once an array is freed: an
    # array still held keeps its pixels when the next frames are rendered.
    vol = vols["bonsai"]
    r = hyvol.Renderer(vol, hyvol.tf.default_for(vol), "hybrid-pc", backend="cuda")
    first, _, _ = r.render(Camera.orbit(vol, width=300, height=200, azimuth_deg=10))
    kept = first.copy()
    for az in (100, 190, 280):
        other, _, _ = r.render(Camera.orbit(vol, width=300, height=200, azimuth_deg=az))
        assert not np.shares_memory(first, other)
        del other
    assert np.array_equal(first, kept)
    assert first.flags.writeable and first.flags.c_contiguous


@pytest.mark.parametrize("filt", ["sw", "hw"])
def test_a_frame_marched_within_its_lit_pixels_is_the_frame_marched_whole(filt, monkeypatch):
    # The engine marches only the pixels whose rays can meet the volume box (the leaves' common
    # box for the leaf methods) and clears the rest: against the whole frame marched, the same
    # image, samples and oracle; leaf tests only go where a ray can meet a leaf. A ball filling
    # the box edge to edge, and one in a corner of it (its leaves far inside the box).
    from test_pixel_bounds import CAMS, _ball
    from hyvol.rendering import cuda_backend
    tf = hyvol.tf.preset("sparse-simulation", value_range=(0.0, 255.0))
    for centre, radius in (((0.5, 0.5, 0.5), 0.8), ((0.8, 0.2, 0.75), 0.25)):
        vol = _ball(centre, radius)
        for name in ("far", "crop", "shifted", "ortho-1", "grazing", "behind", "inside", "orbit-35.0-25.0"):
            cam = CAMS[name]
            for method in ("naive", "kd-deep", "hybrid-pc", "kd-shallow"):
                r = hyvol.Renderer(vol, tf, method, backend="cuda", filter=filt)
                lit, _, cl = r.render(cam, counters=True)
                with monkeypatch.context() as m:
                    m.setattr(cuda_backend.CudaBackend, "_lit", lambda self, fp, method: (0, 0, *fp.shape[::-1]))
                    whole, _, cw = r.render(cam, counters=True)
                what = (centre, name, method)
                assert np.array_equal(lit, whole), what
                for k in ("samples", "nonempty"):
                    assert np.array_equal(cl[k], cw[k]), (k, *what)
                assert np.all(cl["steps"] <= cw["steps"]), what
                if method in ("naive", "kd-deep"):
                    assert np.array_equal(cl["steps"], cw["steps"]), what
                if name != "behind" and (name != "far" or radius > 0.5):   # the corner ball from afar is sub-pixel
                    assert whole[..., 3].max() > 0.01, what


@pytest.mark.parametrize("filt", ["sw", "hw"])
def test_frames_after_frames_of_other_pixels_are_their_own(vols, filt):
    # The frame buffer on the card is reused: a frame's pixels outside its lit ones must come
    # out clear whatever the frames before it lit, counted or not, at this size or another.
    vol = vols["nbody"]
    tf = hyvol.tf.default_for(vol)
    near = Camera.orbit(vol, width=160, height=120, distance=0.9)
    far = Camera.orbit(vol, width=160, height=120, distance=6.0, azimuth_deg=70)
    other = Camera.orbit(vol, width=90, height=200)
    for method in ("hybrid-pc", "naive", "kd-deep"):
        fresh = {k: hyvol.Renderer(vol, tf, method, backend="cuda", filter=filt).render(c, counters=True)
                 for k, c in (("near", near), ("far", far), ("other", other))}
        r = hyvol.Renderer(vol, tf, method, backend="cuda", filter=filt)
        for name, counted in (("near", False), ("far", False), ("near", True), ("far", True), ("other", False),
                              ("far", False), ("near", False), ("far", True), ("far", False)):
            cam = {"near": near, "far": far, "other": other}[name]
            img, _, c = r.render(cam, counters=counted)
            assert np.array_equal(img, fresh[name][0]), (method, name, counted)
            if counted:
                for k in ("samples", "steps", "nonempty"):
                    assert np.array_equal(c[k], fresh[name][2][k]), (method, name, k)
        assert fresh["far"][0][..., 3].max() > 0.01 and fresh["near"][0][..., 3].max() > 0.01
