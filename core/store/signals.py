"""The change events a Project emits after a commit (typed), and how events of one transaction merge."""
from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from ..events import Signal


class Topic(Enum):
    """What part of a project changed; the value names the `ProjectEvents` signal it goes to."""

    RECORDINGS = "recordings_changed"     # added, updated, removed or relinked
    MARKERS = "markers_changed"           # a recording's marker track (some frames, or all)
    CORRECTIONS = "corrections_changed"   # a recording's correction log grew
    ALIGNMENT = "alignment_changed"
    FEATURES = "features_changed"
    DATABASE = "database_changed"         # the viseme database was rebuilt
    MODELS = "models_changed"
    EVALUATIONS = "evaluations_changed"


PER_RECORDING = frozenset({Topic.MARKERS, Topic.CORRECTIONS, Topic.ALIGNMENT, Topic.FEATURES})


@dataclass(frozen=True)
class StoreEvent:
    """One committed change: its topic, the recording it concerns, and (markers) which frames."""

    topic: Topic
    rec_id: str | None = None
    frames: tuple[int, ...] | None = None   # MARKERS only: None = the whole track

    def args(self) -> tuple:
        """The payload the topic's per-topic signal is emitted with."""
        if self.topic is Topic.MARKERS:
            return (self.rec_id, None if self.frames is None else list(self.frames))
        return (self.rec_id,) if self.topic in PER_RECORDING else ()


class ProjectEvents:
    """What changed in a project, emitted after the change is committed (payload in comments).

    Emitted in the thread that committed, after the outermost transaction, once per topic and
    recording per transaction; nothing is emitted for a rolled-back transaction. `changed` gets
    every event as a `StoreEvent`; the per-topic signals get its `args()`.
    """

    def __init__(self) -> None:
        self.changed = Signal()              # (event: StoreEvent)  every change, typed
        self.recordings_changed = Signal()   # ()  added, updated, removed or relinked
        self.markers_changed = Signal()      # (rec_id: str, frames: list[int] | None)  None = all
        self.corrections_changed = Signal()  # (rec_id: str)  the correction log grew
        self.alignment_changed = Signal()    # (rec_id: str)
        self.features_changed = Signal()     # (rec_id: str)
        self.database_changed = Signal()     # ()  the viseme database was rebuilt
        self.models_changed = Signal()       # ()
        self.evaluations_changed = Signal()  # ()
        self._by_topic = {Topic.RECORDINGS: self.recordings_changed,
                          Topic.MARKERS: self.markers_changed,
                          Topic.CORRECTIONS: self.corrections_changed,
                          Topic.ALIGNMENT: self.alignment_changed,
                          Topic.FEATURES: self.features_changed,
                          Topic.DATABASE: self.database_changed,
                          Topic.MODELS: self.models_changed,
                          Topic.EVALUATIONS: self.evaluations_changed}

    def signal(self, topic: Topic) -> Signal:
        """The per-topic signal of `topic`."""
        return self._by_topic[topic]

    def emit(self, event: StoreEvent) -> None:
        """Announce one committed change: the typed `changed` first, then the topic's signal."""
        self.changed.emit(event)
        self._by_topic[event.topic].emit(*event.args())


def merge_events(pending: list[StoreEvent]) -> list[StoreEvent]:
    """One event per (topic, recording), frames of MARKERS united; first-seen order."""
    merged: dict[tuple[Topic, str | None], StoreEvent] = {}
    for ev in pending:
        key = (ev.topic, ev.rec_id)
        old = merged.get(key)
        if old is None:
            merged[key] = ev
        elif ev.topic is Topic.MARKERS and old.frames is not None:
            frames = None if ev.frames is None else tuple(sorted(set(old.frames) | set(ev.frames)))
            merged[key] = StoreEvent(Topic.MARKERS, ev.rec_id, frames)
    return [StoreEvent(e.topic, e.rec_id, tuple(sorted(set(e.frames))))
            if e.frames is not None else e for e in merged.values()]
