"""Every skipping method renders naive's image (DESIGN.md §5: within 1e-5) on the CPU backend,
and takes at least the oracle's samples; naive takes exactly the lattice's.

Scenes cover the shared real volumes and generated ones; ordinary, spike, dense and
all-transparent TFs; perspective and orthographic cameras outside, inside and grazing the
volume; steps 0.5 / 1 / 2; early ray termination on and off. Small images and crops keep
them fast on two cores.
"""
import numpy as np
import pytest

import hyvol
from hyvol.camera import Camera
from hyvol.reference import march as reference

SKIPPING = ("grid", "kd-shallow", "kd-deep", "hybrid-mm", "hybrid-pc")


def spike_tf(vol, n=256):
    """Alpha 0 except one entry, at a value the volume holds often: an iso-surface-like spike."""
    lo, hi = hyvol.tf.value_range_for(vol)
    v = np.asarray(vol.data[::2, ::2, ::2], dtype=np.float64)
    centre = np.percentile(v[v > lo + 0.05 * (hi - lo)], 75)
    rgba = np.zeros((n, 4))
    rgba[:, :3] = (0.9, 0.6, 0.3)
    rgba[min(n - 1, int((centre - lo) / (hi - lo) * n)), 3] = 0.8
    return hyvol.TransferFunction(rgba, (lo, hi), name="spike")


def dense_tf(vol):
    tf = hyvol.tf.default_for(vol)
    rgba = tf.rgba.astype(np.float64)
    rgba[:, 3] = np.maximum(rgba[:, 3], 0.01)
    return hyvol.TransferFunction(rgba, tf.range, name="dense")


def clear_tf(vol):
    tf = hyvol.tf.default_for(vol)
    rgba = tf.rgba.astype(np.float64)
    rgba[:, 3] = 0.0
    return hyvol.TransferFunction(rgba, tf.range, name="clear")


def _cam(vol, kind, res):
    ext = np.asarray(vol.extent, dtype=np.float64)
    c = ext / 2
    if kind == "persp":
        return Camera.orbit(vol, width=res, height=res)
    if kind == "ortho":
        return Camera.orthographic(c + np.array([-2.0, -1.5, 1.0]) * ext, c, (0, 0, 1), res, res,
                                   ortho_height=float(ext.max()) * 1.2)
    if kind == "inside":
        return Camera.look_at(c + 0.1 * ext, c + np.array([0.5, 0.3, -0.2]) * ext, (0, 0, 1), res, res, fovy_deg=70)
    if kind == "grazing":
        # The middle row of rays runs in the plane of the top face (d.z = 0, o.z = extent).
        top = ext[2]
        return Camera.look_at((c[0], -ext[1], top), (c[0], c[1], top), (0, 0, 1), res, res + 1, fovy_deg=40)
    if kind == "crop":
        d = Camera.orbit(vol, width=200, height=200, azimuth_deg=120, elevation_deg=-20).to_dict()
        d["crop"] = [80, 84, 80 + res, 84 + res]
        return Camera.from_dict(d)
    raise ValueError(kind)


# (dataset, tf, camera, step, ert, res)
SCENES = [
    ("bonsai", "default", "persp", 1.0, 0.99, 40),
    ("bonsai", "dense", "grazing", 1.0, 1.0, 24),
    ("bonsai", "spike", "crop", 0.5, 1.0, 24),
    ("aneurism", "default", "ortho", 0.5, 1.0, 40),
    ("aneurism", "spike", "inside", 2.0, 0.99, 32),
    ("aneurism", "clear", "persp", 1.0, 0.99, 16),
    ("smoke", "default", "persp", 2.0, 0.99, 32),
    ("nbody", "default", "inside", 1.0, 1.0, 32),
    ("nbody", "spike", "ortho", 1.0, 0.99, 32),
    ("clusters", "default", "grazing", 2.0, 1.0, 24),
]


@pytest.fixture(scope="module")
def volumes(data_dir):
    from hyvol import generate
    out = {
        "bonsai": hyvol.load(data_dir / "bonsai_256x256x256_uint8.raw"),
        "aneurism": hyvol.load(data_dir / "aneurism_256x256x256_uint8.raw"),
        "nbody": generate.nbody(96),
        "clusters": generate.clusters_grow(64, 0.2),
    }
    try:
        out["smoke"] = hyvol.load(data_dir / "smoke.vdb")
    except hyvol.HyvolError as e:   # no OpenVDB on this machine
        out["smoke_error"] = str(e)
    return out


def _tf(vol, kind):
    return {"default": hyvol.tf.default_for, "dense": dense_tf, "spike": spike_tf, "clear": clear_tf}[kind](vol)


@pytest.mark.parametrize("scene", SCENES, ids=["-".join(map(str, s[:5])) for s in SCENES])
def test_every_method_equals_naive_cpu(volumes, scene):
    name, tf_kind, cam_kind, step, ert, res = scene
    if name not in volumes:
        pytest.skip(volumes.get(f"{name}_error", f"no {name}"))
    vol = volumes[name]
    tf = _tf(vol, tf_kind)
    cam = _cam(vol, cam_kind, res)
    naive, _, nc = hyvol.render(vol, tf, cam, method="naive", backend="cpu", step=step, ert=ert, counters=True)
    ref, lattice, oracle = reference(vol, tf, cam, step=step, ert=ert)
    # naive: float32 arithmetic against the float64 integral (a spike TF's steep alpha turns
    # float32 rounding of the value into 1e-3 of alpha, so there only the counts are compared),
    # and (ERT off) every lattice sample
    if tf_kind != "spike":
        assert np.abs(naive - ref).max() <= 1e-4
    if ert == 1.0:
        assert np.array_equal(nc["samples"], lattice)
    if tf_kind == "clear":
        assert not naive.any()
    else:
        assert naive[..., 3].max() > 0.01, "the scene must show the volume"
    # The float64 lattice can end one sample apart from float32's at a ray's exit.
    slack = (nc["samples"] != lattice).astype(np.int64)
    counts = {}
    for method in SKIPPING:
        img, st, c = hyvol.render(vol, tf, cam, method=method, backend="cpu", step=step, ert=ert, counters=True)
        counts[method] = c
        assert img.shape == naive.shape and img.dtype == np.float32
        err = np.abs(img - naive).max()
        assert err <= 1e-5, f"{method}: max |{method} - naive| = {err:g}"
        assert np.all(c["samples"] >= oracle - slack), f"{method} skipped a non-empty sample"
        assert np.all(c["samples"] <= nc["samples"])
        # exact: the very same non-empty samples as naive (the oracle), none dropped
        assert np.array_equal(c["nonempty"], nc["nonempty"]), method
        assert st["samples"] == int(c["samples"].sum())
        assert st["method"] == method and st["backend"] == "cpu"
        if tf_kind == "clear":
            assert not c["samples"].any() and not img.any()
        if method == "hybrid-pc":
            # The same index marching whole 16^3 cells clipped to their boxes: exact too; and
            # either way with the walk over blocks of 4^3 cells first, or crossing the empty
            # cubes around empty cells cell by cell: the very same samples. Neither walk takes
            # more samples than the shallow leaves marched whole.
            walks = {}
            for sub in (True, False):
                for blocks, skip in ((False, True), (True, True), (False, False)):
                    r = hyvol.Renderer(vol, tf, method, backend="cpu")
                    r.sub_cells, r.cell_blocks, r.cell_skip = sub, blocks, skip
                    img2, _, c2 = r.render(cam, step=step, ert=ert, counters=True)
                    assert np.abs(img2 - naive).max() <= 1e-5 and np.array_equal(c2["nonempty"], nc["nonempty"])
                    walks[sub, blocks, skip] = (img2, c2)
            for sub in (True, False):
                a, ca = walks[sub, False, True]
                for other in ((True, True), (False, False)):
                    b, cb = walks[(sub, *other)]
                    assert np.array_equal(a, b) and np.array_equal(ca["samples"], cb["samples"]), (sub, other)
                assert ca["steps"].sum() <= walks[sub, False, False][1]["steps"].sum(), sub
            # The clipped whole cells lie in the shallow tree's leaves: never more samples than
            # marching the leaves whole.
            for sub in (True, False):
                assert np.all(walks[sub, False, True][1]["samples"] <= counts["kd-shallow"]["samples"]), sub


def far_cameras(vol, res, half_width):
    """``(distance, camera)``: 10^4 and 6*10^4 voxels from the centre, framing ``half_width``."""
    c = np.asarray(vol.extent) / 2
    d = np.array([0.71, -0.55, 0.43]) / np.linalg.norm([0.71, -0.55, 0.43])
    for dist in (1e4, 6e4):
        fov = float(np.degrees(2 * np.arctan(half_width / dist)))
        yield dist, Camera.look_at(c + d * dist, c, (0, 0, 1), res, res, fovy_deg=fov)


def test_every_method_equals_naive_from_far_away(volumes):
    # Tens of thousands of voxels from the eye, float32 face crossings are off by several
    # 1e-3 voxel: the widening must grow with t so that no leaf or cell face drops a sample.
    vol = volumes["nbody"]
    tf = spike_tf(vol)
    for dist, cam in far_cameras(vol, 48, 70):
        naive, _, nc = hyvol.render(vol, tf, cam, method="naive", backend="cpu", ert=1.0, counters=True)
        assert naive[..., 3].max() > 0.01
        for method in SKIPPING:
            img, _, cnt = hyvol.render(vol, tf, cam, method=method, backend="cpu", ert=1.0, counters=True)
            assert np.abs(img - naive).max() <= 1e-5, (dist, method)
            assert np.array_equal(cnt["nonempty"], nc["nonempty"]), (dist, method)
