"""The project store: round trips of every type, partial updates, transactions, events, threads."""
from __future__ import annotations

import shutil
import sqlite3
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from core.errors import BadInput, ProjectError
from core.model import (Alignment, FeatureTrack, Interval, MarkerTrack, PointStatus, Recording,
                        Tier, Triviseme, VisemeDB)
from core.store import Correction, Project

REPO = Path(__file__).resolve().parents[2]


def make_track(n_frames: int = 40, seed: int = 0) -> MarkerTrack:
    """A track with NaN gaps, every status, varied confidence and point/frame flags."""
    rng = np.random.default_rng(seed)
    t = MarkerTrack.empty(n_frames, 25.0)
    t.xy[:] = rng.uniform(0, 640, t.xy.shape)
    t.xy[5, 2] = np.nan
    t.xy[7, :, 1] = np.nan
    t.status[:] = rng.integers(0, 5, t.status.shape).astype(np.int8)
    t.conf[:] = rng.uniform(0, 1, t.conf.shape).astype(np.float32)
    t.flags[(3, 1)] = ["jump", "low contrast"]
    t.flags[(9, -1)] = ["blur"]
    return t


def assert_tracks_equal(a: MarkerTrack, b: MarkerTrack) -> None:
    assert a.markers == b.markers
    np.testing.assert_array_equal(a.times, b.times)
    np.testing.assert_array_equal(a.xy, b.xy)            # NaN == NaN here
    np.testing.assert_array_equal(a.status, b.status)
    np.testing.assert_array_equal(a.conf, b.conf)
    assert a.flags == b.flags
    assert (a.xy.dtype, a.status.dtype, a.conf.dtype) == (b.xy.dtype, b.status.dtype, b.conf.dtype)


@pytest.fixture
def project(tmp_path):
    p = Project.create(tmp_path / "p.vlab")
    yield p
    p.close()


def add(project: Project, rec_id: str = "u1", **kw) -> Recording:
    rec = Recording(rec_id, fps=25.0, n_frames=40, duration=1.6, **kw)
    project.add_recording(rec)
    return rec


def test_recording_round_trip_update_and_remove(project, tmp_path):
    rec = Recording("u1", video=str(tmp_path / "media" / "u1.avi"), audio="media/u1.wav",
                    fps=29.97, n_frames=75, duration=2.5, transcript="bin blue at f two now",
                    source="corpus", frame_size=(640, 480))
    project.add_recording(rec)
    add(project, "u0")
    got = project.recording("u1")
    assert got.video == "media/u1.avi" and got.audio == "media/u1.wav"   # stored relative
    assert (got.fps, got.n_frames, got.duration, got.frame_size) == (29.97, 75, 2.5, (640, 480))
    assert (got.transcript, got.source) == ("bin blue at f two now", "corpus")
    assert [r.id for r in project.recordings()] == ["u1", "u0"]         # import order
    assert project.recording("u0").video is None and project.recording("u0").frame_size is None
    with pytest.raises(BadInput, match="already has a recording 'u1'"):
        project.add_recording(rec)
    got.transcript, got.frame_size = "changed", None
    project.update_recording(got)
    assert project.recording("u1").transcript == "changed"
    assert project.recording("u1").frame_size is None
    project.save_markers("u1", make_track())
    project.save_features("u1", FeatureTrack(("a",), np.arange(3.0), np.ones((3, 1))))
    project.log_correction("u1", 1, 0, (1, 1), (2, 2))
    project.remove_recording("u1")
    assert [r.id for r in project.recordings()] == ["u0"]
    with pytest.raises(BadInput, match="no recording 'u1'"):
        project.recording("u1")
    add(project, "u1")   # same id again: nothing of the old one comes back
    assert project.load_markers("u1") is None and project.load_features("u1") is None
    assert project.corrections("u1") == []


def test_markers_round_trip_with_nan_status_conf_flags(project):
    add(project)
    track = make_track(40)
    project.save_markers("u1", track)
    assert_tracks_equal(project.load_markers("u1"), track)
    assert project.load_markers("u1").xy.flags.writeable
    other = MarkerTrack.empty(3, 50.0, markers=("a", "b"))
    project.save_markers("u1", other)           # replaces the whole track
    assert_tracks_equal(project.load_markers("u1"), other)
    project.save_markers("u1", None)
    assert project.load_markers("u1") is None
    bad = make_track(10)
    bad.status[0, 0] = 9
    with pytest.raises(BadInput, match="unknown point status 9"):
        project.save_markers("u1", bad)
    with pytest.raises(BadInput, match="no recording 'nope'"):
        project.save_markers("nope", track)


def test_update_points_touches_only_the_given_points(project):
    add(project)
    track = make_track(40)
    project.save_markers("u1", track)
    seen = []
    project.events.markers_changed.connect(lambda rec, frames: seen.append((rec, frames)))
    frames, markers = [4, 12, 4, 30], [0, 5, 0, 2]
    xy = [[1.0, 2.0], [3.0, 4.0], [5.0, 6.0], [np.nan, np.nan]]
    status = [PointStatus.CORRECTED, PointStatus.CORRECTED, PointStatus.FLAGGED, PointStatus.MISSING]
    conf = [1.0, 0.9, 0.25, 0.0]
    project.update_points("u1", frames, markers, xy, status, conf,
                          flags=[None, ["moved"], ["moved twice"], None])
    expected = track.copy()
    for f, m, p, s, c in zip(frames, markers, xy, status, conf):  # last of a repeated point wins
        expected.xy[f, m], expected.status[f, m], expected.conf[f, m] = p, s, c
    expected.flags[(12, 5)] = ["moved"]
    expected.flags[(4, 0)] = ["moved twice"]
    assert_tracks_equal(project.load_markers("u1"), expected)
    assert seen == [("u1", [4, 12, 30])]
    project.update_points("u1", [3], [1], [[7.0, 8.0]], [2], [1.0], flags={(3, 1): [], (9, -1): []})
    del expected.flags[(3, 1)], expected.flags[(9, -1)]
    expected.xy[3, 1], expected.status[3, 1], expected.conf[3, 1] = (7.0, 8.0), 2, 1.0
    assert_tracks_equal(project.load_markers("u1"), expected)
    for args, msg in [(([40], [0]), "outside the track"), (([0], [6]), "outside the track"),
                      (([0, 1], [0]), "one length")]:
        with pytest.raises(BadInput, match=msg):
            project.update_points("u1", *args, [[0.0, 0.0]], [0], [0.0])
    assert_tracks_equal(project.load_markers("u1"), expected)   # the failures changed nothing


def test_correction_log_keeps_order_names_and_nan(project):
    add(project)
    project.save_markers("u1", make_track(20))
    c1 = project.log_correction("u1", 5, "chin", (np.nan, np.nan), (10.0, 20.0), note="was lost")
    project.log_correction("u1", 2, 0, (1.5, 2.5), (3.5, 4.5))
    project.log_correction("u1", 5, "chin", (10.0, 20.0), (11.0, 21.0), note="nudge")
    log = project.corrections("u1")
    assert isinstance(log[0], Correction) and (log[0].id, log[0].time) == (c1.id, c1.time)
    assert [(c.frame, c.marker, c.new_xy, c.note) for c in log] == [
        (5, 1, (10.0, 20.0), "was lost"), (2, 0, (3.5, 4.5), ""), (5, 1, (11.0, 21.0), "nudge")]
    assert np.isnan(log[0].old_xy).all() and log[1].old_xy == (1.5, 2.5)
    assert [c.id for c in log] == sorted(c.id for c in log) and log[0].time <= log[2].time
    with pytest.raises(BadInput, match="no marker 'ear'"):
        project.log_correction("u1", 0, "ear", (0, 0), (1, 1))
    with pytest.raises(BadInput, match="frame 20 is outside"):
        project.log_correction("u1", 20, 0, (0, 0), (1, 1))


def test_alignment_round_trip_keeps_other_tiers(project):
    add(project)
    al = Alignment(phones=[Interval(0.0, 0.1, "sil"), Interval(0.1, 0.25, "b"),
                           Interval(0.25, 1 / 3, "I")],
                   words=[Interval(0.1, 1 / 3, "bin")], xmin=0.0, xmax=1 / 3, phone_tier="phone",
                   word_tier="word",
                   other_tiers=[Tier("notes", "point", [(0.2, "click")]),
                                Tier("syll", "interval", [(0.0, 1 / 3, "bIn")])])
    project.save_alignment("u1", al)
    assert project.load_alignment("u1") == al
    project.save_alignment("u1", None)
    assert project.load_alignment("u1") is None


def test_features_round_trip_with_nan(project):
    add(project)
    values = np.random.default_rng(1).normal(size=(50, 7))
    values[3, 2] = np.nan
    ft = FeatureTrack(("top_y", "bottom_y", "chin_y", "left_x", "right_x", "width", "roll"),
                      np.arange(50) / 25.0, values)
    project.save_features("u1", ft)
    got = project.load_features("u1")
    assert got.channels == ft.channels
    np.testing.assert_array_equal(got.times, ft.times)
    np.testing.assert_array_equal(got.values, ft.values)
    with pytest.raises(BadInput, match="expected \\(50, 6\\)"):
        project.save_features("u1", FeatureTrack(ft.channels[:6], ft.times, values))


def test_viseme_db_round_trip_and_report(project):
    rng = np.random.default_rng(2)
    items = [Triviseme(f"u{i % 3}", i, "sil", "b", "I", (0.0, 0.1, 0.2, 1 / 3),
                       rng.normal(size=(2, 10))) for i in range(25)]
    items[4].traj[1, 3] = np.nan
    db = VisemeDB(("top_y", "width"), items)
    assert project.load_viseme_db() is None and project.viseme_db_report() is None
    project.save_viseme_db(db, {"n": np.int64(25), "skipped": ["u9"], "ratio": np.float32(0.5)})
    got = project.load_viseme_db()
    assert got.channels == db.channels and len(got) == 25
    for a, b in zip(got.items, db.items):
        assert (a.utterance, a.index, a.triphone, a.times) == (b.utterance, b.index, b.triphone,
                                                               b.times)
        np.testing.assert_array_equal(a.traj, b.traj)
    assert project.viseme_db_report() == {"n": 25, "skipped": ["u9"], "ratio": 0.5}
    project.save_viseme_db(VisemeDB(("x",), []), {})
    assert len(project.load_viseme_db()) == 0 and project.load_viseme_db().channels == ("x",)


def test_models_and_evaluations(project):
    project.save_model("md", '{"kind": "md-cart"}', {"algorithm": "md-cart", "rmse": np.float64(0.1)})
    project.save_model("km", '{"kind": "km-cart"}', {})
    project.save_model("md", '{"kind": "md-cart", "v": 2}', {"algorithm": "md-cart"})
    assert project.load_model("md") == '{"kind": "md-cart", "v": 2}'
    assert sorted((m["name"], m["meta"].get("algorithm")) for m in project.models()) == [
        ("km", None), ("md", "md-cart")]
    with pytest.raises(BadInput, match="no model 'x'.*km, md"):
        project.load_model("x")
    with pytest.raises(BadInput, match="not JSON"):
        project.save_model("bad", "{nope", {})
    project.remove_model("km")
    assert [m["name"] for m in project.models()] == ["md"]
    project.save_evaluation("cv", {"rmse": [0.1, 0.2], "folds": 5})
    assert [(e["name"], e["result"]) for e in project.evaluations()] == [
        ("cv", {"rmse": [0.1, 0.2], "folds": 5})]


def test_transaction_rollback_leaves_nothing_and_emits_nothing(project):
    add(project, "keep")
    events = []
    project.events.recordings_changed.connect(lambda: events.append("rec"))
    project.events.models_changed.connect(lambda: events.append("models"))
    with pytest.raises(RuntimeError):
        with project.transaction():
            add(project, "u1")
            project.save_markers("u1", make_track())
            project.save_model("m", "{}", {})
            with project.transaction():   # nested: joins the outer one
                add(project, "u2")
            raise RuntimeError("boom")
    assert [r.id for r in project.recordings()] == ["keep"]
    assert project.models() == [] and project.load_markers("u1") is None and events == []
    with project.transaction():           # an inner failure that is caught undoes only the inner
        add(project, "u3")
        with pytest.raises(BadInput):
            with project.transaction():
                add(project, "u4")
                add(project, "u4")
    assert [r.id for r in project.recordings()] == ["keep", "u3"] and events == ["rec"]


def test_edits_are_committed_when_the_call_returns(project):
    peek = sqlite3.connect(project.path.as_uri() + "?mode=ro", uri=True)
    count = lambda: peek.execute("SELECT COUNT(*) FROM recordings").fetchone()[0]  # noqa: E731
    add(project, "u1")
    assert count() == 1
    with project.transaction():
        add(project, "u2")
        add(project, "u3")
        assert count() == 1                # another reader does not see half a group
    assert count() == 3
    peek.close()


def test_events_after_commit_merged_per_group(project):
    add(project)
    project.save_markers("u1", make_track(20))
    log = []
    ev = project.events
    ev.markers_changed.connect(lambda r, f: log.append(("markers", r, f)))
    ev.alignment_changed.connect(lambda r: log.append(("alignment", r)))
    ev.features_changed.connect(lambda r: log.append(("features", r)))
    ev.database_changed.connect(lambda: log.append(("db",)))
    ev.recordings_changed.connect(lambda: log.append(("rec", len(project.recordings()))))
    with project.transaction():
        project.update_points("u1", [3], [0], [[1.0, 1.0]], [2], [1.0])
        project.update_points("u1", [1, 3], [0, 1], [[1.0, 1.0]] * 2, [2, 2], [1.0, 1.0])
        project.save_alignment("u1", Alignment([Interval(0, 1, "sil")], xmax=1.0))
        add(project, "u2")
        assert log == []                   # nothing before the commit
    assert log == [("markers", "u1", [1, 3]), ("alignment", "u1"), ("rec", 2)]
    log.clear()
    project.save_features("u1", FeatureTrack(("a",), np.zeros(2), np.zeros((2, 1))))
    project.save_viseme_db(VisemeDB(("a",), []), {})
    project.save_markers("u1", make_track(10))
    assert log == [("features", "u1"), ("db",), ("markers", "u1", None)]
    log.clear()
    with project.transaction():            # a whole-track save within the group wins over frames
        project.update_points("u1", [2], [0], [[1.0, 1.0]], [2], [1.0])
        project.save_markers("u1", make_track(10))
        project.update_points("u1", [4], [0], [[1.0, 1.0]], [2], [1.0])
    assert log == [("markers", "u1", None)]


def test_core_store_imports_no_qt():
    code = ("import sys, core.store; "
            "sys.exit(any(m.split('.')[0] in ('PySide6', 'pyqtgraph') for m in sys.modules))")
    assert subprocess.run([sys.executable, "-c", code], cwd=str(REPO)).returncode == 0


def test_utterances_join_everything(project):
    add(project, "u1")
    add(project, "u2")
    project.save_markers("u1", make_track(10))
    project.save_alignment("u2", Alignment([Interval(0, 1, "sil")], xmax=1.0))
    utts = list(project.utterances())
    assert [u.recording.id for u in utts] == ["u1", "u2"]
    assert utts[0].markers.n_frames == 10 and utts[0].alignment is None
    assert utts[1].alignment.labels() == ["sil"] and utts[1].markers is None
    assert utts[1].features is None


def test_media_paths_survive_moving_the_project_folder(tmp_path):
    folder = tmp_path / "study"
    (folder / "media").mkdir(parents=True)
    for name in ("u1.avi", "u1.wav", "u2.avi"):
        (folder / "media" / name).write_bytes(b"x")
    with Project.create(folder / "study.vlab") as p:
        p.add_recording(Recording("u1", video=str(folder / "media" / "u1.avi"),
                                  audio=str(folder / "media" / "u1.wav")))
        p.add_recording(Recording("u2", video="media/u2.avi"))
        p.save_markers("u1", make_track(10))
    moved = tmp_path / "elsewhere" / "study-copy"
    moved.parent.mkdir()
    shutil.move(folder, moved)
    with Project.open(moved / "study.vlab") as p:
        assert p.root == moved
        assert p.media_path("u1", "video") == moved / "media" / "u1.avi"
        assert p.media_path("u2", "audio") is None
        assert p.missing_media() == []
        (moved / "media" / "u1.wav").unlink()
        (moved / "media" / "u2.avi").rename(moved / "u2-renamed.avi")
        assert p.missing_media() == [("u1", "audio", "media/u1.wav"), ("u2", "video", "media/u2.avi")]
        p.relink_media("u2", "video", moved / "u2-renamed.avi")
        outside = tmp_path / "elsewhere" / "u1.wav"
        outside.write_bytes(b"y")
        p.relink_media("u1", "audio", outside)
        assert p.recording("u1").audio == "../u1.wav"
        assert p.media_path("u1", "audio") == outside
        assert p.missing_media() == [] and p.recording("u2").video == "u2-renamed.avi"
        assert p.load_markers("u1").n_frames == 10          # relinking keeps the track
        with pytest.raises(BadInput, match="no such media file"):
            p.relink_media("u1", "video", moved / "nope.avi")
        with pytest.raises(BadInput, match="media kind"):
            p.media_path("u1", "subtitles")


def test_gui_reads_while_worker_writes(project):
    add(project)
    start = make_track(200)
    start.xy[:] = -1.0
    project.save_markers("u1", start)
    errors, reads = [], []
    done, halt = threading.Event(), threading.Event()

    def worker():                        # each save writes one constant into every coordinate
        try:
            for k in range(30):
                if halt.is_set():
                    return
                t = make_track(200)
                t.xy[:] = float(k)
                project.save_markers("u1", t)
                project.update_points("u1", [k], [0], [[k, k]], [2], [1.0])
        except Exception as exc:  # pragma: no cover - reported below
            errors.append(exc)
        finally:
            done.set()

    th = threading.Thread(target=worker)
    th.start()
    try:
        while not done.is_set():         # the "GUI": every read is one whole committed state
            t = project.load_markers("u1")
            vals = np.unique(t.xy[~np.isnan(t.xy)])
            assert len(vals) <= 2 and vals.max() - vals.min() <= 1, vals
            reads.append(vals.max())
    finally:
        halt.set()
        th.join()
    assert errors == [] and len(reads) > 0 and reads == sorted(reads)
    final = project.load_markers("u1")
    assert final.xy[29, 0].tolist() == [29.0, 29.0] and final.xy[28, 0].tolist() == [29.0, 29.0]


def test_close_while_an_event_slot_runs(project):
    add(project)
    project.save_markers("u1", make_track(50))
    gate, entered = threading.Event(), threading.Event()
    got = []
    project.events.models_changed.connect(lambda: (entered.set(), gate.wait(5)))

    def worker():                        # a slot running after the commit must not block close
        project.save_model("m", "{}", {})
        got.append("emitted")

    th = threading.Thread(target=worker)
    th.start()
    assert entered.wait(5)
    project.close()                      # does not wait for the slot (it runs outside the lock)
    gate.set()
    th.join()
    assert got == ["emitted"] and project.closed
    with pytest.raises(ProjectError, match="closed"):
        project.load_markers("u1")


def test_two_threads_writing_lose_nothing(project):
    add(project)
    project.save_markers("u1", make_track(100))
    barrier = threading.Barrier(2)

    def writer(marker):
        barrier.wait()
        for f in range(100):
            with project.transaction():
                project.update_points("u1", [f], [marker], [[marker, f]], [2], [1.0])
                project.log_correction("u1", f, marker, (0, 0), (marker, f))

    threads = [threading.Thread(target=writer, args=(m,)) for m in (0, 3)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    t = project.load_markers("u1")
    np.testing.assert_array_equal(t.xy[:, 0], np.stack([np.zeros(100), np.arange(100)], 1))
    np.testing.assert_array_equal(t.xy[:, 3], np.stack([np.full(100, 3), np.arange(100)], 1))
    assert len(project.corrections("u1")) == 200


def test_closed_project_refuses(tmp_path):
    p = Project.create(tmp_path / "c.vlab")
    p.close()
    with pytest.raises(ProjectError, match="closed"):
        p.recordings()
