"""Per-phone error table, bilabial closure hit rate and synthesised-vs-measured lag.

All three compare on the evaluation grid (2.4 ms, METHOD §6): the measured track is linearly
interpolated there and never filled; only instants where both sides exist are scored.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Sequence

import numpy as np
from scipy.signal import fftconvolve

from ..errors import BadInput
from ..evaluation import GRID_STEP, grid_times, interp_no_fill, synthesise_any
from ..jobs import Job
from ..model import SILENCE, FeatureTrack, Utterance
from ..synthesis import DEFAULT_BETA
from ..phonetics import Inventory
from .ensembles import check_models
from .tokens import check_channel

CLOSURE_FRACTION = 0.2
"""A lip opening at or below lo + 0.2·(hi − lo) of the utterance's measured range is a closure."""
RANGE_PERCENTILES = (5.0, 95.0)
"""lo and hi of an utterance's measured lip-opening range (robust to a few tracking spikes)."""
MAX_LAG = 0.2
"""Largest lag (s) looked for either way."""


def _scored(utts: Sequence[Utterance]) -> list[Utterance]:
    return [u for u in utts if u.alignment is not None and u.alignment.phones
            and u.features is not None]


SynthCache = dict
"""{(id(model), utterance id, beta, step): synthesised FeatureTrack on the grid}: pass one dict to
several of the reports below so each utterance is synthesised once per model."""


def _grid_pair(model, u: Utterance, channels: Sequence[str], beta: float, step: float,
               cache: SynthCache | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(grid, measured (G, C), synthesised (G, C)) of one utterance for the channels."""
    ph = u.alignment.phones
    g = grid_times(ph[0].start, ph[-1].end, step)
    feat = u.features
    idx = [feat.channels.index(c) for c in channels]
    meas = interp_no_fill(FeatureTrack(tuple(channels), feat.times, feat.values[:, idx]), g)
    if model is None:
        return g, meas, np.full_like(meas, np.nan)
    key = (id(model), u.recording.id, float(beta), float(step))
    track = None if cache is None else cache.get(key)
    if track is None or len(track.times) != len(g):
        track = synthesise_any(model, ph, beta=beta, times=g)
        if cache is not None:
            cache[key] = track
    sidx = [list(track.channels).index(c) for c in channels]
    return g, meas, track.values[:, sidx]


# ---------------------------------------------------------------------------------------------
# per-phone error table

@dataclass
class PhoneError:
    """One row of the per-phone error table: RMSE of each model over that phone's instants."""

    phone: str
    n_tokens: int
    n_samples: int
    rmse: dict[str, float]

    def as_dict(self) -> dict:
        return asdict(self)


def phone_error_table(utterances: Sequence[Utterance], models: Sequence[tuple[str, object]],
                      channel: str, beta: float = DEFAULT_BETA, step: float = GRID_STEP,
                      include_silence: bool = False, sort_by: str | None = None,
                      job: Job | None = None, cache: SynthCache | None = None
                      ) -> list[PhoneError]:
    """RMSE per phone label and model over every grid instant inside that phone, worst first.

    Sorted by `sort_by`'s RMSE (default: the first model), descending; rows with no sample last.
    """
    if not models:
        raise BadInput("the per-phone error table needs at least one model", where="--model")
    utts = _scored(utterances)
    check_channel(utts, channel)
    check_models(models, [channel])
    labels = [lab for lab, _ in models]
    key = sort_by or labels[0]
    if key not in labels:
        raise BadInput(f"no model {key!r} to sort by", hint=f"models: {', '.join(labels)}")
    sse: dict[str, dict[str, float]] = {lab: {} for lab in labels}
    n_samp: dict[str, int] = {}
    n_tok: dict[str, int] = {}
    for k, u in enumerate(utts):
        if job is not None:
            job.step(k, len(utts), f"errors: {u.recording.id}")
        if channel not in u.features.channels:
            continue
        ph = u.alignment.phones
        starts = np.array([p.start for p in ph])
        for lab, m in models:
            g, meas, syn = _grid_pair(m, u, [channel], beta, step, cache)
            which = np.clip(np.searchsorted(starts, g, side="right") - 1, 0, len(ph) - 1)
            ok = np.isfinite(meas[:, 0]) & np.isfinite(syn[:, 0])
            err2 = (syn[:, 0] - meas[:, 0]) ** 2
            per_sse = np.bincount(which[ok], weights=err2[ok], minlength=len(ph))
            per_n = np.bincount(which[ok], minlength=len(ph))
            for i, p in enumerate(ph):
                if p.label == SILENCE and not include_silence:
                    continue
                if lab == labels[0]:
                    n = int(per_n[i])
                    n_samp[p.label] = n_samp.get(p.label, 0) + n
                    n_tok[p.label] = n_tok.get(p.label, 0) + (n > 0)
                sse[lab][p.label] = sse[lab].get(p.label, 0.0) + float(per_sse[i])
    rows = []
    for ph_label, n in n_samp.items():
        rmse = {lab: (math.sqrt(sse[lab][ph_label] / n) if n else math.nan) for lab in labels}
        rows.append(PhoneError(ph_label, n_tok[ph_label], n, rmse))
    rows.sort(key=lambda r: (-(r.rmse[key]) if math.isfinite(r.rmse[key]) else math.inf,
                             r.phone))
    if not rows:
        raise BadInput(f"no phone has measured {channel!r} samples to score")
    return rows


# ---------------------------------------------------------------------------------------------
# bilabial closure

def closure_phones(inventory: Inventory | None = None) -> list[str]:
    """The bilabial stops and nasals (p, b, m): the phones whose lips must close."""
    inv = inventory or Inventory.default()
    return [p for p in inv.with_attribute("bilabial") if inv.has(p, "stop") or inv.has(p, "nasal")]


def opening_spec(channels: Sequence[str], spec: str | None = None) -> tuple[str, str]:
    """(a, b) with lip opening = a − b: `spec` "A-B", else bottom_y − top_y (video, y down) or
    UL_y − LL_y (EMA, y up)."""
    if spec:
        if "-" not in spec:
            raise BadInput(f"--opening is written A-B (two channels), not {spec!r}")
        a, b = (s.strip() for s in spec.split("-", 1))
        missing = [c for c in (a, b) if c not in channels]
        if missing:
            raise BadInput(f"no channel(s) {missing} for the lip opening",
                           hint=f"channels: {', '.join(channels)}")
        return a, b
    for a, b in (("bottom_y", "top_y"), ("UL_y", "LL_y")):
        if a in channels and b in channels:
            return a, b
    raise BadInput("cannot tell the lip opening from these channels",
                   hint="name it: --opening LOWER-UPPER (e.g. bottom_y-top_y)")


@dataclass
class ClosureToken:
    """One p/b/m token: its minimum opening per source and whether each reached closure."""

    utterance: str
    index: int
    phone: str
    threshold: float
    measured_min: float
    measured_closed: bool
    synth_min: dict[str, float] = field(default_factory=dict)
    synth_closed: dict[str, bool] = field(default_factory=dict)


@dataclass
class ClosureRate:
    """Per model: of the tokens where the measured lips close, how many synthesised ones do."""

    model: str
    n_tokens: int
    n_measured_closed: int
    n_hits: int
    n_false: int                     # synthesised closes where the measured does not
    hit_rate: float                  # n_hits / n_measured_closed (NaN without closures)

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass
class ClosureReport:
    """The hit rate per model, the tokens behind it, and the definition used."""

    opening: tuple[str, str]
    fraction: float
    rates: list[ClosureRate]
    tokens: list[ClosureToken]

    def as_dict(self) -> dict:
        return {"opening": f"{self.opening[0]} - {self.opening[1]}", "fraction": self.fraction,
                "definition": (f"closed when the minimum opening inside the phone is at most "
                               f"lo + {self.fraction:g}·(hi − lo), lo/hi the "
                               f"{RANGE_PERCENTILES[0]:g}th/{RANGE_PERCENTILES[1]:g}th "
                               "percentiles of the utterance's measured opening"),
                "rates": [r.as_dict() for r in self.rates],
                "tokens": [asdict(t) for t in self.tokens]}


def closure_report(utterances: Sequence[Utterance], models: Sequence[tuple[str, object]],
                   opening: str | None = None, fraction: float = CLOSURE_FRACTION,
                   phones: Sequence[str] | None = None, beta: float = DEFAULT_BETA,
                   step: float = GRID_STEP, job: Job | None = None,
                   cache: SynthCache | None = None) -> ClosureReport:
    """Closure hit rate of each model on every p/b/m token (see CLOSURE_FRACTION)."""
    if not 0.0 < fraction < 1.0:
        raise BadInput(f"the closure fraction must be in (0, 1), got {fraction}")
    utts = _scored(utterances)
    if not utts:
        raise BadInput("no utterance has phones and a measured track")
    spec = opening_spec(utts[0].features.channels, opening)
    check_models(models, spec)
    want = set(phones or closure_phones())
    tokens: list[ClosureToken] = []
    for k, u in enumerate(utts):
        if job is not None:
            job.step(k, len(utts), f"closure: {u.recording.id}")
        ph = u.alignment.phones
        if not any(p.label in want for p in ph) or not all(c in u.features.channels for c in spec):
            continue
        g, meas, _ = _grid_pair(None, u, spec, beta, step)
        m_open = meas[:, 0] - meas[:, 1]
        fin = m_open[np.isfinite(m_open)]
        if len(fin) < 2:
            continue
        lo, hi = np.percentile(fin, RANGE_PERCENTILES)
        thr = float(lo + fraction * (hi - lo))
        s_open = {}
        for lab, m in models:
            _, _, syn = _grid_pair(m, u, spec, beta, step, cache)
            s_open[lab] = syn[:, 0] - syn[:, 1]
        for i, p in enumerate(ph):
            if p.label not in want:
                continue
            inside = (g >= p.start - 1e-9) & (g <= p.end + 1e-9)
            mv = m_open[inside]
            mv = mv[np.isfinite(mv)]
            if len(mv) == 0:
                continue                      # no measurement: the token cannot be judged
            tok = ClosureToken(u.recording.id, i, p.label, thr, float(mv.min()),
                               bool(mv.min() <= thr))
            for lab, so in s_open.items():
                sv = so[inside]
                smin = float(np.nanmin(sv)) if np.isfinite(sv).any() else math.nan
                tok.synth_min[lab] = smin
                tok.synth_closed[lab] = bool(smin <= thr)
            tokens.append(tok)
    if not tokens:
        raise BadInput(f"no measured token of {', '.join(sorted(want))} found")
    rates = []
    for lab, _ in models:
        closed = [t for t in tokens if t.measured_closed]
        hits = sum(t.synth_closed[lab] for t in closed)
        false = sum(t.synth_closed[lab] for t in tokens if not t.measured_closed)
        rates.append(ClosureRate(lab, len(tokens), len(closed), hits, false,
                                 hits / len(closed) if closed else math.nan))
    return ClosureReport(spec, float(fraction), rates, tokens)


# ---------------------------------------------------------------------------------------------
# lag

def lag_curve(synth: np.ndarray, measured: np.ndarray, max_lag_samples: int
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lags, Pearson r, pairs) for lag k = −K..K, pairing synth[i] with measured[i − k].

    A positive lag means the synthesised track is late: synth(t) ≈ measured(t − lag). Only
    pairs where both are finite count. Given (n, C) arrays, r and pairs are (2K+1, C). The
    sums behind each r (count, Σa, Σb, Σa², Σb², Σab over the valid pairs) are cross-correlations
    of the masked, centred tracks, computed by FFT for all lags at once.
    """
    s = np.asarray(synth, dtype=np.float64)
    m = np.asarray(measured, dtype=np.float64)
    one = s.ndim == 1
    if one:
        s, m = s[:, None], m[:, None]
    n, C = s.shape
    lags = np.arange(-max_lag_samples, max_lag_samples + 1)
    r = np.full((len(lags), C), np.nan)
    pairs = np.zeros((len(lags), C), dtype=np.int64)
    ms, mm = np.isfinite(s), np.isfinite(m)
    if n >= 3 and ms.any() and mm.any():
        with np.errstate(invalid="ignore"):
            a = np.where(ms, s - np.nanmean(np.where(ms, s, np.nan), axis=0), 0.0)
            b = np.where(mm, m - np.nanmean(np.where(mm, m, np.nan), axis=0), 0.0)
        fa, fb = ms.astype(np.float64), mm.astype(np.float64)

        def xc(x, y):
            return fftconvolve(x, y[::-1], mode="full", axes=0)   # index j ↔ lag j − (n − 1)
        cnt = np.rint(xc(fa, fb))
        sa, sb = xc(a, fb), xc(fa, b)
        saa, sbb, sab = xc(a * a, fb), xc(fa, b * b), xc(a, b)
        with np.errstate(invalid="ignore", divide="ignore"):
            cov = sab - sa * sb / cnt
            va, vb = saa - sa * sa / cnt, sbb - sb * sb / cnt
            rr = cov / np.sqrt(va * vb)
        scale = max(float(np.abs(a).max()), float(np.abs(b).max()), 1e-300) ** 2
        good = (cnt >= 3) & (va > 1e-9 * scale) & (vb > 1e-9 * scale)
        j = lags + n - 1
        inside = (j >= 0) & (j < 2 * n - 1) & (np.abs(lags) < n - 2)
        for col in range(C):
            jj = j[inside]
            ok = good[jj, col]
            r[np.flatnonzero(inside)[ok], col] = np.clip(rr[jj[ok], col], -1.0, 1.0)
            pairs[np.flatnonzero(inside)[ok], col] = cnt[jj[ok], col].astype(np.int64)
    if one:
        return lags, r[:, 0], pairs[:, 0]
    return lags, r, pairs


@dataclass
class LagRow:
    """The lag of one model on one channel: pooled peak, its r, r at zero lag, per-utterance median."""

    model: str
    channel: str
    lag_ms: float                    # peak of the pair-weighted mean r(k) over utterances
    r_peak: float
    r_zero: float
    median_lag_ms: float             # median of each utterance's own peak
    n_utterances: int

    def as_dict(self) -> dict:
        return asdict(self)


def lag_report(utterances: Sequence[Utterance], models: Sequence[tuple[str, object]],
               channels: Sequence[str] | None = None, max_lag: float = MAX_LAG,
               beta: float = DEFAULT_BETA, step: float = GRID_STEP, job: Job | None = None,
               cache: SynthCache | None = None) -> list[LagRow]:
    """Cross-correlation lag (ms) between synthesised and measured, per model and channel."""
    if not models:
        raise BadInput("the lag report needs at least one model", where="--model")
    if not 0 < max_lag <= 2.0:
        raise BadInput(f"the largest lag must be in (0, 2] s, got {max_lag}")
    utts = _scored(utterances)
    if not utts:
        raise BadInput("no utterance has phones and a measured track")
    chans = list(channels) if channels else [c for c in models[0][1].channels
                                             if c in utts[0].features.channels]
    for c in chans:
        check_channel(utts, c)
    check_models(models, chans)
    K = max(1, int(round(max_lag / step)))
    rows = []
    for j, (lab, m) in enumerate(models):
        acc = np.zeros((len(chans), 2 * K + 1))
        wts = np.zeros((len(chans), 2 * K + 1))
        peaks: list[list[float]] = [[] for _ in chans]
        for k, u in enumerate(utts):
            if job is not None:
                job.step(j * len(utts) + k, len(models) * len(utts), f"lag {lab}: {u.recording.id}")
            have = [c for c in chans if c in u.features.channels]
            if not have:
                continue
            _, meas, syn = _grid_pair(m, u, have, beta, step, cache)
            lags, r_all, p_all = lag_curve(syn, meas, K)
            for ci, c in enumerate(chans):
                if c not in have:
                    continue
                r, pairs = r_all[:, have.index(c)], p_all[:, have.index(c)]
                ok = np.isfinite(r)
                acc[ci, ok] += r[ok] * pairs[ok]
                wts[ci, ok] += pairs[ok]
                if ok.any():
                    peaks[ci].append(float(lags[np.nanargmax(r)]) * step * 1000)
        lags = np.arange(-K, K + 1)
        for ci, c in enumerate(chans):
            with np.errstate(invalid="ignore", divide="ignore"):
                mean_r = np.where(wts[ci] > 0, acc[ci] / np.maximum(wts[ci], 1), np.nan)
            if not np.isfinite(mean_r).any():
                rows.append(LagRow(lab, c, math.nan, math.nan, math.nan, math.nan, 0))
                continue
            best = int(np.nanargmax(mean_r))
            rows.append(LagRow(lab, c, float(lags[best]) * step * 1000, float(mean_r[best]),
                               float(mean_r[K]), float(np.median(peaks[ci])), len(peaks[ci])))
    return rows
