"""What the EMA readers (MOCHA, Haskins, XRMB) share: the result type and the recording."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..model import Alignment, FeatureTrack, Recording, Utterance
from .csvio import frame_rate


@dataclass
class EmaRead:
    """An EMA utterance and the problems (warnings) met reading it; unpacks as (utterance, problems)."""

    utterance: Utterance
    problems: list[str] = field(default_factory=list)

    def __iter__(self):
        return iter((self.utterance, self.problems))


def ema_utterance(utt_id: str, track: FeatureTrack, alignment: Alignment, source: str,
                  data_path: Path, transcript: str = "", fps: float | None = None) -> Utterance:
    """An Utterance for EMA data; the `.wav` beside the data file (if any) is its audio."""
    wav = data_path.with_suffix(".wav")
    rate = fps or frame_rate(track.times, file=data_path)
    n = int(len(track.times))
    rec = Recording(id=utt_id, video=None, audio=wav.name if wav.exists() else None, fps=float(rate),
                    n_frames=n, duration=float(track.times[-1] + 1.0 / rate) if n else 0.0,
                    transcript=transcript, source=source)
    return Utterance(recording=rec, alignment=alignment, markers=None, features=track)


def nan_count(track: FeatureTrack) -> int:
    """Number of missing (NaN) samples in a track."""
    return int(np.isnan(track.values).sum())
