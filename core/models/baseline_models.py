"""The two baselines as storable models: DecisionTreeRegressor (the peer) and the static viseme.

They wrap core.baselines (which the experiments also fit directly) and add the common header,
so `train --algorithm dtr|static`, `evaluate`, `plot-fit` and the export take them like any
other model.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..baselines import ContextEncoder, RegressionTreeBaseline, StaticViseme
from ..model import N_POINTS, FeatureTrack, Interval, Utterance, VisemeDB
from .base import ModelBase, db_values, frame_values, inventory_key, training_record
from .files import Fields
from .forest import Forest
from .params import BaselineParams, NoParams
from ..synthesis import DEFAULT_BETA


@dataclass
class DTRModel(ModelBase):
    """One scikit-learn DecisionTreeRegressor per channel on one-hot triphone context."""

    forests: tuple[Forest, ...] = ()
    _encoder: ContextEncoder | None = None

    @classmethod
    def from_baseline(cls, b: RegressionTreeBaseline, params: BaselineParams,
                      training: dict) -> "DTRModel":
        return cls("dtr", params, tuple(b.channels), training, [],
                   tuple(Forest.from_sklearn(t) for t in b.trees), b.encoder)

    @property
    def encoder(self) -> ContextEncoder:
        if self._encoder is None:
            self._encoder = ContextEncoder()
        return self._encoder

    @property
    def n_leaves(self) -> list[int]:
        return [int((f.left == -1).sum()) for f in self.forests]

    def predict(self, triphones: Sequence[tuple[str, str, str]]) -> np.ndarray:
        """(N, C, 10) predicted trajectories."""
        X = self.encoder.encode(list(triphones))
        if len(X) == 0:
            return np.zeros((0, len(self.channels), N_POINTS))
        return np.stack([f.predict(X) for f in self.forests], axis=1)

    def to_file(self) -> tuple[dict, dict[str, np.ndarray]]:
        h = self.header()
        h.update(kind="dtr", inventory=inventory_key(), n_features=self.forests[0].n_features)
        arrays = {}
        for c, f in enumerate(self.forests):
            arrays.update(f.arrays(f"c{c}."))
        return h, arrays

    @classmethod
    def from_file(cls, header: dict, arrays: dict, file: str | None) -> "DTRModel":
        h = Fields(header, file)
        common = cls.read_common(h, BaselineParams, "dtr")
        if h.get("inventory", list) != inventory_key():
            h.fail("inventory", "the model was made with another phone inventory")
        enc = ContextEncoder()
        if h.get("n_features", int) != 3 * enc.width:
            h.fail("n_features", f"expected {3 * enc.width} features")
        forests = tuple(Forest.from_arrays(arrays, f"c{c}.", 3 * enc.width, N_POINTS, file)
                        for c in range(len(common["channels"])))
        return cls(**common, forests=forests, _encoder=enc)


def train_dtr(db: VisemeDB, params: BaselineParams, utterances: Sequence[Utterance] = (),
              X: np.ndarray | None = None, database_version=None) -> DTRModel:
    """Fit the DecisionTreeRegressor baseline and wrap it."""
    params = params.validate()
    b = RegressionTreeBaseline.fit(db, params.min_occupancy, params.seed, X=X)
    vals = frame_values(utterances, db.channels) if utterances else np.zeros((0, 0))
    rec = training_record(db.utterance_ids(), db.channels, "frames" if len(vals) else "database",
                          vals if len(vals) else db_values(db), database_version,
                          n_trivisemes=len(db))
    return DTRModel.from_baseline(b, params, rec)


@dataclass
class StaticModel(ModelBase):
    """Each phone's mean value held flat over the phone (core.baselines.StaticViseme)."""

    static: StaticViseme | None = None

    def value(self, label: str) -> np.ndarray:
        return self.static.value(label)

    def predict(self, triphones) -> np.ndarray:
        return self.static.predict(triphones)

    def synthesise_track(self, phones: Sequence[Interval], rate: float = 25.0, beta: float = DEFAULT_BETA,
                         times: np.ndarray | None = None) -> FeatureTrack:
        return self.static.synthesise_track(phones, rate=rate, beta=beta, times=times)

    def to_file(self) -> tuple[dict, dict[str, np.ndarray]]:
        s = self.static
        h = self.header()
        phones = sorted(s.means)
        h.update(kind="static", phones=phones, counts=[int(s.counts[p]) for p in phones])
        means = np.stack([s.means[p] for p in phones]) if phones else \
            np.zeros((0, len(self.channels)))
        return h, {"means": means.astype(np.float64), "fallback": s.fallback.astype(np.float64)}

    @classmethod
    def from_file(cls, header: dict, arrays: dict, file: str | None) -> "StaticModel":
        h = Fields(header, file)
        common = cls.read_common(h, NoParams, "static")
        phones = h.strings("phones")
        counts = h.get("counts", list)
        C = len(common["channels"])
        means, fb = arrays.get("means"), arrays.get("fallback")
        if means is None or means.shape != (len(phones), C) or fb is None or fb.shape != (C,) \
                or not np.isfinite(means).all() or not np.isfinite(fb).all() \
                or len(counts) != len(phones):
            h.fail("means", "the phone means do not match the phones and channels")
        static = StaticViseme(common["channels"], {p: means[i] for i, p in enumerate(phones)},
                              {p: int(counts[i]) for i, p in enumerate(phones)}, fb)
        return cls(**common, static=static)


def train_static(utterances: Sequence[Utterance], params: NoParams,
                 channels: Sequence[str] | None = None, database_version=None) -> StaticModel:
    """Fit the static viseme and wrap it."""
    params = params.validate()
    s = StaticViseme.fit(list(utterances), channels)
    ids = [u.recording.id for u in utterances if u.alignment is not None and
           u.features is not None]
    rec = training_record(ids, s.channels, "frames", frame_values(utterances, s.channels),
                          database_version)
    return StaticModel("static", params, tuple(s.channels), rec, [], s)
