"""Demo articulation: per-phone targets blended by Cohen–Massaro dominance functions.

Four parameters (resources/demo/articulation.json): jaw (chin drop, mm), aperture (inner lip gap,
mm), protrusion and spread (0..1). Each phone is a gesture with a target per parameter and a
dominance `alpha * exp(-(d / tau) ** c)` that is `alpha` inside the phone and decays with the
distance `d` outside it (anticipatory `tau` before, carry-over `tau` after). The value at time t
is the dominance-weighted mean of the targets. Bilabials then close the lips outright.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Sequence

import numpy as np

from ..model import Interval
from .speech import _articulation_table, phone_class

PARAMS: tuple[str, ...] = ("jaw", "aperture", "protrusion", "spread")
BILABIAL = frozenset({"p", "b", "m"})
CLOSURE_RAMP = 0.035
"""Seconds over which the lips close before, and open after, a bilabial phone."""


@dataclass
class Gesture:
    """One phone (or half of a diphthong) as a target with its dominance parameters."""

    start: float
    end: float
    target: np.ndarray      # (4,)
    alpha: np.ndarray       # (4,)
    tau_ant: float
    tau_carry: float


@dataclass(frozen=True)
class ArticulationModel:
    """The tables of articulation.json, as arrays."""

    rest: np.ndarray
    shape: float
    classes: dict
    phones: dict

    @classmethod
    @lru_cache(maxsize=1)
    def default(cls) -> "ArticulationModel":
        t = _articulation_table()
        rest = np.array([t["rest"][p] for p in PARAMS], dtype=np.float64)
        return cls(rest, float(t["dominance_shape"]), t["classes"], t["phones"])


def gestures(phones: Sequence[Interval], rng: np.random.Generator | None = None,
             gains: np.ndarray | None = None, model: ArticulationModel | None = None) -> list[Gesture]:
    """The gestures of a phone sequence; targets get a small per-token jitter and utterance gains."""
    m = model or ArticulationModel.default()
    g = np.ones(4) if gains is None else np.asarray(gains, dtype=np.float64)
    out: list[Gesture] = []
    for ph in phones:
        cls_name = phone_class(ph.label)
        cls = m.classes[cls_name]
        alpha = np.array([cls["alpha"][p] for p in PARAMS], dtype=np.float64)
        targets = m.phones[ph.label]["targets"]
        n = len(targets)
        for k, tgt in enumerate(targets):
            a = ph.start + ph.duration * k / n
            b = ph.start + ph.duration * (k + 1) / n
            target = np.array(tgt, dtype=np.float64) * g
            if rng is not None and cls_name != "silence":
                target[:2] *= 1.0 + rng.normal(0.0, 0.07, 2)
                target[2:] += rng.normal(0.0, 0.04, 2)
            target[2:] = np.clip(target[2:], 0.0, 1.0)
            target[:2] = np.maximum(target[:2], 0.0)
            out.append(Gesture(a, b, target, alpha, float(cls["tau_ant"]), float(cls["tau_carry"])))
    return out


def blend(gs: Sequence[Gesture], times: np.ndarray, model: ArticulationModel | None = None
          ) -> np.ndarray:
    """(T, 4) dominance-weighted targets at `times` (the rest pose where nothing dominates)."""
    m = model or ArticulationModel.default()
    t = np.asarray(times, dtype=np.float64)[None, :]                    # (1, T)
    start = np.array([g.start for g in gs])[:, None]                     # (G, 1)
    end = np.array([g.end for g in gs])[:, None]
    before = np.clip(start - t, 0.0, None)                               # (G, T)
    after = np.clip(t - end, 0.0, None)
    tau_a = np.array([g.tau_ant for g in gs])[:, None]
    tau_c = np.array([g.tau_carry for g in gs])[:, None]
    scaled = np.where(before > 0, before / tau_a, after / tau_c)         # (G, T)
    decay = np.exp(-scaled ** m.shape)                                   # (G, T)
    alpha = np.stack([g.alpha for g in gs])                              # (G, 4)
    target = np.stack([g.target for g in gs])                            # (G, 4)
    dom = decay[:, :, None] * alpha[:, None, :]                          # (G, T, 4)
    eps = 1e-9
    num = (dom * target[:, None, :]).sum(axis=0) + eps * m.rest[None, :]
    den = dom.sum(axis=0) + eps
    return num / den


def closure_envelope(phones: Sequence[Interval], times: np.ndarray) -> np.ndarray:
    """(T,) 1 where the lips are shut for a bilabial (its whole interval), cosine ramps around it."""
    t = np.asarray(times, dtype=np.float64)
    env = np.zeros_like(t)
    for ph in phones:
        if ph.label not in BILABIAL:
            continue
        d = np.maximum(np.maximum(ph.start - t, t - ph.end), 0.0)
        e = np.where(d < CLOSURE_RAMP, 0.5 * (1.0 + np.cos(np.pi * d / CLOSURE_RAMP)), 0.0)
        env = np.maximum(env, e)
    return env


def articulate(phones: Sequence[Interval], times: np.ndarray, rng: np.random.Generator | None = None,
               gains: np.ndarray | None = None) -> np.ndarray:
    """(T, 4) jaw, aperture, protrusion, spread at `times` for the phone sequence."""
    gs = gestures(phones, rng, gains)
    values = blend(gs, times)
    values[:, 1] *= 1.0 - closure_envelope(phones, times)
    values[:, :2] = np.maximum(values[:, :2], 0.0)
    values[:, 2:] = np.clip(values[:, 2:], 0.0, 1.0)
    return values
