"""The context-window frame model: all channels at any instant from the phones around it.

Each instant t is described by the attributes of the phone active at t+o for o from -200 to
+200 ms (40 ms steps) and by its position in, and the duration of, its phone
(core.models.context). One multi-output forest maps that to the channel values; it is trained
on the measured frames. A phone the training data never held is predicted from its
attributes (`unseen` says which).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np

from ..errors import BadInput
from ..jobs import Job
from ..model import FeatureTrack, Interval, Utterance
from .base import frame_values, inventory_key, training_record
from .context import WINDOW_OFFSETS, window_features, window_names, window_width
from .files import Fields
from .forest import Forest
from .forest_model import ForestModel
from .params import EnsembleParams
from ..synthesis import DEFAULT_BETA

PREDICT_RATE = 200.0
"""Highest rate (Hz) the forest is evaluated at; denser requests are interpolated linearly
(the training frames are 25-100 Hz, so nothing finer exists to learn)."""


def make_forest(params: EnsembleParams):
    """The scikit-learn forest the params describe (one core)."""
    from sklearn.ensemble import ExtraTreesRegressor, RandomForestRegressor
    cls = ExtraTreesRegressor if params.forest == "extra" else RandomForestRegressor
    return cls(n_estimators=int(params.n_estimators), min_samples_leaf=int(params.min_occupancy),
               max_features=float(params.max_features), random_state=int(params.seed), n_jobs=1)


def utterance_frames(u: Utterance, chans: Sequence[str], rate: float = 0.0
                     ) -> tuple[np.ndarray, np.ndarray] | None:
    """(times, values (T, C)) of the measured frames inside the phones, NaN rows dropped; with
    `rate` > 0, instants at that rate interpolated between measured frames (never over a gap)."""
    if u.alignment is None or u.features is None or not u.alignment.phones:
        return None
    f = u.features
    missing = [c for c in chans if c not in f.channels]
    if missing:
        raise BadInput(f"features lack channel(s) {missing}", file=u.recording.id)
    ph = u.alignment.phones
    idx = [f.channels.index(c) for c in chans]
    keep = (f.times >= ph[0].start - 1e-9) & (f.times <= ph[-1].end + 1e-9)
    t, v = f.times[keep], f.values[keep][:, idx]
    if rate > 0 and len(t) > 1:
        from ..evaluation import grid_times, interp_no_fill
        g = grid_times(float(t[0]), float(t[-1]), 1.0 / rate)
        t, v = g, interp_no_fill(FeatureTrack(tuple(chans), f.times, f.values[:, idx]), g)
    ok = np.isfinite(v).all(axis=1)
    if not ok.any():
        return None
    return t[ok], v[ok]


def utterance_offsets(per_utt: list[np.ndarray], normalise: str) -> tuple[list[np.ndarray],
                                                                             np.ndarray]:
    """Per-utterance offsets to remove (their channel means) and the one to add back."""
    C = per_utt[0].shape[1] if per_utt else 0
    if normalise in ("none", "utterance-residual"):     # the residual one: in fit_with_gain
        return [np.zeros(C) for _ in per_utt], np.zeros(C)
    means = [v.mean(axis=0) for v in per_utt]
    return means, np.mean(means, axis=0)


@dataclass
class WindowModel(ForestModel):
    """A trained context-window forest (algorithm "window"); offset, centre and gain are (C,)."""

    offsets: tuple[float, ...] = WINDOW_OFFSETS
    seen: tuple[str, ...] = ()               # phone labels in the training data

    def feature_names(self):
        """Features by offset (or "timing") and attribute."""
        return window_names(self.offsets)

    def predict_times(self, phones: Sequence[Interval], times: np.ndarray) -> np.ndarray:
        """(T, C) channel values at the instants."""
        X = window_features(list(phones), times, self.offsets)
        f = self.forest.predict(X)
        return self.centre + self.gain * (f - self.centre) + self.offset[None, :]

    def synthesise_track(self, phones: Sequence[Interval], rate: float = 25.0,
                         beta: float = DEFAULT_BETA, times: np.ndarray | None = None) -> FeatureTrack:
        """The track at `rate` Hz (or at `times`); β is unused (no blend: frames are direct)."""
        from ..synthesis import _check_phones, _grid
        phones = list(phones)
        _check_phones(phones)
        t = _grid(phones, rate) if times is None else np.asarray(times, dtype=np.float64).ravel()
        if len(t) < 2:
            return FeatureTrack(self.channels, t, self.predict_times(phones, t))
        span = float(t[-1] - t[0])
        if len(t) <= span * PREDICT_RATE + 2 or not (np.diff(t) >= 0).all():
            return FeatureTrack(self.channels, t, self.predict_times(phones, t))
        n = int(math.ceil(span * PREDICT_RATE)) + 1
        coarse = np.linspace(t[0], t[-1], n)
        v = self.predict_times(phones, coarse)
        out = np.stack([np.interp(t, coarse, v[:, c]) for c in range(v.shape[1])], axis=1)
        return FeatureTrack(self.channels, t, out)

    # ---- file ---------------------------------------------------------------------------

    def to_file(self) -> tuple[dict, dict[str, np.ndarray]]:
        h = self.header()
        h.update(kind="window", offsets=list(self.offsets), seen=list(self.seen),
                 inventory=inventory_key(), n_features=self.forest.n_features)
        return h, self.forest_arrays()

    @classmethod
    def from_file(cls, header: dict, arrays: dict, file: str | None) -> "WindowModel":
        h = Fields(header, file)
        common = cls.read_common(h, EnsembleParams, "window")
        offs = h.get("offsets", list)
        if not offs or not all(isinstance(o, (int, float)) and not isinstance(o, bool)
                               and abs(o) <= 5 for o in offs):
            h.fail("offsets", "expected a list of time offsets in seconds")
        if h.get("inventory", list) != inventory_key():
            h.fail("inventory", "the model was made with another phone inventory")
        n_feat = window_width(len(offs))
        if h.get("n_features", int) != n_feat:
            h.fail("n_features", f"expected {n_feat} features for {len(offs)} offsets")
        C = len(common["channels"])
        forest = Forest.from_arrays(arrays, "forest.", n_feat, C, file)
        vec = {k: vector(arrays, k, C, h) for k in ("offset", "centre", "gain")}
        return cls(**common, forest=forest, **vec,
                   offsets=tuple(float(o) for o in offs), seen=h.strings("seen"))


def vector(arrays: dict, key: str, n: int, h: Fields) -> np.ndarray:
    """A checked (n,) finite float array of a model file."""
    a = arrays.get(key)
    if a is None or a.shape != (n,) or a.dtype.kind != "f" or not np.isfinite(a).all():
        h.fail(key, f"missing or malformed {key} array (expected {n} numbers)")
    return a.astype(np.float64)


def fit_with_gain(params: EnsembleParams, Xs: list[np.ndarray], ys: list[np.ndarray],
                  n_channels: int, job: Job, what: str, keep: dict | None = None,
                  occupancies: Sequence[int] = ()):
    """(fitted forest, centre, gain, offset (C,)): the gain measured on held-out halves
    (core.models.gain); with normalise "utterance-residual" each training utterance's
    unexplained offset (from the same held-out predictions) is removed from its targets first,
    and `offset` (their mean) is to be added back. `keep`, when given, receives the two
    half forests as "halves": [(indices of the utterances each predicts, Forest)].

    With `occupancies`, each of these leaf sizes (and params.min_occupancy) is tried on the
    halves and the one of the lowest held-out mean squared error is fitted; `keep` then also
    receives "occupancy" (the chosen one) and "held_out_mse" ({occupancy: error})."""
    from .gain import gains, held_out_parts, residual_offsets
    ys0 = [y.reshape(len(y), -1) for y in ys]
    residual = params.normalise == "utterance-residual"
    tries = [int(params.min_occupancy)] + [int(o) for o in occupancies
                                           if int(o) != int(params.min_occupancy)]

    def on_halves(p: EnsembleParams):
        ys_, y_ = ys0, np.vstack(ys0)
        centre, g, offset = y_.mean(axis=0), np.ones(y_.shape[1]), np.zeros(n_channels)
        models: list = []
        parts = held_out_parts(lambda a, b: make_forest(p).fit(a, b), Xs, ys_, models)
        mse = float("inf")
        if parts is not None:
            if residual:
                offs = residual_offsets(parts, ys_, n_channels)
                offset = np.mean(offs, axis=0)
                per = y_.shape[1] // n_channels
                ys_ = [v - np.repeat(o - offset, per)[None, :] for v, o in zip(ys_, offs)]
                y_ = np.vstack(ys_)
            P = np.vstack(parts)
            if p.articulation != "none":
                centre, g = gains(P, y_, n_channels, p.articulation)
            mse = float(np.mean((centre + g * (P - centre) - y_) ** 2))
        return {"params": p, "models": models, "ys": ys_, "y": y_, "centre": centre, "g": g,
                "offset": offset, "mse": mse}

    need = params.articulation != "none" or residual or keep is not None or len(tries) > 1
    if need:
        done = []
        for k, occ in enumerate(tries):
            job.step(1, 3, f"{what}: held-out predictions on halves of the training utterances"
                     + (f" (occupancy {occ})" if len(tries) > 1 else ""))
            done.append(on_halves(replace(params, min_occupancy=occ)))
        best = min(done, key=lambda d: d["mse"])     # ties: the first (params' own) wins
        if keep is not None:
            keep["halves"] = [(idx, Forest.from_sklearn(m)) for idx, m in best["models"]]
            if len(tries) > 1:
                keep["occupancy"] = int(best["params"].min_occupancy)
                keep["held_out_mse"] = {int(d["params"].min_occupancy): d["mse"] for d in done}
    else:
        y0 = np.vstack(ys0)
        best = {"params": params, "y": y0, "centre": y0.mean(axis=0),
                "g": np.ones(y0.shape[1]), "offset": np.zeros(n_channels)}
    p, y = best["params"], best["y"]
    job.step(2, 3, f"{what}: fitting {p.n_estimators} trees on {len(y)} rows")
    est = make_forest(p).fit(np.vstack(Xs), y)
    return Forest.from_sklearn(est), best["centre"], best["g"], best["offset"]


def train_window(utterances: Sequence[Utterance], params: EnsembleParams,
                 channels: Sequence[str] | None = None, job: Job | None = None,
                 database_version=None, keep: dict | None = None,
                 occupancies: Sequence[int] = ()) -> WindowModel:
    """Fit the window forest on the measured frames of the utterances (`keep`, `occupancies`:
    see fit_with_gain; `keep` also receives the utterance ids in their order as "ids"; the
    model records the occupancy chosen and the held-out errors behind the choice)."""
    params = params.validate()
    job = job or Job()
    utts = [u for u in utterances if u.alignment is not None and u.features is not None
            and u.alignment.phones]
    if not utts:
        raise BadInput("no training utterance has both phones and features",
                       hint="check the training list")
    chans = tuple(channels) if channels else tuple(utts[0].features.channels)
    Xs, ys, ids, seen = [], [], [], set()
    for k, u in enumerate(utts):
        job.step(0, 3, f"window: features of {u.recording.id}")
        fr = utterance_frames(u, chans, params.train_rate)
        if fr is None:
            continue
        t, v = fr
        Xs.append(window_features(u.alignment.phones, t))
        ys.append(v)
        ids.append(u.recording.id)
        seen.update(p.label for p in u.alignment.phones)
    if not ys:
        raise BadInput("the training utterances have no measured frames inside their phones")
    remove, offset = utterance_offsets(ys, params.normalise)
    ys = [v - r[None, :] for v, r in zip(ys, remove)]
    if occupancies and keep is None:
        keep = {}
    forest, centre, gain, resid = fit_with_gain(params, Xs, ys, len(chans), job, "window", keep,
                                                occupancies)
    extra = {}
    if keep is not None:
        keep["ids"] = list(ids)
        if "occupancy" in keep:
            params = replace(params, min_occupancy=int(keep["occupancy"]))
            extra["occupancy_on_halves"] = {str(k): round(float(v), 8)
                                            for k, v in keep["held_out_mse"].items()}
    offset = offset + resid
    job.step(3, 3, f"window: {len(chans)}/{len(chans)} channels trained")
    n_rows = sum(len(x) for x in Xs)
    rec = training_record(ids, chans, "frames", frame_values(utts, chans), database_version,
                          n_rows=int(n_rows), **extra)
    return WindowModel("window", params, chans, rec, [], forest, offset, centre, gain,
                       WINDOW_OFFSETS, tuple(sorted(seen)))
