"""What every trained model records: algorithm, params, training ids, channels, channel statistics.

`channel_stats` summarises the training data per channel (min, max, mean, std, 1st and 99th
percentiles) so a shape-key map can be fitted from the model alone. `database_version` is
filled by `train_model` when the project API offers one (the single place: `training_record`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable, Sequence

import numpy as np

from ..errors import ModelError
from ..model import Utterance, VisemeDB
from .files import Fields

STAT_KEYS: tuple[str, ...] = ("min", "max", "mean", "std", "p01", "p99")


def channel_stats(values: np.ndarray, channels: Sequence[str]) -> dict[str, dict[str, float]]:
    """{channel: {min, max, mean, std, p01, p99}} of a (N, C) sample array (NaN rows skipped)."""
    out = {}
    v = np.asarray(values, dtype=np.float64).reshape(-1, len(channels))
    for c, ch in enumerate(channels):
        x = v[:, c]
        x = x[np.isfinite(x)]
        if not len(x):
            out[ch] = {k: None for k in STAT_KEYS}
            continue
        p01, p99 = np.percentile(x, [1.0, 99.0])
        out[ch] = {"min": float(x.min()), "max": float(x.max()), "mean": float(x.mean()),
                   "std": float(x.std()), "p01": float(p01), "p99": float(p99)}
    return out


def frame_values(utterances: Iterable[Utterance], channels: Sequence[str]) -> np.ndarray:
    """(N, C) the measured frames of the utterances inside their phones (for channel_stats)."""
    rows = []
    for u in utterances:
        if u.features is None or u.alignment is None or not u.alignment.phones:
            continue
        f = u.features
        if any(c not in f.channels for c in channels):
            continue
        idx = [f.channels.index(c) for c in channels]
        ph = u.alignment.phones
        keep = (f.times >= ph[0].start - 1e-9) & (f.times <= ph[-1].end + 1e-9)
        rows.append(f.values[keep][:, idx])
    return np.concatenate(rows) if rows else np.zeros((0, len(channels)))


def db_values(db: VisemeDB) -> np.ndarray:
    """(N·points, C) every trajectory point of a database (when no frames are at hand)."""
    if not len(db):
        return np.zeros((0, len(db.channels)))
    traj = np.stack([t.traj for t in db.items])          # (N, C, P)
    return traj.transpose(0, 2, 1).reshape(-1, len(db.channels))


def training_record(ids: Sequence[str], channels: Sequence[str], stats_source: str,
                    values: np.ndarray, database_version=None, **extra) -> dict:
    """The `training` record of a model file (database_version only when known)."""
    rec = {"utterances": sorted(set(ids)), "channel_stats": channel_stats(values, channels),
           "stats_from": stats_source, **extra}
    if database_version is not None:
        rec["database_version"] = database_version
    return rec


def check_training(t: Fields) -> dict:
    """Validate a stored training record (utterance ids, stats); returns it."""
    ids = t.get("utterances", list)
    if not all(isinstance(x, str) for x in ids):
        t.fail("utterances", "expected a list of utterance ids")
    stats = t.get("channel_stats", dict, default={}, required=False)
    for ch, s in stats.items():
        if not isinstance(s, dict) or set(s) != set(STAT_KEYS) or not all(
                v is None or (isinstance(v, (int, float)) and not isinstance(v, bool))
                for v in s.values()):
            t.fail(f"channel_stats.{ch}", "expected min, max, mean, std, p01, p99")
    return dict(t.data)


@dataclass
class ModelBase:
    """Fields shared by the array-file families."""

    algorithm: str
    params: object
    channels: tuple[str, ...]
    training: dict = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    def header(self) -> dict:
        """The header common to every array model."""
        return {"algorithm": self.algorithm, "params": self.params.as_dict(),
                "channels": list(self.channels), "training": self.training,
                "warnings": list(self.warnings)}

    @staticmethod
    def read_common(h: Fields, params_cls, algorithm: str) -> dict:
        """Checked common header fields as keyword arguments."""
        from ..errors import BadInput
        if h.get("algorithm", str) != algorithm:
            h.fail("algorithm", f"expected {algorithm!r}")
        p = h.get("params", dict)
        try:
            params = params_cls(**p).validate()
        except TypeError as exc:
            raise ModelError(f"params do not fit {algorithm}: {exc}", file=h.file,
                             where="header.params") from exc
        except BadInput as exc:
            raise ModelError(exc.message, file=h.file, where=f"header.params.{exc.where}") \
                from exc
        chans = h.strings("channels")
        if not chans or len(set(chans)) != len(chans):
            h.fail("channels", "channel names are empty or repeat")
        training = check_training(h.sub("training"))
        warns = [str(w) for w in h.get("warnings", list, default=[], required=False)]
        return {"algorithm": algorithm, "params": params, "channels": chans,
                "training": training, "warnings": warns}


def inventory_key() -> list:
    """The phone inventory the features were made with (a model made with another is refused)."""
    from .context import table
    tab = table()
    return [len(tab.attributes), len(tab.phones), list(tab.attributes)]


def project_database_version(project_path) -> int | None:
    """The viseme database version of a project (core.staleness), or None when unknown.

    The single place a model's `database_version` comes from outside the Models workspace
    (which reads it with the database itself, `Project.load_viseme_db_versioned`).
    """
    from ..store import Project
    try:
        with Project.open(project_path, readonly=True) as project:
            return project.load_viseme_db_versioned()[1]
    except Exception:                        # an unreadable project was reported on loading
        return None
