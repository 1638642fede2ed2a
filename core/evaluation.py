"""Objective evaluation (METHOD §6): RMSE, R², Pearson r and under-articulation on a 2.4 ms grid."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable, Sequence

import numpy as np

from .errors import BadInput
from .jobs import Job
from .jsonvalues import plain_finite as _clean
from .model import SILENCE, FeatureTrack, Interval, Utterance
from .synthesis import DEFAULT_BETA

GRID_STEP = 0.0024
"""Spacing (s) of the common evaluation grid."""

METRICS: tuple[str, ...] = ("rmse", "rmse_offset", "r2", "r", "uai")
"""Per-channel, per-utterance scores: RMSE, RMSE with the mean offset removed, R², Pearson r,
under-articulation index (std synthesised / std measured)."""


# ---------------------------------------------------------------------------------------------
# grids and interpolation

def grid_times(start: float, end: float, step: float = GRID_STEP) -> np.ndarray:
    """Instants start, start+step, ... up to end (inclusive within a hair)."""
    if end <= start:
        return np.array([float(start)])
    n = int(math.floor((end - start) / step + 1e-9)) + 1
    return start + step * np.arange(n)


def interp_no_fill(track: FeatureTrack, times: np.ndarray) -> np.ndarray:
    """(G, C) linear interpolation of the track at `times`; NaN outside the track or next to a NaN.

    Never fills a gap: a grid instant is measured only if both frames around it are.
    """
    t = np.asarray(track.times, dtype=np.float64)
    v = np.asarray(track.values, dtype=np.float64)
    g = np.asarray(times, dtype=np.float64)
    out = np.full((len(g), v.shape[1]), np.nan)
    if len(t) == 0:
        return out
    if len(t) == 1:
        hit = np.isclose(g, t[0], atol=1e-9)
        out[hit] = v[0]
        return out
    inside = (g >= t[0] - 1e-9) & (g <= t[-1] + 1e-9)
    idx = np.clip(np.searchsorted(t, g, side="right") - 1, 0, len(t) - 2)
    w = np.clip((g - t[idx]) / (t[idx + 1] - t[idx]), 0.0, 1.0)[:, None]
    a, b = v[idx], v[idx + 1]
    with np.errstate(invalid="ignore"):
        val = a * (1.0 - w) + b * w
    # exactly on a frame: that frame alone decides (a NaN neighbour does not matter)
    on_a = (w[:, 0] <= 1e-12)
    on_b = (w[:, 0] >= 1.0 - 1e-12)
    val[on_a] = a[on_a]
    val[on_b] = b[on_b]
    out[inside] = val[inside]
    return out


# ---------------------------------------------------------------------------------------------
# metrics of one pair of tracks

def channel_scores(synth: np.ndarray, measured: np.ndarray) -> dict[str, float]:
    """The METRICS of one channel, over the instants where both values are finite (NaN if < 2)."""
    s = np.asarray(synth, dtype=np.float64)
    y = np.asarray(measured, dtype=np.float64)
    ok = np.isfinite(s) & np.isfinite(y)
    n = int(ok.sum())
    nan = float("nan")
    if n < 2:
        return {"rmse": nan, "rmse_offset": nan, "r2": nan, "r": nan, "uai": nan, "n": n}
    s, y = s[ok], y[ok]
    err = s - y
    rmse = float(np.sqrt(np.mean(err ** 2)))
    rmse_off = float(np.sqrt(np.mean((err - err.mean()) ** 2)))
    sy, ss = float(y.std()), float(s.std())
    sst = float(np.sum((y - y.mean()) ** 2))
    r2 = 1.0 - float(np.sum(err ** 2)) / sst if sst > 0 else nan
    if sy > 0 and ss > 0:
        r = float(np.mean((s - s.mean()) * (y - y.mean())) / (ss * sy))
        r = max(-1.0, min(1.0, r))
    else:
        r = nan
    uai = ss / sy if sy > 0 else nan
    return {"rmse": rmse, "rmse_offset": rmse_off, "r2": r2, "r": r, "uai": uai, "n": n}


def score_tracks(synth: FeatureTrack, measured: FeatureTrack, start: float | None = None,
                 end: float | None = None, step: float = GRID_STEP) -> dict[str, np.ndarray]:
    """Scores per channel of `synth` against `measured` on the common grid over [start, end].

    `synth` is sampled at its own instants if they already are the grid; otherwise both are
    interpolated (neither filled). Returns {metric: (C,) array, "n": (C,) int array}.
    """
    chans = synth.channels
    missing = [c for c in chans if c not in measured.channels]
    if missing:
        raise BadInput(f"measured track lacks channel(s) {missing}")
    start = float(synth.times[0]) if start is None else float(start)
    end = float(synth.times[-1]) if end is None else float(end)
    g = grid_times(start, end, step)
    s = interp_no_fill(synth, g)
    idx = [measured.channels.index(c) for c in chans]
    y = interp_no_fill(FeatureTrack(tuple(chans), measured.times, measured.values[:, idx]), g)
    out: dict[str, list] = {m: [] for m in METRICS + ("n",)}
    for c in range(len(chans)):
        sc = channel_scores(s[:, c], y[:, c])
        for m in out:
            out[m].append(sc[m])
    return {m: np.asarray(v, dtype=np.int64 if m == "n" else np.float64) for m, v in out.items()}


# ---------------------------------------------------------------------------------------------
# result over many utterances

def _nanmean(a: np.ndarray) -> float:
    a = np.asarray(a, dtype=np.float64)
    ok = np.isfinite(a)
    return float(a[ok].mean()) if ok.any() else float("nan")


def _nanstd(a: np.ndarray) -> float:
    a = np.asarray(a, dtype=np.float64)
    ok = np.isfinite(a)
    return float(a[ok].std()) if ok.sum() > 1 else (0.0 if ok.sum() == 1 else float("nan"))


@dataclass
class EvaluationResult:
    """Scores of one predictor on some utterances: arrays (U, C) per metric, plus summaries."""

    channels: tuple[str, ...]
    utterances: list[str]
    scores: dict[str, np.ndarray]            # metric → (U, C); "n" → (U, C) grid points scored
    beta: float = DEFAULT_BETA
    step: float = GRID_STEP
    skipped: list[str] = field(default_factory=list)   # utterances without alignment or features
    label: str = ""

    def per_utterance(self, metric: str) -> np.ndarray:
        """(U,) mean over channels of one metric."""
        a = self.scores[metric]
        return np.array([_nanmean(row) for row in a]) if len(a) else np.zeros(0)

    def mean(self, metric: str) -> float:
        """Mean over channels and utterances (NaN entries left out)."""
        return _nanmean(self.scores[metric])

    def std(self, metric: str) -> float:
        """Standard deviation over utterances of the per-utterance channel mean."""
        return _nanstd(self.per_utterance(metric))

    def channel_mean(self, metric: str) -> np.ndarray:
        """(C,) mean over utterances per channel."""
        a = self.scores[metric]
        return np.array([_nanmean(a[:, c]) for c in range(a.shape[1])]) if len(a) else \
            np.full(len(self.channels), np.nan)

    def channel_std(self, metric: str) -> np.ndarray:
        """(C,) standard deviation over utterances per channel."""
        a = self.scores[metric]
        return np.array([_nanstd(a[:, c]) for c in range(a.shape[1])]) if len(a) else \
            np.full(len(self.channels), np.nan)

    def summary(self) -> dict[str, float]:
        """{metric: mean, metric_std: std over utterances} for every metric."""
        out: dict[str, float] = {}
        for m in METRICS:
            out[m] = self.mean(m)
            out[m + "_std"] = self.std(m)
        return out

    def as_dict(self) -> dict:
        """A JSON-able dict (NaN → null): summary, per channel and per utterance."""
        per_channel = {
            ch: {m: _clean(self.channel_mean(m)[c]) for m in METRICS}
            | {m + "_std": _clean(self.channel_std(m)[c]) for m in METRICS}
            for c, ch in enumerate(self.channels)}
        per_utt = []
        for u, uid in enumerate(self.utterances):
            per_utt.append({"id": uid,
                            "channels": {ch: {m: _clean(self.scores[m][u, c]) for m in METRICS}
                                         | {"n": int(self.scores["n"][u, c])}
                                         for c, ch in enumerate(self.channels)}})
        return {"label": self.label, "channels": list(self.channels),
                "n_utterances": len(self.utterances), "beta": self.beta, "grid_step": self.step,
                "summary": {k: _clean(v) for k, v in self.summary().items()},
                "per_channel": per_channel, "per_utterance": per_utt,
                "skipped": list(self.skipped)}


def synthesise_any(predictor, phones: Sequence[Interval], rate: float = 25.0, beta: float = DEFAULT_BETA,
                   times: np.ndarray | None = None) -> FeatureTrack:
    """Synthesise through the predictor's own path if it has one (static viseme), else the blend."""
    own = getattr(predictor, "synthesise_track", None)
    if callable(own):
        return own(list(phones), rate=rate, beta=beta, times=times)
    from .synthesis import synthesise
    return synthesise(predictor, list(phones), rate=rate, beta=beta, times=times)


def score_utterance(predictor, u: Utterance, beta: float = DEFAULT_BETA, step: float = GRID_STEP
                    ) -> dict[str, np.ndarray] | None:
    """Scores per channel of one utterance ({metric: (C,)}), or None without phones/features."""
    al, feat = u.alignment, u.features
    if al is None or feat is None or not al.phones:
        return None
    chans = tuple(predictor.channels)
    missing = [c for c in chans if c not in feat.channels]
    if missing:
        raise BadInput(f"features lack channel(s) {missing} that the model predicts",
                       file=u.recording.id, hint=f"model channels: {list(chans)}")
    g = grid_times(al.phones[0].start, al.phones[-1].end, step)
    synth = synthesise_any(predictor, al.phones, beta=beta, times=g)
    return score_tracks(synth, feat, start=float(g[0]), end=float(g[-1]), step=step)


def collect(channels: Sequence[str], scored: Sequence[tuple[str, dict | None]], beta: float,
            step: float = GRID_STEP, label: str = "") -> EvaluationResult:
    """An EvaluationResult from (utterance id, score_utterance result) pairs (None = skipped)."""
    ids = [uid for uid, sc in scored if sc is not None]
    skipped = [uid for uid, sc in scored if sc is None]
    scores = {}
    for m in METRICS + ("n",):
        rows = [sc[m] for _, sc in scored if sc is not None]
        scores[m] = np.stack(rows) if rows else np.zeros((0, len(channels)))
    return EvaluationResult(tuple(channels), ids, scores, beta=beta, step=step, skipped=skipped,
                            label=label)


def evaluate(predictor, utterances: Iterable[Utterance], beta: float = DEFAULT_BETA,
             step: float = GRID_STEP, label: str = "", job: Job | None = None) -> EvaluationResult:
    """Synthesise every utterance from its phones and score it against its measured track.

    The grid runs from the first phone's start to the last phone's end; instants outside the
    measured track or next to a NaN frame are left out.
    """
    utts = list(utterances)
    job = job or Job()
    scored = []
    for k, u in enumerate(utts):
        job.step(k, len(utts), f"evaluating {u.recording.id}")
        scored.append((u.recording.id, score_utterance(predictor, u, beta, step)))
    job.step(len(utts), len(utts), "evaluated")
    return collect(tuple(predictor.channels), scored, beta, step, label)


# ---------------------------------------------------------------------------------------------
# per-utterance normalisation (reported beside the thesis protocol)

@dataclass
class Normalisation:
    """What per-utterance normalisation did: rest pose and scale factor per utterance."""

    channels: tuple[str, ...]
    rest: dict[str, list[float]]             # id → rest pose per channel
    scale: dict[str, float]                  # id → factor applied after subtracting the rest pose
    face_channel: str | None
    reference_size: float
    fallbacks: list[str] = field(default_factory=list)   # ids without a usable leading silence
    reference_ids: list[str] | None = None   # whose median face size is the reference

    def as_dict(self) -> dict:
        return {"channels": list(self.channels), "face_channel": self.face_channel,
                "reference_size": _clean(self.reference_size),
                "rest": {k: [_clean(x) for x in v] for k, v in self.rest.items()},
                "scale": {k: _clean(v) for k, v in self.scale.items()},
                "fallbacks": list(self.fallbacks),
                "reference": "all utterances" if self.reference_ids is None else
                f"{len(self.reference_ids)} training utterances"}


def _rest_pose(u: Utterance) -> tuple[np.ndarray, bool]:
    """Mean of each channel over the leading silence; (utterance mean, True) if there is none."""
    feat = u.features
    ph = u.alignment.phones if u.alignment else []
    if ph and ph[0].label == SILENCE:
        inside = (feat.times >= ph[0].start) & (feat.times <= ph[0].end)
        vals = feat.values[inside]
        if len(vals) and np.isfinite(vals).any(axis=0).all():
            return np.nanmean(vals, axis=0), False
    with np.errstate(all="ignore"):
        return np.nanmean(feat.values, axis=0), True


def normalise_utterances(utterances: Sequence[Utterance], face_channel: str | None = "chin_y",
                         reference_ids: Sequence[str] | None = None
                         ) -> tuple[list[Utterance], Normalisation]:
    """Copies with each utterance's rest pose subtracted and scaled to a common face size.

    This is the rest-pose protocol: every utterance (a test one too) uses its own leading
    silence. The face size is the rest value of `face_channel` (nose→chin distance for the
    marker channels); each utterance is scaled by reference / its-size, the reference being the
    median size of the `reference_ids` (give the training utterances: no test utterance then
    shapes it; all utterances when None), so values stay in pixels of a typical training face.
    Channels without a face measure (EMA) are only shifted.
    """
    out: list[Utterance] = []
    rests: dict[str, np.ndarray] = {}
    fallbacks: list[str] = []
    chans: tuple[str, ...] = ()
    for u in utterances:
        if u.features is None:
            continue
        chans = chans or u.features.channels
        rest, fb = _rest_pose(u)
        rests[u.recording.id] = rest
        if fb:
            fallbacks.append(u.recording.id)
    use_face = face_channel if face_channel and face_channel in chans else None
    sizes = {}
    if use_face:
        ci = chans.index(use_face)
        sizes = {k: abs(float(r[ci])) for k, r in rests.items()
                 if np.isfinite(r[ci]) and r[ci] != 0}
    ref_sizes = [v for k, v in sizes.items() if reference_ids is None or k in set(reference_ids)]
    ref = float(np.median(ref_sizes)) if ref_sizes else 1.0
    scale: dict[str, float] = {}
    for u in utterances:
        uid = u.recording.id
        if u.features is None:
            out.append(u)
            continue
        f = ref / sizes[uid] if uid in sizes else 1.0
        scale[uid] = f
        feat = u.features
        idx = [feat.channels.index(c) for c in chans if c in feat.channels]
        rest = rests[uid]
        vals = (feat.values[:, idx] - rest[None, :len(idx)]) * f
        nf = FeatureTrack(tuple(chans), feat.times.copy(), vals)
        out.append(Utterance(u.recording, u.alignment, u.markers, nf))
    info = Normalisation(tuple(chans), {k: [float(x) for x in v] for k, v in rests.items()},
                         scale, use_face, ref, fallbacks,
                         None if reference_ids is None else sorted(reference_ids))
    return out, info
