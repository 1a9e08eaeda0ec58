"""Numbered volume files as animations (hyvol.sequence and `hyvol render --frames`)."""
import threading

import numpy as np
import pytest

import hyvol
from hyvol import sequence
from hyvol.errors import VolumeError
from hyvol.sequence import Sequence, blender_file_number, parse_frames

from conftest import one_line, run_cli


# ----- names ---------------------------------------------------------------------------------
@pytest.mark.parametrize("name, number, expect", [
    ("smoke_0012.vdb", 3, "smoke_0003.vdb"),
    ("smoke_####.vdb", 12, "smoke_0012.vdb"),
    ("smoke_0012.vdb", -3, "smoke_-0003.vdb"),
    ("smoke_0012.vdb", 12345, "smoke_12345.vdb"),
    ("take2_fluid_001.vdb", 7, "take2_fluid_007.vdb"),
    ("shot2-0005.vdb", 6, "shot2-0006.vdb"),
    ("cache_##.npy", 4, "cache_04.npy"),
    ("v1_##_a1.npy", 4, "v1_04_a1.npy"),
])
def test_frame_numbers_are_written_as_blender_writes_them(name, number, expect):
    assert Sequence.parse(name).path(number) == expect


def test_a_name_without_a_number_is_no_sequence():
    assert Sequence.parse("smoke.vdb") is None and Sequence.parse("/data/run7/smoke.vdb") is None


def test_the_files_found_are_the_ones_the_pattern_writes(tmp_path):
    for name in ("s_0001.vdb", "s_0002.vdb", "s_0010.vdb", "s_-0002.vdb", "s_12345.vdb",
                 "s_01.vdb", "s_0003.vdb.bak", "t_0004.vdb", "s_00a1.vdb"):
        (tmp_path / name).write_bytes(b"")
    seq = Sequence.parse(tmp_path / "s_####.vdb")
    assert seq.numbers() == [-2, 1, 2, 10, 12345]
    assert seq.check([1, 2]) == [str(tmp_path / "s_0001.vdb"), str(tmp_path / "s_0002.vdb")]
    with pytest.raises(VolumeError, match=r"s_0003.vdb not found and 1 more \(files -2 to 12345 exist\)"):
        seq.check([1, 3, 4])


# ----- Blender's frame to file mapping -----------------------------------------------------------
def test_each_mode_maps_frames_to_files_as_blender_does():
    # frame_start 3, frame_offset 10, duration 4: frames 3..6 show files 11..14
    files = {mode: [blender_file_number(f, 3, 10, 4, mode) for f in range(0, 13)] for mode in sequence.MODES}
    assert files["CLIP"] == [None, None, None, 11, 12, 13, 14, None, None, None, None, None, None]
    assert files["EXTEND"] == [11, 11, 11, 11, 12, 13, 14, 14, 14, 14, 14, 14, 14]
    assert files["REPEAT"] == [12, 13, 14, 11, 12, 13, 14, 11, 12, 13, 14, 11, 12]
    assert files["PING_PONG"] == [14, 13, 12, 11, 12, 13, 14, 13, 12, 11, 12, 13, 14]
    assert blender_file_number(5, 1, 0, 0, "EXTEND") is None            # no files: nothing shows
    assert [blender_file_number(f, 1, 0, 1, "PING_PONG") for f in (0, 1, 2)] == [1, 1, 1]
    with pytest.raises(VolumeError, match="unknown sequence mode 'LOOP'"):
        blender_file_number(1, 1, 0, 4, "LOOP")


@pytest.mark.parametrize("text, frames", [("1-5", [1, 2, 3, 4, 5]), ("1-9:4", [1, 5, 9]), ("7", [7]),
                                           ("1,5-6,9", [1, 5, 6, 9]), ("-2--1", [-2, -1])])
def test_frames_option(text, frames):
    assert parse_frames(text) == frames


@pytest.mark.parametrize("text", ["", "a-b", "5-1", "1-5:0", "1-5:x", "0-2000000"])
def test_bad_frames_are_one_line(text):
    with pytest.raises(VolumeError) as e:
        parse_frames(text)
    assert "\n" not in str(e.value)


# ----- read-ahead ----------------------------------------------------------------------------------
def test_the_next_frame_is_prepared_while_the_caller_uses_this_one():
    started = {i: threading.Event() for i in range(4)}

    def prepare(i):
        started[i].set()
        return i * 10

    seen = []
    for i, value in sequence.frames(range(4), prepare):
        seen.append(value)
        if i + 1 < 4:   # the caller is still on frame i: frame i + 1 is already under way
            assert started[i + 1].wait(5)
    assert seen == [0, 10, 20, 30]


def test_a_frame_that_fails_to_prepare_fails_in_its_turn():
    def prepare(i):
        if i == 2:
            raise VolumeError("frame 2 is damaged")
        return i

    got = []
    with pytest.raises(VolumeError, match="frame 2 is damaged"):
        for _, value in sequence.frames(range(4), prepare):
            got.append(value)
    assert got == [0, 1]


# ----- the CLI -------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def npy_frames(tmp_path_factory):
    d = tmp_path_factory.mktemp("frames")
    base = hyvol.generate.nbody(48, seed=3).data
    for k in range(1, 5):
        np.save(d / f"nb_{k:04d}.npy", np.roll(base, 4 * k, axis=2))
    hyvol.Camera.orbit(hyvol.load(d / "nb_0001.npy"), width=40, height=32).save(d / "cam.json")
    return d


@pytest.mark.parametrize("method", ["hybrid-pc", "naive", "auto"])
def test_each_frame_of_a_sequence_is_the_render_of_its_file(npy_frames, tmp_path, method):
    d = npy_frames
    rc, out, err = run_cli("render", d / "nb_####.npy", "--camera", d / "cam.json", "--method", method,
                           "--backend", "cpu", "--tf", "preset:sparse-simulation", "--out", tmp_path / "f_####.npy")
    assert rc == 0, err
    assert "rendered 4 frames" in out
    for k in range(1, 5):
        rc, _, err = run_cli("render", d / f"nb_{k:04d}.npy", "--camera", d / "cam.json", "--method", method,
                             "--backend", "cpu", "--tf", "preset:sparse-simulation", "--out", tmp_path / f"one_{k}.npy")
        assert rc == 0, err
        assert np.array_equal(np.load(tmp_path / f"f_{k:04d}.npy"), np.load(tmp_path / f"one_{k}.npy"))
    assert not np.array_equal(np.load(tmp_path / "f_0001.npy"), np.load(tmp_path / "f_0004.npy"))


def test_frames_picks_files_and_stats_are_per_frame(npy_frames, tmp_path):
    d = npy_frames
    rc, out, err = run_cli("render", d / "nb_0001.npy", "--frames", "2-4:2", "--camera", d / "cam.json",
                           "--backend", "cpu", "--out", tmp_path / "f_##.png", "--stats", tmp_path / "s_##.json")
    assert rc == 0, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f_02.png", "f_04.png", "s_02.json", "s_04.json"]
    import json
    st = json.loads((tmp_path / "s_04.json").read_text())
    assert st["frame"] == 4 and st["source"].endswith("nb_0004.npy") and st["load_ms"] >= 0


@pytest.mark.parametrize("args, message", [
    (["--frames", "1-6"], "nb_0005.npy not found and 1 more (files 1 to 4 exist)"),
    (["--frames", "1-2", "--out", "plain.png"], "names each frame's file with #### for its number"),
    (["--frames", "x"], "--frames looks like 1-100"),
])
def test_sequence_mistakes_are_one_line_and_write_nothing(npy_frames, tmp_path, args, message):
    d = npy_frames
    out = ["--out", str(tmp_path / "f_####.npy")] if "--out" not in args else ["--out", str(tmp_path / args[-1])]
    args = args[:-2] if "--out" in args else args
    rc, _, err = run_cli("render", d / "nb_0001.npy", *args, "--camera", d / "cam.json", "--backend", "cpu", *out)
    assert rc == 2 and message in one_line(err)
    assert list(tmp_path.iterdir()) == []


def test_a_pattern_that_matches_no_file_is_one_line(tmp_path, npy_frames):
    rc, _, err = run_cli("render", tmp_path / "none_####.npy", "--camera", npy_frames / "cam.json",
                         "--out", tmp_path / "f_####.npy")
    assert rc == 2 and "no file of the sequence" in one_line(err)


def test_a_damaged_frame_stops_the_sequence_after_the_frames_before_it(npy_frames, tmp_path):
    d = tmp_path / "in"
    d.mkdir()
    for k in range(1, 5):
        (d / f"nb_{k:04d}.npy").write_bytes((npy_frames / f"nb_{k:04d}.npy").read_bytes())
    (d / "nb_0003.npy").write_bytes(b"\x93NUMPY garbage")
    rc, _, err = run_cli("render", d / "nb_####.npy", "--camera", npy_frames / "cam.json", "--backend", "cpu",
                         "--out", tmp_path / "f_####.npy")
    assert rc == 2 and "nb_0003.npy is not a readable .npy array" in one_line(err)
    assert sorted(p.name for p in tmp_path.glob("f_*")) == ["f_0001.npy", "f_0002.npy"]


# ----- frames whose boxes move ---------------------------------------------------------------------
def test_a_vdb_frame_whose_box_moved_is_seen_from_the_same_place(tmp_path, ov):
    """Frame 2 holds frame 1's voxels 5 voxels further along x in index space, frame 3 the same
    voxels with the transform moved instead: both put the voxels at the same world place, so
    both render alike, and unlike frame 1."""
    data = hyvol.generate.nbody(32, seed=5).data.astype(np.float32)
    arr = np.ascontiguousarray(data.transpose(2, 1, 0))
    for k, ijk, shift in ((1, (0, 0, 0), 0.0), (2, (5, 0, 0), 0.0), (3, (0, 0, 0), 2.5)):
        g = ov.FloatGrid()
        g.name = "density"
        g.copyFromArray(arr, ijk=ijk)
        g.transform = ov.createLinearTransform(voxelSize=0.5)
        if shift:
            g.transform.postTranslate((shift, 0.0, 0.0))
        ov.write(str(tmp_path / f"m_{k:04d}.vdb"), grids=[g])
        del g
    first = hyvol.load(tmp_path / "m_0001.vdb")
    hyvol.Camera.orbit(first, width=40, height=32).save(tmp_path / "cam.json")
    rc, _, err = run_cli("render", tmp_path / "m_####.vdb", "--camera", tmp_path / "cam.json", "--backend", "cpu",
                         "--tf", "preset:sparse-simulation", "--out", tmp_path / "f_####.npy")
    assert rc == 0, err
    f1, f2, f3 = (np.load(tmp_path / f"f_{k:04d}.npy") for k in (1, 2, 3))
    assert np.abs(f2 - f3).max() < 1e-5
    assert np.abs(f1 - f2).max() > 0.05


def test_camera_between_keeps_the_world_view_through_a_rotation():
    data = np.zeros((4, 4, 4), np.float32)
    a = hyvol.Volume(data, origin=(1.0, 2.0, 3.0))
    turn = ((0.0, -1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    b = hyvol.Volume(data, origin=(-4.0, 0.5, 3.0), rotation=turn)
    cam = hyvol.Camera.look_at((10.0, 1.0, 2.0), (2.0, 2.0, 2.0), up=(0, 0, 1))
    moved = sequence.camera_between(cam, a, b)
    world = lambda vol, p: np.asarray(vol.origin) + (np.eye(3) if vol.rotation is None else np.asarray(vol.rotation)) @ p
    assert world(b, moved.eye) == pytest.approx(world(a, np.asarray(cam.eye)))
    assert world(b, moved.center) == pytest.approx(world(a, np.asarray(cam.center)))
    assert np.asarray(b.rotation) @ moved.up == pytest.approx(np.asarray(cam.up, dtype=float))
