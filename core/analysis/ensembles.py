"""Ensembles: every token's trajectory on a time axis normalised to its phone, with mean and 95 % band.

Time normalisation (emuR's `dplot` habit): token time t maps to τ = (t − start) / (end − start), so
every phone runs from τ = 0 (its acoustic start) to τ = 1 (its end). `context` adds that fraction of
the token's own duration on each side (τ from −context to 1 + context). Measured values are the
feature track linearly interpolated at the token's instants (NaN where a frame is missing, never
filled); synthesised values come from synthesising the whole utterance at those instants.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, Sequence

import numpy as np
from scipy import stats

from ..errors import BadInput
from ..evaluation import interp_no_fill, synthesise_any
from ..jobs import Job
from ..model import CHANNELS, FeatureTrack, Utterance
from ..synthesis import DEFAULT_BETA
from .tokens import Selection, Token, check_channel, find_tokens

MEASURED = "measured"
Quantity = Literal["value", "velocity"]
LEVEL = 0.95


@dataclass
class Band:
    """Mean of a set of curves at each τ with its t-based confidence band and counts."""

    source: str
    mean: np.ndarray                 # (n,)
    lo: np.ndarray                   # (n,) mean − t·sd/√k
    hi: np.ndarray                   # (n,)
    sd: np.ndarray                   # (n,) sample sd (ddof 1)
    count: np.ndarray                # (n,) tokens with a value at each τ
    level: float = LEVEL


def mean_band(values: np.ndarray, source: str = "", level: float = LEVEL) -> Band:
    """Per column of (K, n) values: mean ± t_{(1+level)/2, k−1}·sd/√k over the finite ones."""
    v = np.asarray(values, dtype=np.float64)
    if v.ndim != 2:
        raise ValueError("values must be (tokens, points)")
    ok = np.isfinite(v)
    k = ok.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(k > 0, np.where(ok, v, 0.0).sum(axis=0) / np.maximum(k, 1), np.nan)
        dev = np.where(ok, v - mean, 0.0)
        sd = np.where(k > 1, np.sqrt((dev ** 2).sum(axis=0) / np.maximum(k - 1, 1)), np.nan)
        tq = np.where(k > 1, stats.t.ppf(0.5 + level / 2, np.maximum(k - 1, 1)), np.nan)
        half = tq * sd / np.sqrt(np.maximum(k, 1))
    return Band(source, mean, mean - half, mean + half, sd, k.astype(np.int64), level)


@dataclass
class Curves:
    """One source's values: a row per token, a column per τ (NaN = no value there)."""

    source: str
    values: np.ndarray               # (K, n)

    def band(self, level: float = LEVEL) -> Band:
        return mean_band(self.values, self.source, level)


@dataclass
class Ensemble:
    """The tokens of a selection on the normalised time axis: measured and each model's curves."""

    channel: str
    selection: Selection
    tokens: list[Token]
    tau: np.ndarray                  # (n,) normalised time
    times: np.ndarray                # (K, n) the instants (s) sampled for each token
    curves: list[Curves] = field(default_factory=list)
    quantity: Quantity = "value"
    context: float = 0.0
    units: str = ""

    @property
    def sources(self) -> list[str]:
        return [c.source for c in self.curves]

    def curve(self, source: str) -> Curves:
        """The curves of a source; BadInput naming the sources there are."""
        for c in self.curves:
            if c.source == source:
                return c
        raise BadInput(f"the ensemble has no source {source!r}",
                       hint=f"sources: {', '.join(self.sources)}")

    def bands(self, level: float = LEVEL) -> list[Band]:
        return [c.band(level) for c in self.curves]


def difference(ens: Ensemble, a: str, b: str = MEASURED) -> Curves:
    """Token by token a − b (paired), so its band is the band of the differences."""
    va, vb = ens.curve(a).values, ens.curve(b).values
    return Curves(f"{a} − {b}", va - vb)


def tau_grid(context: float = 0.0, n_points: int = 41) -> np.ndarray:
    """n_points normalised instants from −context to 1 + context."""
    if not (np.isfinite(context) and 0.0 <= context <= 2.0):
        raise BadInput(f"context must be between 0 and 2 phone lengths, got {context}",
                       where="--context-fraction")
    if n_points < 2:
        raise BadInput(f"need at least 2 points per token, got {n_points}")
    return np.linspace(-context, 1.0 + context, int(n_points))


def _velocity(values: np.ndarray, times: np.ndarray) -> np.ndarray:
    """d value / d t (units per second) along each row; NaN next to a missing value."""
    out = np.full_like(values, np.nan)
    for i in range(values.shape[0]):
        t = times[i]
        if len(t) >= 2 and t[-1] > t[0]:
            out[i] = np.gradient(values[i], t)
    return out


def _measured(feat: FeatureTrack | None, channel: str, t: np.ndarray) -> np.ndarray:
    if feat is None or channel not in feat.channels:
        return np.full(t.shape, np.nan)
    c = feat.channels.index(channel)
    one = FeatureTrack((channel,), feat.times, feat.values[:, c:c + 1])
    return interp_no_fill(one, t.ravel())[:, 0].reshape(t.shape)


def _synthesised(model, u: Utterance, channel: str, t: np.ndarray, beta: float) -> np.ndarray:
    phones = u.alignment.phones
    flat = t.ravel()
    order = np.argsort(flat, kind="stable")
    track = synthesise_any(model, phones, beta=beta, times=flat[order])
    vals = np.empty_like(flat)
    vals[order] = track.values[:, list(track.channels).index(channel)]
    outside = (flat < phones[0].start - 1e-9) | (flat > phones[-1].end + 1e-9)
    vals[outside] = np.nan
    return vals.reshape(t.shape)


def check_models(models: Sequence[tuple[str, object]], channels: Sequence[str]) -> None:
    """BadInput when a model lacks one of the channels (named), or two models share a label."""
    seen = set()
    for label, m in models:
        if label in seen or label == MEASURED:
            raise BadInput(f"two sources are called {label!r}", hint="give the model files "
                           "distinct names")
        seen.add(label)
        for ch in channels:
            if ch not in m.channels:
                raise BadInput(f"model {label!r} has no channel {ch!r}",
                               hint=f"its channels: {', '.join(m.channels)}")


def ensemble(utterances: Sequence[Utterance], channel: str, selection: Selection,
             models: Sequence[tuple[str, object]] = (), context: float = 0.0,
             n_points: int = 41, quantity: Quantity = "value", beta: float = DEFAULT_BETA,
             units: str | None = None, job: Job | None = None) -> Ensemble:
    """Collect the selection's tokens of `channel`: measured, and synthesised by each model.

    BadInput when the channel is unknown, a model lacks it, or no token is found. units
    default to px for the video channels of METHOD §1, else none.
    """
    if units is None:
        units = "px" if channel in CHANNELS else ""
    utts = [u for u in utterances if u.alignment is not None and u.alignment.phones]
    check_channel(utts, channel)
    check_models(models, [channel])
    if quantity not in ("value", "velocity"):
        raise BadInput(f"quantity must be value or velocity, not {quantity!r}")
    tau = tau_grid(context, n_points)
    tokens = find_tokens(utts, selection)
    if not tokens:
        raise BadInput(f"no tokens of {selection.label} found in {len(utts)} utterance(s)",
                       hint="check the phone label (X-SAMPA) and the context")
    by_utt: dict[str, list[int]] = {}
    for i, tok in enumerate(tokens):
        by_utt.setdefault(tok.utterance, []).append(i)
    umap = {u.recording.id: u for u in utts}
    times = np.stack([t.start + tau * (t.end - t.start) for t in tokens])
    meas = np.full(times.shape, np.nan)
    synth = {label: np.full(times.shape, np.nan) for label, _ in models}
    for k, (uid, rows) in enumerate(by_utt.items()):
        if job is not None:
            job.step(k, len(by_utt), f"ensemble: {uid}")
        u, t = umap[uid], times[rows]
        meas[rows] = _measured(u.features, channel, t)
        for label, m in models:
            synth[label][rows] = _synthesised(m, u, channel, t, beta)
    if job is not None:
        job.step(len(by_utt), len(by_utt), f"{len(tokens)} tokens")
    curves = [Curves(MEASURED, meas)] + [Curves(label, v) for label, v in synth.items()]
    if quantity == "velocity":
        curves = [Curves(c.source, _velocity(c.values, times)) for c in curves]
    return Ensemble(channel, selection, tokens, tau, times, curves, quantity, float(context),
                    units)
