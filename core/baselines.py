"""Baselines scored beside the trees (METHOD §6): a flat static viseme and a plain regression tree.

Both have the predictor interface of a tree Model (`.channels`, `.predict(triphones)` →
(N, C, 10)). The static viseme also has `synthesise_track(...)`: the triphone blend mixes the
neighbours' visemes into every phone, so it cannot hold a value flat over the phone; evaluation
(`core.evaluation.synthesise_any`) uses that path instead of the blend.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from .errors import BadInput
from .model import N_POINTS, FeatureTrack, Interval, Utterance, VisemeDB
from .synthesis import DEFAULT_BETA


# ---------------------------------------------------------------------------------------------
# static viseme

@dataclass
class StaticViseme:
    """Each phone's mean channel value over its training frames, held flat over the phone."""

    channels: tuple[str, ...]
    means: dict[str, np.ndarray]             # phone → (C,) mean value
    counts: dict[str, int]                   # phone → samples behind the mean
    fallback: np.ndarray                     # (C,) mean of all samples, for unseen phones

    @classmethod
    def fit(cls, utterances: Sequence[Utterance], channels: Sequence[str] | None = None
            ) -> "StaticViseme":
        """Pool, per phone label, the frames inside its intervals; a phone holding no frame
        contributes the track's value at its midpoint."""
        sums: dict[str, np.ndarray] = {}
        nums: dict[str, np.ndarray] = {}
        chans = tuple(channels) if channels is not None else None
        for u in utterances:
            if u.alignment is None or u.features is None:
                continue
            feat = u.features
            chans = chans or feat.channels
            missing = [c for c in chans if c not in feat.channels]
            if missing:
                raise BadInput(f"features lack channel(s) {missing}", file=u.recording.id)
            idx = [feat.channels.index(c) for c in chans]
            t, v = feat.times, feat.values[:, idx]
            phones = u.alignment.phones
            for k, p in enumerate(phones):
                last = k == len(phones) - 1
                inside = (t >= p.start) & ((t <= p.end) if last else (t < p.end))
                vals = v[inside]
                if len(vals) == 0:
                    vals = _midpoint(t, v, 0.5 * (p.start + p.end))[None, :]
                ok = np.isfinite(vals)
                s = sums.setdefault(p.label, np.zeros(len(chans)))
                n = nums.setdefault(p.label, np.zeros(len(chans)))
                s += np.where(ok, vals, 0.0).sum(axis=0)
                n += ok.sum(axis=0)
        if chans is None or not sums:
            raise BadInput("no utterance with phones and features to fit the static viseme on",
                           hint="check the training list")
        tot_s = np.sum(list(sums.values()), axis=0)
        tot_n = np.sum(list(nums.values()), axis=0)
        fallback = np.where(tot_n > 0, tot_s / np.maximum(tot_n, 1), 0.0)
        means = {}
        for ph in sorted(sums):
            n = nums[ph]
            means[ph] = np.where(n > 0, sums[ph] / np.maximum(n, 1), fallback)
        counts = {ph: int(nums[ph].max()) for ph in sorted(sums)}
        return cls(tuple(chans), means, counts, fallback)

    def value(self, label: str) -> np.ndarray:
        """(C,) the phone's static value (the overall mean for a phone never seen)."""
        return self.means.get(label, self.fallback)

    def predict(self, triphones: Sequence[tuple[str, str, str]]) -> np.ndarray:
        """(N, C, 10): the centre phone's value, flat."""
        out = np.empty((len(triphones), len(self.channels), N_POINTS))
        for i, (_, c, _) in enumerate(triphones):
            out[i] = self.value(c)[:, None]
        return out

    def synthesise_track(self, phones: Sequence[Interval], rate: float = 25.0, beta: float = DEFAULT_BETA,
                         times: np.ndarray | None = None) -> FeatureTrack:
        """Piecewise-constant track: each phone's value over the whole phone (beta is unused)."""
        phones = list(phones)
        if not phones:
            return FeatureTrack(self.channels, np.zeros(0), np.zeros((0, len(self.channels))))
        if times is None:
            start, end = phones[0].start, phones[-1].end
            n = int(np.floor((end - start) * rate + 1e-9)) + 1
            times = start + np.arange(n) / rate
        times = np.asarray(times, dtype=np.float64)
        starts = np.array([p.start for p in phones])
        k = np.clip(np.searchsorted(starts, times, side="right") - 1, 0, len(phones) - 1)
        table = np.stack([self.value(p.label) for p in phones])
        return FeatureTrack(self.channels, times, table[k])


def _midpoint(t: np.ndarray, v: np.ndarray, tm: float) -> np.ndarray:
    """(C,) value at tm, interpolated between the valid frames around it (NaN if none)."""
    out = np.full(v.shape[1], np.nan)
    if len(t) == 0 or tm < t[0] or tm > t[-1]:
        return out
    for c in range(v.shape[1]):
        ok = np.isfinite(v[:, c])
        if ok.sum() >= 1:
            j = np.searchsorted(t, tm)
            lo, hi = max(j - 1, 0), min(j, len(t) - 1)
            if ok[lo] and ok[hi]:
                out[c] = np.interp(tm, t[ok], v[ok, c])
    return out


# ---------------------------------------------------------------------------------------------
# scikit-learn regression tree on one-hot context

class ContextEncoder:
    """One-hot left/centre/right encoding: attribute vector plus phone identity per position."""

    def __init__(self, inventory=None) -> None:
        from .phonetics import ATTRIBUTES, Inventory
        self.inventory = inventory or Inventory.default()
        self.attributes = tuple(ATTRIBUTES)
        self.phones = tuple(self.inventory.phones)
        self._phone_index = {p: i for i, p in enumerate(self.phones)}
        self._cache: dict[str, np.ndarray] = {}

    @property
    def width(self) -> int:
        return len(self.attributes) + len(self.phones)

    def position(self, label: str) -> np.ndarray:
        """Attribute vector + identity one-hot of one phone (zeros for what is unknown)."""
        row = self._cache.get(label)
        if row is None:
            row = np.zeros(self.width, dtype=np.float32)
            known = label if self.inventory.is_known(label) else self.inventory.nearest(label)
            if known is not None:
                row[:len(self.attributes)] = np.asarray(self.inventory.vector(known), dtype=bool)
            j = self._phone_index.get(label)
            if j is not None:
                row[len(self.attributes) + j] = 1.0
            self._cache[label] = row
        return row

    def encode(self, triphones: Sequence[tuple[str, str, str]]) -> np.ndarray:
        """(N, 3·width) float32 design matrix."""
        if not len(triphones):
            return np.zeros((0, 3 * self.width), dtype=np.float32)
        return np.stack([np.concatenate([self.position(l), self.position(c), self.position(r)])
                         for l, c, r in triphones])


@dataclass
class RegressionTreeBaseline:
    """scikit-learn DecisionTreeRegressor per channel, 10 outputs, on one-hot context."""

    channels: tuple[str, ...]
    min_samples_leaf: int
    random_state: int
    trees: list = field(default_factory=list)
    encoder: ContextEncoder | None = None

    @classmethod
    def fit(cls, db: VisemeDB, min_samples_leaf: int = 5, random_state: int = 0,
            encoder: ContextEncoder | None = None, X: np.ndarray | None = None
            ) -> "RegressionTreeBaseline":
        """Fit one tree per channel; `X` may pass a precomputed design matrix for db's items."""
        from sklearn.tree import DecisionTreeRegressor
        if len(db) == 0:
            raise BadInput("the training set is empty", hint="check the training list")
        enc = encoder or ContextEncoder()
        X = enc.encode(db.triphones()) if X is None else X
        trees = []
        for c in range(len(db.channels)):
            y = np.stack([t.traj[c] for t in db.items])
            tree = DecisionTreeRegressor(min_samples_leaf=max(1, int(min_samples_leaf)),
                                         random_state=int(random_state))
            tree.fit(X, y)
            trees.append(tree)
        return cls(tuple(db.channels), int(min_samples_leaf), int(random_state), trees, enc)

    def predict(self, triphones: Sequence[tuple[str, str, str]]) -> np.ndarray:
        """(N, C, 10) predicted trajectories."""
        X = self.encoder.encode(list(triphones))
        if len(X) == 0:
            return np.zeros((0, len(self.channels), N_POINTS))
        return np.stack([t.predict(X).reshape(len(X), N_POINTS) for t in self.trees], axis=1)

    @property
    def n_leaves(self) -> list[int]:
        return [int(t.get_n_leaves()) for t in self.trees]
