import json

import numpy as np
import pytest

from hyvol import tf as tfmod
from hyvol.errors import TransferFunctionError
from hyvol.tf import TransferFunction
from conftest import run_cli


def brute_max_alpha(t, lo, hi, k=20001):
    v = np.linspace(lo, hi, k)
    return t.alpha_at(v).max()


def test_lookup_centres_and_clamp():
    t = TransferFunction([[0, 0, 0, 0], [1, 1, 1, 1]], (0.0, 2.0))
    # centres at u = 0.25 and 0.75, i.e. v = 0.5 and 1.5
    assert t.alpha_at(0.5) == pytest.approx(0.0)
    assert t.alpha_at(1.5) == pytest.approx(1.0)
    assert t.alpha_at(1.0) == pytest.approx(0.5)
    assert t.alpha_at(-5.0) == 0.0 and t.alpha_at(9.0) == 1.0


def test_max_alpha_matches_brute_force_on_random_intervals():
    rng = np.random.default_rng(3)
    a = np.zeros(64)
    a[rng.integers(0, 64, 6)] = rng.random(6)
    a[17] = 0.9  # a one-entry spike
    t = TransferFunction(np.c_[np.ones((64, 3)), a], (0.0, 255.0))
    lo = rng.uniform(-20, 270, 300)
    hi = lo + rng.exponential(15, 300)
    got = t.max_alpha(lo, hi)
    want = np.array([brute_max_alpha(t, a_, b_) for a_, b_ in zip(lo, hi)])
    # the brute force samples the interval, so it can only undershoot
    assert np.all(got >= want - 1e-9)
    assert np.allclose(got, want, atol=2e-3)


def test_narrow_spike_between_voxel_values_is_seen():
    n = 1024
    a = np.zeros(n)
    a[n // 2] = 1.0  # centre at v = 127.62..., strictly between 127 and 128
    t = TransferFunction(np.c_[np.ones((n, 3)), a], (0.0, 255.0))
    assert t.alpha_at(127.0) == 0 and t.alpha_at(128.0) == 0
    assert t.max_alpha(127.0, 128.0) > 0.5


def test_nonempty_uint8_lut_equals_direct_lookup():
    t = tfmod.preset("ct-soft-tissue", value_range=(0, 255))
    data = np.arange(256, dtype=np.uint8).reshape(4, 8, 8)
    assert np.array_equal(t.nonempty(data), t.alpha_at(data.astype(float)) > 0)


def test_json_round_trip(tmp_path):
    t = tfmod.preset("smoke", value_range=(0.0, 1.0))
    p = tmp_path / "tf.json"
    t.save(p)
    u = TransferFunction.load(p)
    assert np.array_equal(t.rgba, u.rgba) and t.range == u.range
    assert t.fingerprint() == u.fingerprint()


@pytest.mark.parametrize("obj, words", [
    ({"range": [0, 1], "rgba": [[0, 0, 0, 0]]}, "2 to 8192"),
    ({"range": [0, 1], "rgba": [[0, 0, 0, 0], [0, 0, 2, 1]]}, "[0, 1]"),
    ({"range": [1, 1], "rgba": [[0, 0, 0, 0], [1, 1, 1, 1]]}, "vmin < vmax"),
    # Found by the fuzzer: a range that is one point in float32 gave naive and skipping
    # methods different pictures.
    ({"range": [0, 4.35e-175], "rgba": [[0, 0, 0, 0], [0, 0, 0, 1]]}, "too narrow for float32"),
    ({"range": [1, 1 + 1e-9], "rgba": [[0, 0, 0, 0], [0, 0, 0, 1]]}, "too narrow for float32"),
    ({"range": [0, 1e39], "rgba": [[0, 0, 0, 0], [0, 0, 0, 1]]}, "beyond float32's range"),
    ({"range": [0, 1]}, "lacks 'rgba'"),
    ({"range": [0, 1], "rgba": [[0, 0, 0], [1, 1, 1]]}, "[r, g, b, a]"),
    ({"range": [0, "x"], "rgba": [[0, 0, 0, 0], [1, 1, 1, 1]]}, "numbers"),
])
def test_bad_tf_is_rejected_with_a_named_problem(obj, words):
    with pytest.raises(TransferFunctionError, match=None) as e:
        TransferFunction.from_dict(obj)
    assert words in str(e.value) and "\n" not in str(e.value)


def test_too_many_entries():
    with pytest.raises(TransferFunctionError):
        TransferFunction(np.zeros((8193, 4)), (0, 1))
    TransferFunction(np.zeros((8192, 4)), (0, 1))


def test_malformed_json_file_gives_one_line_cli_error(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"range": [0, 1], "rgba": [[0,0,0,0],')
    before = bad.read_bytes()
    rc, out, err = run_cli("info", "gen:sphere-shell:32", "--tf", bad)
    assert rc != 0 and "malformed" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert bad.read_bytes() == before


def test_presets_exist_and_default_follows_the_data_kind():
    # The kind comes from the data and its grid class, not the name (tests/test_tf_defaults.py).
    from hyvol.volume import Volume
    assert set(tfmod.preset_names()) >= {"ct-bone", "ct-soft-tissue", "angiography", "sparse-simulation", "smoke",
                                         "surface", "diverging"}
    v = Volume(np.zeros((4, 4, 4), np.float32), source="x/smoke.vdb", name="aneurism")
    assert tfmod.default_for(v).name == "sparse-simulation"
    v = Volume(np.zeros((4, 4, 4), np.float32), grid_class="fog")
    assert tfmod.default_for(v).name == "smoke"
    v = Volume(np.zeros((4, 4, 4), np.float32), grid_class="level set")
    assert tfmod.default_for(v).name == "surface"


def test_alpha_lookup_equals_the_full_rgba_lookup():
    rng = np.random.default_rng(5)
    t = TransferFunction(rng.random((37, 4)), (-3.0, 11.0))
    v = rng.uniform(-10, 20, 5000)
    assert np.allclose(t.alpha_at(v), t.lookup(v)[:, 3], atol=1e-12, rtol=0)
