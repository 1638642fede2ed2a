"""The blend: the context-window model and the triviseme forest averaged, weighted per channel.

Two different models of the same data make different errors; their weighted mean cuts the
variance that noisy data (automatic landmarks and alignments) puts into each. The weights are
measured on training utterances only: both components already fit a forest on each half of
the training utterances (for the articulation gain, core.models.gain); each training
utterance is synthesised by both half models that did not see it, and per channel the weight
w of the window model is the least-squares one, clipped to [0, 1]:

    w = <a - b, y - b> / <a - b, a - b>   (a: window, b: triviseme forest, y: measured)

over the measured frames of all training utterances. So w = 1 or 0 is the choice of one
component, and whatever lies between is their stack (no test utterance takes part). A mean of
two imperfectly correlated tracks moves less than either; `articulation` can give the mix its
own gain, measured on the same held-out tracks (core.models.gain). Its default, "none", won
the inner CV on training folds (benchmarks/results/models_cv.txt): the half forests are
flatter than the full ones, so a gain measured on them overshoots.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Sequence

import numpy as np

from ..errors import BadInput, ModelError
from ..jobs import Job
from ..model import FeatureTrack, Interval, Utterance, VisemeDB
from .base import ModelBase
from .files import Fields
from .params import BlendParams
from ..synthesis import DEFAULT_BETA

PARTS: tuple[str, ...] = ("window", "trivi-forest")
"""The component families, in the order of the weights (w: window, 1 - w: trivi-forest)."""
WINDOW_OCCUPANCY_FACTOR = 4
"""The window component tries min_occupancy and this many times it on the held-out halves
(real speech with noisy landmarks wants bigger leaves than clean synthetic speech) and keeps
the one of the lower held-out error."""
MIN_FRAMES = 10
"""Fewer held-out frames than this for a channel: equal weights (nothing to measure on)."""


@dataclass
class BlendModel(ModelBase):
    """A trained blend (algorithm "blend"): two component models and the window's weights."""

    window: object = None                    # WindowModel
    trivi: object = None                     # TrivisemeForest
    weight: np.ndarray = field(default_factory=lambda: np.zeros(0))   # (C,) of the window
    centre: np.ndarray = field(default_factory=lambda: np.zeros(0))   # (C,) gain centre
    gain: np.ndarray = field(default_factory=lambda: np.zeros(0))     # (C,) articulation gain

    def unseen(self, phones: Sequence[Interval]) -> list[str]:
        """Labels of phones the training data never held (predicted from their attributes)."""
        return sorted(set(self.window.unseen(phones)) | set(self.trivi.unseen(phones)))

    def synthesise_track(self, phones: Sequence[Interval], rate: float = 25.0,
                         beta: float = DEFAULT_BETA, times: np.ndarray | None = None) -> FeatureTrack:
        """The weighted mean of the two components' tracks (a component of weight 0 is
        skipped), stretched about the centre by the blend's articulation gain."""
        w = self.weight
        first = self.window if (w > 0).any() else self.trivi
        a = first.synthesise_track(phones, rate=rate, beta=beta, times=times)
        if first is self.trivi or (w >= 1).all():
            mix = a.values
        else:
            b = self.trivi.synthesise_track(phones, rate=rate, beta=beta, times=a.times)
            mix = w[None, :] * a.values + (1.0 - w[None, :]) * b.values
        return FeatureTrack(self.channels, a.times,
                            self.centre[None, :] + self.gain[None, :] * (mix - self.centre))

    def importance_groups(self) -> list[tuple[str, float]]:
        """Both components' group shares, scaled by their mean weight."""
        return _merge([(f"window {g}", v) for g, v in self.window.importance_groups()],
                      [(f"trivi {g}", v) for g, v in self.trivi.importance_groups()],
                      float(np.mean(self.weight)), sort=False)

    def importance_attributes(self, top: int = 12) -> list[tuple[str, float]]:
        """The most important single features of both components (weighted), largest first."""
        return _merge([(f"window {n}", v) for n, v in self.window.importance_attributes(top)],
                      [(f"trivi {n}", v) for n, v in self.trivi.importance_attributes(top)],
                      float(np.mean(self.weight)), sort=True)[:top]

    # ---- file ---------------------------------------------------------------------------

    def to_file(self) -> tuple[dict, dict[str, np.ndarray]]:
        h = self.header()
        arrays = {k: np.asarray(getattr(self, k), dtype=np.float64)
                  for k in ("weight", "centre", "gain")}
        parts = {}
        for name, m in zip(PARTS, (self.window, self.trivi)):
            ph, pa = m.to_file()
            parts[name] = ph
            arrays.update({f"{name}.{k}": v for k, v in pa.items()})
        h.update(kind="blend", parts=parts)
        return h, arrays

    @classmethod
    def from_file(cls, header: dict, arrays: dict, file: str | None) -> "BlendModel":
        from .trivi import TrivisemeForest
        from .window import WindowModel, vector
        h = Fields(header, file)
        common = cls.read_common(h, BlendParams, "blend")
        parts = h.sub("parts")
        models = []
        for name, kind in zip(PARTS, (WindowModel, TrivisemeForest)):
            ph = parts.get(name, dict)
            pre = name + "."
            sub = {k[len(pre):]: v for k, v in arrays.items() if k.startswith(pre)}
            m = kind.from_file(ph, sub, file)
            if tuple(m.channels) != tuple(common["channels"]):
                parts.fail(name, "the component predicts other channels than the blend")
            models.append(m)
        vec = {k: vector(arrays, k, len(common["channels"]), h)
               for k in ("weight", "centre", "gain")}
        if ((vec["weight"] < 0) | (vec["weight"] > 1)).any():
            h.fail("weight", "weights must lie in [0, 1]")
        if (vec["gain"] < 0).any():
            h.fail("gain", "gains must not be negative")
        known = set(vec) | {k for k in arrays if k.startswith(tuple(p + "." for p in PARTS))}
        if set(arrays) - known:
            raise ModelError(f"unexpected arrays {sorted(set(arrays) - known)}", file=file)
        return cls(**common, window=models[0], trivi=models[1], **vec)


def _merge(a: list, b: list, wa: float, sort: bool) -> list[tuple[str, float]]:
    out = [(n, wa * v) for n, v in a] + [(n, (1.0 - wa) * v) for n, v in b]
    return sorted(out, key=lambda nv: -nv[1]) if sort else out


def weights(a: Sequence[np.ndarray], b: Sequence[np.ndarray], y: Sequence[np.ndarray]
            ) -> np.ndarray:
    """(C,) least-squares weight of `a` in w·a + (1 - w)·b against y, per channel, in [0, 1]
    (inputs: per-utterance (T, C) arrays; rows with a NaN anywhere are left out)."""
    A, B, Y = (np.vstack(v) for v in (a, b, y))
    ok = np.isfinite(A).all(axis=1) & np.isfinite(B).all(axis=1) & np.isfinite(Y).all(axis=1)
    d, r = A[ok] - B[ok], Y[ok] - B[ok]
    C = A.shape[1]
    w = np.full(C, 0.5)
    if ok.sum() < MIN_FRAMES:
        return w
    dd = (d * d).sum(axis=0)
    for c in range(C):
        if dd[c] > 0:
            w[c] = float(np.clip((d[:, c] * r[:, c]).sum() / dd[c], 0.0, 1.0))
    return w


def _half_model(model, keep: dict, uid: str):
    """The component model with the half forest that did not see utterance `uid` (None when
    there is none)."""
    ids = keep.get("ids") or []
    if uid not in ids or not keep.get("halves"):
        return None
    k = ids.index(uid)
    for idx, forest in keep["halves"]:
        if k in idx:                          # that half forest predicted (never saw) k
            return replace(model, forest=forest)
    return None


def train_blend(utterances: Sequence[Utterance], params: BlendParams, db: VisemeDB,
                channels: Sequence[str] | None = None, job: Job | None = None,
                database_version=None) -> BlendModel:
    """Train both components (their family defaults, this occupancy and seed) and measure the
    weights on their held-out halves."""
    from .registry import family
    from .trivi import train_trivi
    from .window import train_window, utterance_frames
    params = params.validate()
    job = job or Job()
    settings = {"min_occupancy": int(params.min_occupancy), "seed": int(params.seed)}
    if params.n_estimators:
        settings["n_estimators"] = int(params.n_estimators)
    wp = family("window").make_params(**settings)
    tp = family("trivi-forest").make_params(**settings)
    kw, kt = {}, {}
    chans = tuple(db.channels)
    if channels and tuple(channels) != chans:
        raise BadInput("the blend's database must hold exactly the channels asked for",
                       where="channels")
    from .workflow import sub_job
    win = train_window(utterances, wp, chans, sub_job(job, 0.0, 0.6, "blend: "),
                       database_version, keep=kw,
                       occupancies=(WINDOW_OCCUPANCY_FACTOR * int(params.min_occupancy),))
    tri = train_trivi(utterances, tp, db, sub_job(job, 0.6, 0.9, "blend: "), database_version,
                      keep=kt)
    job.step(900, 1000, "blend: measuring the weights on held-out halves")
    a, b, y = [], [], []
    for u in utterances:
        uid = u.recording.id
        hw, ht = _half_model(win, kw, uid), _half_model(tri, kt, uid)
        fr = utterance_frames(u, chans) if hw is not None and ht is not None else None
        if fr is None:
            continue
        t, v = fr
        ph = u.alignment.phones
        a.append(hw.synthesise_track(ph, times=t).values)
        b.append(ht.synthesise_track(ph, times=t).values)
        y.append(v)
    C = len(chans)
    w = weights(a, b, y) if y else np.full(C, 0.5)
    centre, g = np.zeros(C), np.ones(C)
    if y and params.articulation != "none":  # the mix is flatter than either component
        from .gain import gains
        A, B, Y = (np.vstack(v) for v in (a, b, y))
        ok = np.isfinite(A).all(axis=1) & np.isfinite(B).all(axis=1) & np.isfinite(Y).all(axis=1)
        if ok.sum() >= MIN_FRAMES:
            centre, g = gains(w * A[ok] + (1 - w) * B[ok], Y[ok], C, params.articulation)
    job.step(1000, 1000, f"blend: window weights {', '.join(f'{x:.2f}' for x in w)}")
    rec = dict(win.training)
    rec["utterances"] = sorted(set(win.training["utterances"]) | set(tri.training["utterances"]))
    rec["n_trivisemes"] = tri.training.get("n_trivisemes", 0)
    rec["weights_from"] = f"held-out halves of {len(y)} training utterances"
    return BlendModel("blend", params, chans, rec, list(win.warnings) + list(tri.warnings),
                      win, tri, w, centre, g)
