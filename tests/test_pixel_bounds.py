"""The pixel rectangle a frame marches (frame.pixel_bounds, frame.lit_pixels): it holds every
pixel whose ray meets the volume box (or a box inside it, the leaves'), for perspective and
orthographic cameras outside, inside and grazing the box, with crop windows and lens shift;
the CPU frame marched within it is the frame marched whole."""
import numpy as np
import pytest

import hyvol
from hyvol.camera import Camera
from hyvol.reference import clip_rays
from hyvol.rendering import frame, warp_backend


def _hits(cam, extent):
    """Which pixels' float64 rays meet the box [0, extent] (the reference marcher's clipping)."""
    t0, t1 = clip_rays(*cam.rays(), extent)
    return t0 < t1


VOL = hyvol.Volume(np.zeros((40, 30, 20), np.uint8), spacing=(1.0, 1.5, 0.5), name="box")
EXT = np.asarray(VOL.extent, np.float64)
C = EXT / 2


def _cameras():
    cams = {}
    for az in (0.0, 35.0, 90.0, 200.0):
        for el in (-60.0, 0.0, 25.0, 89.0):
            cams[f"orbit-{az}-{el}"] = Camera.orbit(VOL, azimuth_deg=az, elevation_deg=el, width=96, height=72)
    cams["far"] = Camera.orbit(VOL, distance=40.0, width=64, height=64)
    cams["close"] = Camera.orbit(VOL, distance=0.6, width=64, height=64)
    cams["inside"] = Camera.look_at(C, C + (1.0, 0.3, 0.2), (0, 0, 1), 64, 48, fovy_deg=70)
    cams["on-face"] = Camera.look_at((C[0], 0.0, C[2]), (C[0], -5.0, C[2]), (0, 0, 1), 48, 48)
    cams["behind"] = Camera.look_at(EXT * 2, EXT * 4, (0, 0, 1), 48, 48)
    cams["grazing"] = Camera.look_at((C[0], -EXT[1], EXT[2]), (C[0], C[1], EXT[2]), (0, 0, 1), 64, 65, fovy_deg=40)
    cams["shifted"] = Camera.look_at(C + (0, -3 * EXT[1], 0), C, (0, 0, 1), 80, 60, fovy_deg=30, shift=(0.2, -0.1))
    d = Camera.orbit(VOL, width=96, height=96).to_dict()
    d["crop"] = [30, 10, 90, 50]
    cams["crop"] = Camera.from_dict(d)
    for k, eye in enumerate(((1.5, -2.0, 0.7), (-1.0, 0.2, 0.0), (0.0, 0.0, 3.0))):
        cams[f"ortho-{k}"] = Camera.orthographic(C + np.array(eye) * EXT, C, (0, 1, 0) if k == 2 else (0, 0, 1),
                                                 72, 64, ortho_height=float(EXT.max()) * (0.6 + k * 0.5))
    return cams


CAMS = _cameras()


@pytest.mark.parametrize("name", list(CAMS))
def test_the_bounds_hold_every_pixel_whose_ray_meets_the_box(name):
    cam = CAMS[name]
    fp = frame.frame_params(cam, VOL, 1.0, 0.99)
    hits = _hits(cam, EXT)
    b = frame.pixel_bounds(fp)
    if b is None:
        assert not hits.any()
        return
    x0, y0, x1, y1 = b
    h, w = fp.shape
    assert 0 <= x0 < x1 <= w and 0 <= y0 < y1 <= h
    outside = hits.copy()
    outside[y0:y1, x0:x1] = False
    assert not outside.any(), f"{outside.sum()} hitting pixels outside {b}"


def _hits_box(cam, lo, hi):
    """Which pixels' float64 rays meet the box [lo, hi] ahead of the eye."""
    o, d = cam.rays()
    with np.errstate(divide="ignore", invalid="ignore"):
        ta, tb = (lo - o) / d, (hi - o) / d
    inside = (o >= lo) & (o <= hi)
    ta = np.where(d == 0, np.where(inside, -np.inf, np.inf), ta)
    tb = np.where(d == 0, np.inf, tb)   # outside a slab it is parallel to: both ends at +inf
    t0 = np.maximum(0.0, np.minimum(ta, tb).max(axis=-1))
    return t0 < np.maximum(ta, tb).min(axis=-1)


@pytest.mark.parametrize("name", list(CAMS))
def test_the_bounds_of_a_box_inside_the_volume_hold_every_pixel_whose_ray_meets_it(name):
    # The CUDA engine marches the pixels of the leaves' common box (a corner of the volume here).
    cam = CAMS[name]
    fp = frame.frame_params(cam, VOL, 1.0, 0.99)
    lo, hi = EXT * np.array([0.55, 0.05, 0.5]), EXT * np.array([0.95, 0.4, 0.9])
    hits = _hits_box(cam, lo, hi)
    b = frame.pixel_bounds(fp, (lo, hi))
    if b is None:
        assert not hits.any()
        return
    x0, y0, x1, y1 = b
    outside = hits.copy()
    outside[y0:y1, x0:x1] = False
    assert not outside.any(), f"{outside.sum()} hitting pixels outside {b}"
    whole = frame.pixel_bounds(fp)
    assert whole[0] <= x0 and whole[1] <= y0 and x1 <= whole[2] and y1 <= whole[3]


def test_the_bounds_cut_the_frame_where_the_box_is_small_and_keep_it_where_the_eye_is_inside():
    small = frame.pixel_bounds(frame.frame_params(CAMS["far"], VOL, 1.0, 0.99))
    x0, y0, x1, y1 = small
    assert (x1 - x0) * (y1 - y0) < 0.05 * 64 * 64
    assert frame.pixel_bounds(frame.frame_params(CAMS["inside"], VOL, 1.0, 0.99)) == (0, 0, 64, 48)
    assert frame.pixel_bounds(frame.frame_params(CAMS["behind"], VOL, 1.0, 0.99)) is None


def _ball(centre, radius):
    """A uint8 ball of values in VOL's box, centred at ``centre`` (fractions of the box)."""
    z, y, x = np.meshgrid(*[np.linspace(0, 1, n) for n in VOL.data.shape], indexing="ij")
    r = np.sqrt((x - centre[0]) ** 2 + (y - centre[1]) ** 2 + (z - centre[2]) ** 2)
    return hyvol.Volume(np.clip(255 * (1.0 - r / radius), 0, 255).astype(np.uint8), spacing=VOL.spacing, name="ball")


@pytest.mark.parametrize("name", ["far", "crop", "shifted", "ortho-1", "grazing", "behind", "inside"])
def test_a_cpu_frame_within_the_bounds_is_the_frame_marched_whole(name, monkeypatch):
    # A ball filling VOL's box edge to edge, so that rays near the box's outline composite
    # something, and one in a corner of it, whose leaves lie far inside the box: the leaf
    # methods march only the pixels of the leaves' common box, the others the volume box's.
    tf = hyvol.tf.preset("sparse-simulation", value_range=(0.0, 255.0))
    cam = CAMS[name]
    for centre, radius in (((0.5, 0.5, 0.5), 0.8), ((0.8, 0.2, 0.75), 0.25)):
        vol = _ball(centre, radius)
        for method in ("hybrid-pc", "kd-deep"):
            r = hyvol.Renderer(vol, tf, method, backend="cpu")
            culled, _, cc = r.render(cam, counters=True)
            with monkeypatch.context() as m:
                m.setattr(warp_backend.WarpBackend, "_lit", lambda self, fp, method: (0, 0, *fp.shape[::-1]))
                whole, _, cw = r.render(cam, counters=True)
            what = (centre, method)
            assert np.array_equal(culled, whole), what
            for k in ("samples", "nonempty"):
                assert np.array_equal(cc[k], cw[k]), (k, *what)
            # leaf tests only go where a ray can meet a leaf
            assert np.all(cc["steps"] <= cw["steps"]), what
            if method == "kd-deep":
                assert np.array_equal(cc["steps"], cw["steps"]), what
            if name != "behind" and (name != "far" or radius > 0.5):   # the corner ball from afar is sub-pixel
                assert whole[..., 3].max() > 0.01, what
