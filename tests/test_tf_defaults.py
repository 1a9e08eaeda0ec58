"""The default TF is chosen from the data (grid class, background, percentiles), never the
name, and shows structure: every volume renders some pixels, not a solid box and not nothing.

"Covered" pixels have alpha > 0.02, "opaque" ones > 0.95; both are fractions of the pixels
whose rays meet the volume's box. Images are 96^2 on the CPU backend.
"""
import numpy as np
import pytest

import hyvol
import hyvol.vdb
from hyvol import generate, tf as tfmod
from hyvol.camera import Camera
from hyvol.volume import Volume
from hyvol.reference import clip_rays

RES = 96
LS_RADIUS, LS_HALF, LS_SIDE = 20.0, 3.0, 48


def sphere_level_set(n=LS_SIDE, r=LS_RADIUS, half=LS_HALF):
    """A sphere's level set as vdb.py reads one: density clip(0.5 - phi / (2 half), 0, 1)."""
    c = (np.arange(n) + 0.5) - n / 2
    phi = np.sqrt(c[:, None, None] ** 2 + c[None, :, None] ** 2 + c[None, None, :] ** 2) - r
    dens = np.clip(0.5 - phi / (2 * half), 0, 1).astype(np.float32)
    return Volume(dens, name="sphere-ls", grid_class="level set")


def blob(n=32):
    c = (np.arange(n) + 0.5) / n - 0.5
    r2 = c[:, None, None] ** 2 + c[None, :, None] ** 2 + c[None, None, :] ** 2
    return np.exp(-r2 / 0.03).astype(np.float32)


def with_outlier(data):
    data = data.copy()
    data[1, 2, 3] = 1e30
    return data


def dipole(n=64):
    """A signed field: x-derivative of a Gaussian, negative on one side, positive on the other."""
    c = (np.arange(n) + 0.5) / n - 0.5
    x, y, z = c[None, None, :], c[None, :, None], c[:, None, None]
    return (-x * np.exp(-(x * x + y * y + z * z) / 0.02)).astype(np.float32)


SYNTHETIC = {
    "level-set": sphere_level_set,
    "ones-2x2x2-fog": lambda: Volume(np.ones((2, 2, 2), np.float32), grid_class="fog"),
    "ones-16-outlier": lambda: Volume(with_outlier(np.ones((16, 16, 16), np.float32))),
    "blob-outlier": lambda: Volume(with_outlier(blob())),
    "signed-dipole": lambda: Volume(dipole()),
    **{f"gen-{k}": (lambda k=k: generate.by_name(k, 64)) for k in generate.KINDS},
}
REAL = ("bonsai", "aneurism", "smoke", "level-set-vdb")
#: A block of one value is a box: the default must show it, and does, as a box.
BOXES = {"ones-16-outlier"}
#: nbody's halos sit just above generate.EDGE by design (0.1-0.2 % of the voxels non-empty
#: under the default, which the benchmarks rely on), so at 64^3 the default shows only a few
#: faint cores.
FAINT = {"gen-nbody"}


@pytest.fixture(scope="module")
def real(data_dir, tmp_path_factory):
    out = {"bonsai": hyvol.load(data_dir / "bonsai_256x256x256_uint8.raw"),
           "aneurism": hyvol.load(data_dir / "aneurism_256x256x256_uint8.raw")}
    try:
        ov = hyvol.vdb.openvdb_module()
    except hyvol.HyvolError:
        return out
    out["smoke"] = hyvol.load(data_dir / "smoke.vdb")
    g = ov.createLevelSetSphere(radius=LS_RADIUS, center=(0, 0, 0), voxelSize=1.0, halfWidth=LS_HALF)
    g.name = "sphere"
    p = tmp_path_factory.mktemp("ls") / "sphere.vdb"
    ov.write(str(p), grids=[g])
    del g
    out["level-set-vdb"] = hyvol.vdb.load(p)
    return out


def volume(name, real):
    if name in SYNTHETIC:
        return SYNTHETIC[name]()
    if name not in real:
        pytest.skip(f"{name} needs OpenVDB")
    return real[name]


def measure(vol, tf, cam):
    """(image, covered fraction, opaque fraction, alpha std) over the pixels the box covers."""
    img, _, _ = hyvol.render(vol, tf, cam, method="naive", backend="cpu")
    o, d = cam.rays(np.float64)
    t0, t1 = clip_rays(o, d, vol.extent)
    a = img[..., 3][t0 < t1]
    return img, float(np.mean(a > 0.02)), float(np.mean(a > 0.95)), float(a.std())


def axis_camera(vol):
    """Orthographic along -z, framing the box exactly (its projection is the whole image)."""
    ext = np.asarray(vol.extent)
    c = ext / 2
    return Camera.orthographic(c + [0, 0, 2 * ext[2]], c, (0, 1, 0), RES, RES, ortho_height=float(ext[1]))


@pytest.mark.parametrize("name", [*REAL, *SYNTHETIC])
def test_default_shows_structure_not_a_box_nor_nothing(name, real):
    vol = volume(name, real)
    tf = tfmod.default_for(vol)
    assert tf.name == tfmod.preset_for(vol) and tf.range == tfmod.value_range_for(vol)
    img, covered, opaque, std = measure(vol, tf, Camera.orbit(vol, width=RES, height=RES))
    some, varied = (0.001, 0.003) if name in FAINT else (0.02, 0.03)
    assert covered > some, f"{name}: the default shows (almost) nothing"
    assert std > varied, f"{name}: no visible variation"
    if name in BOXES:
        assert covered > 0.9
    else:
        assert opaque < 0.9, f"{name}: the default shows a box"


@pytest.mark.parametrize("name", ["level-set", "level-set-vdb"])
def test_level_set_shows_the_sphere_not_its_box(name, real):
    vol = volume(name, real)
    assert tfmod.preset_for(vol) == "surface" and tfmod.value_range_for(vol) == (0.0, 1.0)
    tf = tfmod.default_for(vol)
    assert tf.alpha_at(0.0) == 0 and tf.alpha_at(0.4) == 0 and tf.alpha_at(0.6) > 0.9
    _, covered, opaque, _ = measure(vol, tf, axis_camera(vol))
    disk = np.pi * LS_RADIUS ** 2 / (vol.extent[0] * vol.extent[1])
    assert opaque == pytest.approx(disk, rel=0.1) and covered == pytest.approx(disk, rel=0.15)


@pytest.mark.parametrize("name", [*REAL, "level-set", "signed-dipole", "blob-outlier", "ones-2x2x2-fog"])
def test_hybrid_pc_equals_naive_under_the_default(name, real):
    vol = volume(name, real)
    tf = tfmod.default_for(vol)
    cam = Camera.orbit(vol, width=RES // 2, height=RES // 2)
    naive, _, _ = hyvol.render(vol, tf, cam, method="naive", backend="cpu")
    img, _, _ = hyvol.render(vol, tf, cam, method="hybrid-pc", backend="cpu")
    assert naive[..., 3].max() > 0.05
    assert np.abs(img - naive).max() <= 1e-5


# ----- the rule, case by case --------------------------------------------------------------
def test_the_name_does_not_matter():
    data = generate.nbody(32).data
    a, b = Volume(data, name="aneurism", source="x/smoke.vdb"), Volume(data, name="bonsai-ct")
    assert tfmod.preset_for(a) == tfmod.preset_for(b) == "sparse-simulation"
    assert tfmod.value_range_for(a) == tfmod.value_range_for(b)


def test_generated_volumes_keep_the_uint8_scale_their_edge_is_tuned_on():
    for kind in generate.KINDS:
        vol = generate.by_name(kind, 32)
        assert (tfmod.preset_for(vol), tfmod.value_range_for(vol)) == ("sparse-simulation", (0.0, 255.0))
        tf = tfmod.default_for(vol)
        assert tf.alpha_at(generate.EDGE - 1) == 0 < tf.alpha_at(generate.EDGE)


def test_small_uint8_values_get_their_own_range():
    # A label volume 0..9: the type's scale would leave it clear.
    data = (np.arange(16 ** 3) % 10).astype(np.uint8).reshape(16, 16, 16)
    lo, hi = tfmod.value_range_for(Volume(data))
    assert lo == 0 and 8 <= hi <= 9


def test_constant_blocks_are_shown_against_zero():
    for v, want in ((1.0, (0.0, 1.0)), (7.5, (0.0, 7.5))):
        vol = Volume(np.full((2, 2, 2), v, np.float32), grid_class="fog")
        assert (tfmod.preset_for(vol), tfmod.value_range_for(vol)) == ("smoke", want)
        assert tfmod.default_for(vol).alpha_at(v) > 0.3
    neg = Volume(np.full((3, 3, 3), -2.0, np.float32))
    assert tfmod.preset_for(neg) == "diverging" and tfmod.value_range_for(neg) == (-2.0, 2.0)
    assert tfmod.default_for(neg).alpha_at(-2.0) > 0.5
    zero = Volume(np.zeros((4, 4, 4), np.float32))
    assert tfmod.value_range_for(zero) == (0.0, 1.0) and tfmod.default_for(zero).alpha_at(0.0) == 0


def test_one_outlier_does_not_squeeze_the_range():
    base = blob()
    lo, hi = tfmod.value_range_for(Volume(with_outlier(base)))
    assert hi < 2.0 * base.max()
    assert tfmod.value_range_for(Volume(with_outlier(np.ones((16, 16, 16), np.float32))))[1] == 1.0
    # What lies above the range clamps to the top entry: the outlier is as opaque as the top.
    tf = tfmod.default_for(Volume(with_outlier(base)))
    assert tf.alpha_at(1e30) == tf.alpha[-1] > 0


def test_signed_data_is_centred_on_its_background():
    vol = Volume(dipole())
    lo, hi = tfmod.value_range_for(vol)
    assert tfmod.preset_for(vol) == "diverging"
    assert abs(lo + hi) < 0.02 * (hi - lo)          # centred on 0, the histogram's peak
    tf = tfmod.default_for(vol)
    assert tf.alpha_at(0.0) == 0 and tf.alpha_at(lo) > 0.5 and tf.alpha_at(hi) > 0.5
    below, above = tf.lookup(lo)[:3], tf.lookup(hi)[:3]
    assert below[2] > below[0] and above[0] > above[2]       # blue below, orange above


def test_a_dense_field_with_an_offset_background_starts_at_its_peak():
    # A scan-like block: a noisy background at -1000 (no exact repeats), a brighter core.
    rng = np.random.default_rng(2)
    data = (-1000 + 5 * rng.standard_normal((32, 32, 32))).astype(np.float32)
    data[8:24, 8:24, 8:24] += 1000 + 300 * rng.random((16, 16, 16)).astype(np.float32)
    vol = Volume(data)
    lo, hi = tfmod.value_range_for(vol)
    assert tfmod.preset_for(vol) == "sparse-simulation"
    assert abs(lo + 1000) < 15 and 1200 < hi - lo < 1400
    tf = tfmod.default_for(vol)
    assert np.mean(tf.alpha_at(data[:8]) > 0) == 0          # the background is clear
    assert np.mean(tf.alpha_at(data[8:24, 8:24, 8:24]) > 0) > 0.99


def test_a_field_without_a_peak_rises_from_its_low_end():
    data = np.random.default_rng(3).random((32, 32, 32), dtype=np.float32)
    vol = Volume(data)
    lo, hi = tfmod.value_range_for(vol)
    assert tfmod.preset_for(vol) == "sparse-simulation"
    assert lo == pytest.approx(0.005, abs=0.003) and hi == pytest.approx(0.995, abs=0.003)


def test_fog_keeps_zero_as_its_background():
    data = blob() + 0.5                    # no exact zero anywhere: still a density
    lo, hi = tfmod.value_range_for(Volume(data, grid_class="fog"))
    assert lo == 0.0 and hi == pytest.approx(np.percentile(data, tfmod.TOP_PERCENTILE), rel=1e-6)


def test_a_subsample_that_misses_everything_falls_back_to_the_extremes():
    vol = Volume(np.zeros((128, 128, 128), np.float32))
    vol.data[1, 1, 1] = 50.0               # off the stride-2 subsample's lattice
    assert vol.sample(tfmod.SAMPLE_VOXELS).size <= tfmod.SAMPLE_VOXELS and not (vol.sample(tfmod.SAMPLE_VOXELS) == 50).any()
    assert tfmod.value_range_for(vol) == (0.0, 50.0)


def test_every_preset_is_clear_somewhere_and_compatible():
    for name in tfmod.preset_names():
        tf = tfmod.preset(name, value_range=(0.0, 1.0))
        assert np.count_nonzero(tf.alpha == 0) >= 8, name
        assert len(tfmod.PRESETS[name]) <= 32          # a Blender color ramp holds them
