"""A confidence in [0, 1] for every aligned phone: how likely its start is within 20 ms of the truth.

A logistic regression (`ConfidenceModel`, stored as JSON in resources/alignment/confidence.json)
of measurements of the phone's start boundary (`RAW_FEATURES`, one row per phone from
`boundary_features`):
- what the signal says there (refine.Evidence): the strength, locality and sharpness of the
  spectral change, the contrast across it, the change point's fit, how far the refinement moved
  the boundary, and whether four landmark detectors (voicing = low-band energy step, frication =
  high-band step, overall energy step, spectral-flux peak) agree with it;
- the acoustic fit (pocketsphinx's score per frame) of the phones either side, also relative to
  the utterance's mean;
- both durations, whether either is at the 30 ms minimum that the HMM topology forces, and their
  z-scores against the duration priors of the phones' classes (in the model file).

The model is fitted by `benchmarks/eval_alignment.py --fit-confidence --write-model PATH`; the
file names the data it was fitted on and the AUC measured on data not used for fitting.
The first phone (starting at the recording's start) takes the confidence of its end.

An utterance whose mean score per frame is far below what matching speech gives (a wrong or
partly wrong transcript) gets every confidence capped at MISMATCH_CAP and a warning.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..model import Interval, Tier
from ..resources import resource_path
from .refine import Evidence

TIER_NAME = "phone-confidence"
DOUBTFUL = 0.8
"""Phones below this confidence are "doubtful" (coloured and stepped through in the workspace):
with the shipped model about a fifth of the phones on vtl-speaker-a and a third on emuR, whose
starts are more than 20 ms off 37 % of the time against 6-8 % for the rest."""

MISMATCH_SCORE = -34.0
"""Mean pocketsphinx score per frame below which the transcript does not fit the audio (matching
speech measured -26 … -8 on vtl-speaker-a and emuR; wrong sentences -43 and below)."""
MISMATCH_CAP = 0.1

MODEL_PATH = resource_path("alignment", "confidence.json")

PHONE_CLASSES = ("sil", "vowel", "stop", "fricative", "nasal", "other")
"""Broad classes of the duration priors (affricates count as stops)."""

EVIDENCE_FIELDS = ("log_peak", "local", "contrast", "gain", "sharp", "moved", "energy_step",
                   "agree", "spread", "spread_low_high", "low_step", "high_step", "off_low",
                   "off_high", "off_flux", "off_median")
RAW_FEATURES = EVIDENCE_FIELDS + ("score_min", "score_rel", "score_diff", "short",
                                  "log_dur_left", "log_dur_right", "class_left", "class_right")
"""Columns of `boundary_features` (times in ms; class_* index PHONE_CLASSES)."""
DERIVED = ("z_left", "z_right", "z_min", "z_abs")
"""Duration z-scores computed from the raw row and the model's duration priors."""


def phone_class(label: str, inventory=None) -> int:
    """Index in PHONE_CLASSES of a phone label (unknown labels: "other")."""
    if label == "sil":
        return 0
    if inventory is None:
        from ..phonetics.inventory import _default_inventory
        inventory = _default_inventory()

    def has(a):
        try:
            return inventory.has(label, a)
        except Exception:
            return False
    if has("vowel"):
        return 1
    if has("stop") or has("affricate"):
        return 2
    if has("fricative"):
        return 3
    if has("nasal"):
        return 4
    return 5


def boundary_features(phones: list[Interval], evidence: list[Evidence],
                      score_pf: list[float], fit: float | None = None) -> np.ndarray:
    """(N, len(RAW_FEATURES)) measurements of the start boundary of every phone (row 0: zeros).
    `fit`: the utterance's mean score per frame (default: `fit_score`)."""
    from ..phonetics.inventory import _default_inventory

    inv = _default_inventory()
    fit = fit_score(phones, score_pf) if fit is None else fit
    rows = np.zeros((len(phones), len(RAW_FEATURES)))
    for j in range(1, len(phones)):
        e = evidence[j]
        dl = max(phones[j - 1].end - phones[j - 1].start, 1e-3)
        dr = max(phones[j].end - phones[j].start, 1e-3)
        lo = min(score_pf[j - 1], score_pf[j])
        ev = [np.log(e.peak + 1e-3), e.local, e.contrast, e.gain, e.sharp, e.moved * 1000.0,
              e.energy_step, e.agree, e.spread, e.spread_low_high, e.low_step, e.high_step,
              e.off_low, e.off_high, e.off_flux, e.off_median]
        rows[j] = ev + [lo, lo - fit, abs(score_pf[j - 1] - score_pf[j]),
                        float(min(dl, dr) <= 0.035), np.log(dl), np.log(dr),
                        phone_class(phones[j - 1].label, inv), phone_class(phones[j].label, inv)]
    return rows


@dataclass
class ConfidenceModel:
    """Logistic regression of P(boundary more than 20 ms off) on standardised features."""

    features: list[str]
    mean: np.ndarray
    scale: np.ndarray
    coef: np.ndarray
    intercept: float
    duration_priors: dict[str, tuple[float, float]]    # class name -> (mean, sd) of log duration
    meta: dict = field(default_factory=dict)           # what it was fitted on, held-out AUCs

    def design(self, raw: np.ndarray) -> np.ndarray:
        """The model's feature matrix from rows of `boundary_features`."""
        raw = np.atleast_2d(np.asarray(raw, dtype=float))
        col = {n: raw[:, i] for i, n in enumerate(RAW_FEATURES)}
        z = {}
        for side, ld, cl in (("left", "log_dur_left", "class_left"),
                             ("right", "log_dur_right", "class_right")):
            pri = np.array([self.duration_priors.get(PHONE_CLASSES[int(c)], (-2.5, 0.5))
                            for c in col[cl]]).reshape(-1, 2)
            z[f"z_{side}"] = (col[ld] - pri[:, 0]) / pri[:, 1]
        z["z_min"] = np.minimum(z["z_left"], z["z_right"])
        z["z_abs"] = np.maximum(np.abs(z["z_left"]), np.abs(z["z_right"]))
        col.update(z)
        return np.column_stack([col[n] for n in self.features]) if len(raw) else \
            np.zeros((0, len(self.features)))

    def error_probability(self, raw: np.ndarray) -> np.ndarray:
        """P(boundary more than 20 ms off) for each row of `boundary_features`."""
        x = (self.design(raw) - self.mean) / self.scale
        return 1.0 / (1.0 + np.exp(-(x @ self.coef + self.intercept)))

    def to_json(self) -> dict:
        return {"about": "per-phone confidence model of core.alignment.confidence; written by "
                         "benchmarks/eval_alignment.py --fit-confidence --write-model",
                "features": list(self.features), "mean": [round(float(v), 6) for v in self.mean],
                "scale": [round(float(v), 6) for v in self.scale],
                "coef": [round(float(v), 6) for v in self.coef],
                "intercept": round(float(self.intercept), 6),
                "duration_priors": {k: [round(float(a), 6), round(float(b), 6)]
                                    for k, (a, b) in self.duration_priors.items()},
                "meta": self.meta}

    @classmethod
    def from_json(cls, d: dict) -> "ConfidenceModel":
        feats = list(d["features"])
        unknown = [f for f in feats if f not in RAW_FEATURES + DERIVED]
        if unknown:
            raise ValueError(f"confidence model: unknown features {unknown}")
        arr = {k: np.asarray(d[k], dtype=float) for k in ("mean", "scale", "coef")}
        if any(len(v) != len(feats) for v in arr.values()):
            raise ValueError("confidence model: mean/scale/coef do not match the features")
        return cls(feats, arr["mean"], arr["scale"], arr["coef"], float(d["intercept"]),
                   {k: (float(v[0]), float(v[1])) for k, v in d["duration_priors"].items()},
                   dict(d.get("meta", {})))

    @classmethod
    def fit(cls, raw: np.ndarray, is_error: np.ndarray, features: list[str],
            C: float = 1.0, meta: dict | None = None) -> "ConfidenceModel":
        """Fit on rows of `boundary_features` and whether each boundary is > 20 ms off
        (scikit-learn's logistic regression; duration priors from the same rows)."""
        from sklearn.linear_model import LogisticRegression

        raw = np.asarray(raw, dtype=float)
        col = {n: raw[:, i] for i, n in enumerate(RAW_FEATURES)}
        priors = {}
        for k, name in enumerate(PHONE_CLASSES):
            v = np.r_[col["log_dur_left"][col["class_left"] == k],
                      col["log_dur_right"][col["class_right"] == k]]
            if len(v) >= 5:
                priors[name] = (float(np.mean(v)), float(np.std(v) + 1e-3))
        m = cls(list(features), np.zeros(len(features)), np.ones(len(features)),
                np.zeros(len(features)), 0.0, priors, dict(meta or {}))
        x = m.design(raw)
        m.mean, m.scale = x.mean(0), x.std(0) + 1e-9
        lr = LogisticRegression(C=C, max_iter=3000).fit((x - m.mean) / m.scale,
                                                        np.asarray(is_error, bool))
        m.coef, m.intercept = lr.coef_[0].copy(), float(lr.intercept_[0])
        return m


@lru_cache(maxsize=4)
def _load(path: str) -> ConfidenceModel:
    return ConfidenceModel.from_json(json.loads(Path(path).read_text(encoding="utf-8")))


def load_model(path: str | Path | None = None) -> ConfidenceModel:
    """The confidence model shipped in resources/alignment/ (or the one at `path`)."""
    return _load(str(path or MODEL_PATH))


def error_probability(features: np.ndarray, model: ConfidenceModel | None = None) -> np.ndarray:
    """P(boundary more than 20 ms off) for each row of boundary_features."""
    return (model or load_model()).error_probability(features)


def phone_confidences(features: np.ndarray, model: ConfidenceModel | None = None) -> list[float]:
    """Confidence of every phone from its boundary_features row: 1 − P(start > 20 ms off)."""
    if not len(features):
        return []
    conf = 1.0 - error_probability(features, model)
    conf[0] = conf[1] if len(features) > 1 else 1.0
    return [float(np.clip(round(float(c), 2), 0.0, 1.0)) for c in conf]


def fit_score(phones: list[Interval], score_pf: list[float]) -> float:
    """Mean score per frame over the speech (non-silence) phones, weighted by duration."""
    w = np.array([p.end - p.start for p in phones if p.label != "sil"])
    s = np.array([sc for p, sc in zip(phones, score_pf) if p.label != "sil"])
    if not len(w) or w.sum() <= 0:
        return 0.0
    return float(np.sum(w * s) / w.sum())


def confidence_tier(phones: list[Interval], conf: list[float], xmin: float, xmax: float) -> Tier:
    """The `phone-confidence` interval tier: the phone intervals, each labelled with its number."""
    return Tier(TIER_NAME, "interval", [(p.start, p.end, f"{c:.2f}") for p, c in zip(phones, conf)],
                xmin, xmax)


def confidences_of(alignment) -> list[float] | None:
    """The confidence of each phone from the alignment's `phone-confidence` tier, or None when it
    has none or its intervals no longer match the phones (the alignment was edited by hand)."""
    tier = next((t for t in alignment.other_tiers
                 if t.name == TIER_NAME and t.kind == "interval"), None)
    if tier is None or len(tier.entries) != len(alignment.phones):
        return None
    out = []
    for (s, e, lab), p in zip(tier.entries, alignment.phones):
        if abs(float(s) - p.start) > 1e-6 or abs(float(e) - p.end) > 1e-6:
            return None
        try:
            out.append(float(lab))
        except ValueError:
            return None
    return out


def is_automatic(alignment) -> bool:
    """True when the alignment is the aligner's output untouched (its confidence tier still
    matches its phones); an imported or hand-edited alignment is not."""
    return alignment is not None and confidences_of(alignment) is not None


def doubtful_order(conf: list[float], labels: list[str], threshold: float = DOUBTFUL) -> list[int]:
    """Indices of the doubtful speech phones, worst first (ties: earlier first)."""
    idx = [i for i, (c, lab) in enumerate(zip(conf, labels)) if c < threshold and lab != "sil"]
    return sorted(idx, key=lambda i: (conf[i], i))
