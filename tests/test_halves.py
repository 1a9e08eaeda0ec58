"""Which float volumes the CUDA backend sends as halves (rendering/cuda_backend.as_halves): only
those whose every value a half holds exactly, so the card reads the same floats."""
import numpy as np
import pytest

from hyvol.rendering.cuda_backend import on_card, as_halves


def test_values_that_are_halves_convert_and_keep_their_sign():
    a = np.array([0.0, -0.0, 1.0, -2.5, 65504.0, 2.0 ** -24, 1.0 + 2.0 ** -10], np.float32).reshape(7, 1, 1)
    h = as_halves(a)
    assert h is not None and h.dtype == np.float16 and h.shape == a.shape
    assert np.array_equal(h.astype(np.float32), a) and np.signbit(h[1, 0, 0])


@pytest.mark.parametrize("value", [1.0 + 2.0 ** -11, 65520.0, 2.0 ** -26, 0.1, 1e30])
def test_one_value_no_half_holds_keeps_the_volume_float(value):
    a = np.zeros((9, 8, 7), np.float32)
    a[8, 7, 6] = value       # the last voxel: the check reads every block
    assert as_halves(a) is None


def test_a_mismatch_past_the_first_block_is_found():
    a = np.full((1 << 23) + 5, 0.5, np.float32)
    a[-1] = 0.1
    assert as_halves(a) is None
    a[-1] = 0.25
    assert np.array_equal(as_halves(a).astype(np.float32), a)


def test_every_half_converts_and_no_float_between_two_halves_does():
    # All 63,490 finite halves, read as floats: each converts to its own bits; the floats one
    # ulp either side of each (never a half: halves lie 2^13 float ulps apart or more) do not.
    bits = np.arange(1 << 16, dtype=np.uint16)
    halves = bits.view(np.float16)
    finite = np.isfinite(halves)
    floats = halves[finite].astype(np.float32)
    got = as_halves(floats)
    assert got is not None and np.array_equal(got.view(np.uint16), bits[finite])
    nonzero = floats[floats != 0]
    for step in (np.inf, -np.inf):
        near = np.nextafter(nonzero, np.float32(step))
        missed = [v for v in near[::97] if as_halves(np.array([v], np.float32)) is not None]
        assert not missed, missed[:3]


def test_the_bits_agree_with_a_round_trip_on_random_floats():
    rng = np.random.default_rng(3)
    raw = rng.integers(0, 1 << 32, 200_000, dtype=np.uint64).astype(np.uint32).view(np.float32)
    raw = raw[np.isfinite(raw)]
    # keep a share that are halves, or every array fails at once
    some = raw.copy()
    with np.errstate(over="ignore"):
        some[::2] = raw[::2].astype(np.float16).astype(np.float32)
    for i in range(0, len(some), 20_000):
        block = some[i:i + 20_000:2]
        with np.errstate(over="ignore"):
            want = block[np.isfinite(block.astype(np.float16))]
        got = as_halves(want)
        assert got is not None and np.array_equal(got.astype(np.float32), want)
        one = raw[i:i + 500]
        with np.errstate(over="ignore"):
            ref = np.array_equal(one.astype(np.float16).astype(np.float32), one)
        assert (as_halves(one) is not None) == ref


def test_only_float32_is_considered_and_float64_goes_up_as_float32():
    assert as_halves(np.zeros(4, np.uint8)) is None and as_halves(np.zeros(4, np.float64)) is None
    d = np.array([0.5, 0.1], np.float64)
    assert on_card(d, True).dtype == np.float32          # 0.1 is no half
    assert on_card(d[:1], True).dtype == np.float16      # 0.5 is
    assert on_card(d[:1], False).dtype == np.float32


def test_smoke_vdb_holds_halves_only(data_dir):
    import hyvol
    for name in ("smoke.vdb", "smoke.npy"):
        if (data_dir / name).is_file():
            try:
                vol = hyvol.load(data_dir / name)
            except hyvol.HyvolError:
                continue
            h = as_halves(vol.data)
            assert h is not None and np.array_equal(h.astype(np.float32), vol.data)
            return
    pytest.skip("smoke is not readable here")
