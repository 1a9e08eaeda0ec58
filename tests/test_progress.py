"""Long work reports its progress and stops when asked (hyvol.progress), leaving nothing half made."""
import threading

import numpy as np
import pytest

import hyvol
from hyvol import _core, index, io, progress
from hyvol.errors import Cancelled


@pytest.fixture(scope="module")
def scene():
    vol = hyvol.generate.nbody(256, seed=3)
    return vol, hyvol.tf.default_for(vol)


@pytest.fixture
def fast_poll(monkeypatch):
    monkeypatch.setattr(progress, "POLL_S", 0.002)


def test_cancelled_is_a_one_line_hyvol_error():
    assert issubclass(Cancelled, hyvol.HyvolError)
    assert "\n" not in str(Cancelled("cancelled"))


@pytest.mark.parametrize("storage", ["dense", "sparse"])
def test_a_stopped_native_brick_pass_raises_and_does_no_work(scene, storage):
    vol, tf = scene
    src = vol.voxels if storage == "dense" else io.sparse(vol).voxels
    p = _core.Progress()
    p.stop()
    with pytest.raises(_core.Cancelled):
        _core.BrickSet(src, index.classifier(vol, tf), None, progress=p)
    # One unit per record: every brick of the dense box, the pool's bricks near stored voxels.
    records = _core.BrickSet(src, index.classifier(vol, tf)).records
    assert p.done == 0 and p.total == records
    assert records == 8 ** 3 if storage == "dense" else records < 8 ** 3
    with pytest.raises(_core.Cancelled):
        _core.cell_minmax(src, 16, progress=_stopped())


def _stopped():
    p = _core.Progress()
    p.stop()
    return p


def test_native_progress_counts_every_unit(scene):
    vol, tf = scene
    p = _core.Progress()
    a = _core.BrickSet(vol.voxels, index.classifier(vol, tf), None, progress=p)
    b = _core.BrickSet(vol.voxels, index.classifier(vol, tf))
    assert p.done == p.total == 8 ** 3
    assert a.total == b.total and a.table_bytes == b.table_bytes    # watching changes nothing


def test_a_stop_from_another_thread_ends_the_pass_early():
    vol = hyvol.generate.nbody(512, seed=1)
    cls = index.classifier(vol, hyvol.tf.default_for(vol))
    p = _core.Progress()
    stopper = threading.Thread(target=lambda: (_wait_for(lambda: p.done > 0), p.stop()))
    stopper.start()
    with pytest.raises(_core.Cancelled):
        _core.BrickSet(vol.voxels, cls, None, progress=p)
    stopper.join()
    assert 0 < p.done < p.total


def _wait_for(cond):
    while not cond():
        pass


@pytest.mark.parametrize("method", ["hybrid-pc", "hybrid-mm", "kd-deep", "grid"])
def test_a_watched_build_reports_rising_fractions_up_to_one_and_equals_an_unwatched_one(scene, method, fast_poll):
    vol, tf = scene
    seen, stages = [], []
    with progress.watch(progress=seen.append, stage=stages.append):
        idx = hyvol.build(vol, tf, method)
    ref = hyvol.build(vol, tf, method)
    assert seen and seen[-1] == 1.0 and seen == sorted(seen)
    assert stages
    assert np.array_equal(idx.nodes, ref.nodes) and idx.stats["leaves"] == ref.stats["leaves"]
    if ref.cell_occupied is not None:
        assert np.array_equal(np.asarray(idx.cell_occupied), np.asarray(ref.cell_occupied))


def test_a_cancelled_build_raises_at_its_first_check(scene):
    vol, tf = scene
    asked = []
    with pytest.raises(Cancelled):
        with progress.watch(cancelled=lambda: asked.append(1) or True):
            hyvol.build(vol, tf, "hybrid-pc")
    assert asked


def test_a_cancelled_tf_update_leaves_the_index_as_it_was(scene, fast_poll):
    vol, tf = scene
    idx = hyvol.build(vol, tf, "hybrid-pc")
    before = (idx.tf, idx.nodes.copy(), np.asarray(idx.cell_occupied).copy(), dict(idx.stats))
    narrow = hyvol.tf.TransferFunction(np.where(np.arange(256)[:, None] == 200, 1.0, 0.0) * np.ones((256, 4)),
                                       tf.range)
    with pytest.raises(Cancelled):
        with progress.watch(cancelled=lambda: True):
            idx.update_tf(narrow)
    assert idx.tf is before[0]
    assert np.array_equal(idx.nodes, before[1]) and np.array_equal(np.asarray(idx.cell_occupied), before[2])
    assert idx.stats == before[3]
    idx.update_tf(narrow)          # and it still updates afterwards, as a fresh build would
    assert np.array_equal(idx.nodes, hyvol.build(vol, narrow, "hybrid-pc").nodes)


def test_a_raw_read_reports_per_piece_and_stops_between_pieces(tmp_path, monkeypatch):
    data = (np.arange(64 ** 3) % 251).astype(np.uint8).reshape(64, 64, 64)
    path = tmp_path / "ramp_64x64x64_uint8.raw"
    data.tofile(path)
    monkeypatch.setattr(io, "READ_CHUNK", 1 << 16)
    seen = []
    with progress.watch(progress=seen.append):
        vol = hyvol.load(path)
    assert np.array_equal(vol.data, data)
    assert len(seen) >= 4 and seen[-1] == 1.0 and seen == sorted(seen)
    calls = []
    with pytest.raises(Cancelled):
        with progress.watch(cancelled=lambda: len(calls) > 2 or calls.append(1)):
            hyvol.load(path)
    assert path.read_bytes() == data.tobytes()        # the input is never touched


def test_spans_nest_and_outside_a_watch_nothing_listens():
    seen = []
    with progress.watch(progress=seen.append) as task:
        with task.span(0.5, 1.0):
            with task.span(0.0, 0.5):
                task.report(0.5)
    assert seen[0] == pytest.approx(0.625) and seen[-1] == 1.0
    assert not progress.current().watched
