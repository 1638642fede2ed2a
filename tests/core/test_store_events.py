"""Typed store events: one `StoreEvent` per topic and recording per transaction, merged."""
from __future__ import annotations

from core.model import Recording
from core.store import Project, StoreEvent, Topic
from core.store.signals import merge_events
from tests.core.test_store import make_track


def test_a_transaction_emits_typed_events_once_per_topic_and_recording(tmp_path):
    with Project.create(tmp_path / "p.vlab") as p:
        p.add_recording(Recording("u1", fps=25.0, n_frames=40))
        p.save_markers("u1", make_track(40))
        seen: list[StoreEvent] = []
        per_topic: list[tuple] = []
        p.events.changed.connect(seen.append)
        p.events.markers_changed.connect(lambda *a: per_topic.append(a))
        track = p.load_markers("u1")
        with p.transaction():
            for f in (7, 3, 7):
                p.update_points("u1", [f], [0], [[1.0, 2.0]], [track.status[f, 0]], [0.5])
            p.log_correction("u1", 3, 0, (0.0, 0.0), (1.0, 2.0))
            p.save_model("m", '{"x": 1}', {})
        assert seen == [StoreEvent(Topic.MARKERS, "u1", (3, 7)),
                        StoreEvent(Topic.CORRECTIONS, "u1"), StoreEvent(Topic.MODELS)]
        assert per_topic == [("u1", [3, 7])]
        assert p.events.signal(Topic.MODELS) is p.events.models_changed


def test_merge_events_whole_track_wins_and_recordings_stay_apart():
    m = Topic.MARKERS
    merged = merge_events([StoreEvent(m, "a", (5,)), StoreEvent(m, "b", (1,)),
                           StoreEvent(m, "a", None), StoreEvent(m, "a", (9,)),
                           StoreEvent(Topic.RECORDINGS), StoreEvent(Topic.RECORDINGS)])
    assert merged == [StoreEvent(m, "a", None), StoreEvent(m, "b", (1,)),
                      StoreEvent(Topic.RECORDINGS)]
    assert StoreEvent(m, "a", (1, 2)).args() == ("a", [1, 2])
    assert StoreEvent(Topic.ALIGNMENT, "a").args() == ("a",) and StoreEvent(Topic.MODELS).args() == ()
