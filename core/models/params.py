"""Hyperparameters of the non-thesis model families, checked before any data is read.

The thesis trees keep `core.trees.TreeParams`. Every family knows a minimum leaf occupancy, so
the occupancy sweep and `--min-occupancy` mean the same thing for all of them.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Literal

import numpy as np

from ..errors import BadInput

Normalise = Literal["none", "utterance-mean", "utterance-residual"]
NORMALISE: tuple[str, ...] = ("none", "utterance-mean", "utterance-residual")
"""Per-utterance normalisation inside training: none; each training utterance's channel means
removed from its targets (the mean over training utterances is added back when predicting);
or only the part of its offset its phones do not explain removed (the mean of its measured
minus its held-out predicted values, from the forests of the articulation gain, core.models.gain).
Only training statistics are used: a test utterance's own values never reach a prediction."""

Articulation = Literal["none", "calibrated", "matched"]
ARTICULATION: tuple[str, ...] = ("none", "calibrated", "matched")

MAX_ESTIMATORS = 2000
MAX_OCCUPANCY = 100_000


def _int(name: str, v, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not lo <= int(v) <= hi:
        raise BadInput(f"{name} must be an integer from {lo} to {hi}, got {v!r}", where=name)
    return int(v)


def _num(name: str, v, lo: float, hi: float, lo_open: bool = False) -> float:
    ok = not isinstance(v, bool) and isinstance(v, (int, float, np.number)) \
        and math.isfinite(float(v)) and (float(v) > lo if lo_open else float(v) >= lo) \
        and float(v) <= hi
    if not ok:
        interval = f"{'(' if lo_open else '['}{lo:g}, {hi:g}]"
        raise BadInput(f"{name} must be a number in {interval}, got {v!r}", where=name)
    return float(v)


@dataclass(frozen=True)
class BaselineParams:
    """DecisionTreeRegressor: smallest leaf, seed."""

    min_occupancy: int = 5
    seed: int = 0

    def validate(self) -> "BaselineParams":
        """Return self, or raise BadInput naming the setting that is out of range."""
        _int("min_occupancy", self.min_occupancy, 1, MAX_OCCUPANCY)
        _int("seed", self.seed, 0, 2 ** 32 - 1)
        return self

    def as_dict(self) -> dict:
        return {"min_occupancy": int(self.min_occupancy), "seed": int(self.seed)}


@dataclass(frozen=True)
class EnsembleParams:
    """A forest (ExtraTrees or RandomForest) on context features, with its normalisation."""

    n_estimators: int = 60
    min_occupancy: int = 3                   # min_samples_leaf
    max_features: float = 0.5                # fraction of the features tried per split
    seed: int = 0
    normalise: Normalise = "utterance-mean"
    forest: Literal["extra", "random"] = "extra"
    train_rate: float = 0.0                  # window: training instants per s (0 = the frames)
    articulation: Articulation = "matched"   # core.models.gain

    def validate(self) -> "EnsembleParams":
        """Return self, or raise BadInput naming the setting that is out of range."""
        _int("n_estimators", self.n_estimators, 1, MAX_ESTIMATORS)
        _int("min_occupancy", self.min_occupancy, 1, MAX_OCCUPANCY)
        _num("max_features", self.max_features, 0.0, 1.0, lo_open=True)
        _int("seed", self.seed, 0, 2 ** 32 - 1)
        if self.normalise not in NORMALISE:
            raise BadInput(f"normalise must be one of {', '.join(NORMALISE)}, got "
                           f"{self.normalise!r}", where="normalise")
        _num("train_rate", self.train_rate, 0.0, 1000.0)
        if self.articulation not in ARTICULATION:
            raise BadInput(f"articulation must be one of {', '.join(ARTICULATION)}, got "
                           f"{self.articulation!r}", where="articulation")
        if self.forest not in ("extra", "random"):
            raise BadInput(f"forest must be 'extra' or 'random', got {self.forest!r}",
                           where="forest")
        return self

    def as_dict(self) -> dict:
        d = asdict(self)
        d["max_features"] = float(d["max_features"])
        d["train_rate"] = float(d["train_rate"])
        return d


@dataclass(frozen=True)
class BlendParams:
    """The blend (core.models.blend): its components' smallest leaf and seed (the rest of
    their settings are their families' defaults; the weights are measured, not set)."""

    min_occupancy: int = 2
    seed: int = 0
    n_estimators: int = 0                    # trees of each component (0: their defaults)
    articulation: Articulation = "none"      # the mix's own gain (the components keep theirs)

    def validate(self) -> "BlendParams":
        """Return self, or raise BadInput naming the setting that is out of range."""
        _int("min_occupancy", self.min_occupancy, 1, MAX_OCCUPANCY)
        _int("seed", self.seed, 0, 2 ** 32 - 1)
        _int("n_estimators", self.n_estimators, 0, MAX_ESTIMATORS)
        if self.articulation not in ARTICULATION:
            raise BadInput(f"articulation must be one of {', '.join(ARTICULATION)}, got "
                           f"{self.articulation!r}", where="articulation")
        return self

    def as_dict(self) -> dict:
        return {"min_occupancy": int(self.min_occupancy), "seed": int(self.seed),
                "n_estimators": int(self.n_estimators), "articulation": str(self.articulation)}


@dataclass(frozen=True)
class NoParams:
    """A family without settings (the static viseme)."""

    seed: int = 0

    def validate(self) -> "NoParams":
        _int("seed", self.seed, 0, 2 ** 32 - 1)
        return self

    def as_dict(self) -> dict:
        return {"seed": int(self.seed)}
