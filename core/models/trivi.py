"""The triviseme forest: dynamic visemes from ±2 phones of context and their durations.

Like the thesis's trees it predicts each phone's 10-point trajectory per channel over its
triphone's segment, and synthesis blends them the same way (core.synthesis.blend); unlike them
it sees two phones each side, the durations, and fits every channel and point at once with a
multi-output forest.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..errors import BadInput
from ..jobs import Job
from ..model import N_POINTS, FeatureTrack, Interval, Utterance, VisemeDB
from .base import db_values, frame_values, inventory_key, training_record
from .context import CONTEXT, context_features, context_names
from .files import Fields
from .forest import Forest
from .forest_model import ForestModel
from .params import EnsembleParams
from .window import fit_with_gain, utterance_frames, utterance_offsets, vector
from ..synthesis import DEFAULT_BETA


@dataclass
class TrivisemeForest(ForestModel):
    """A trained triviseme forest (algorithm "trivi-forest"); offset is (C,), centre and gain
    (C·P,)."""

    context: int = CONTEXT
    n_points: int = N_POINTS
    seen: tuple[str, ...] = ()

    def feature_names(self):
        """Features by context position (or "durations") and attribute."""
        return context_names(self.context)

    def predict_sequence(self, phones: Sequence[Interval]) -> np.ndarray:
        """(K, C, n_points) the viseme of every phone of the sequence."""
        X = context_features(list(phones), self.context)
        C = len(self.channels)
        f = self.forest.predict(X)
        f = self.centre + self.gain * (f - self.centre)
        return f.reshape(len(X), C, self.n_points) + self.offset[None, :, None]

    def synthesise_track(self, phones: Sequence[Interval], rate: float = 25.0,
                         beta: float = DEFAULT_BETA, times: np.ndarray | None = None) -> FeatureTrack:
        """The blended track of the predicted visemes (the trees' synthesis, richer visemes)."""
        from ..synthesis import _check_phones, blend
        phones = list(phones)
        _check_phones(phones)
        return blend(self.predict_sequence(phones), self.channels, phones, rate, beta, times)

    # ---- file ---------------------------------------------------------------------------

    def to_file(self) -> tuple[dict, dict[str, np.ndarray]]:
        h = self.header()
        h.update(kind="trivi-forest", context=int(self.context), n_points=int(self.n_points),
                 seen=list(self.seen), inventory=inventory_key(),
                 n_features=self.forest.n_features)
        return h, self.forest_arrays()

    @classmethod
    def from_file(cls, header: dict, arrays: dict, file: str | None) -> "TrivisemeForest":
        h = Fields(header, file)
        common = cls.read_common(h, EnsembleParams, "trivi-forest")
        ctx = h.get("context", int)
        npts = h.get("n_points", int)
        if not 0 <= ctx <= 8:
            h.fail("context", f"context must be 0..8 phones, got {ctx}")
        if not 2 <= npts <= 1000:
            h.fail("n_points", f"expected 2..1000 points per trajectory, got {npts}")
        if h.get("inventory", list) != inventory_key():
            h.fail("inventory", "the model was made with another phone inventory")
        n_feat = len(context_names(ctx).names)
        if h.get("n_features", int) != n_feat:
            h.fail("n_features", f"expected {n_feat} features for context {ctx}")
        C = len(common["channels"])
        forest = Forest.from_arrays(arrays, "forest.", n_feat, C * npts, file)
        return cls(**common, forest=forest, offset=vector(arrays, "offset", C, h),
                   centre=vector(arrays, "centre", C * npts, h),
                   gain=vector(arrays, "gain", C * npts, h), context=ctx, n_points=npts,
                   seen=h.strings("seen"))


def train_trivi(utterances: Sequence[Utterance], params: EnsembleParams, db: VisemeDB,
                job: Job | None = None, database_version=None, keep: dict | None = None
                ) -> TrivisemeForest:
    """Fit the forest on the database's trivisemes, with the context of their utterances
    (`keep`: see core.models.window.fit_with_gain; it also receives the ids as "ids")."""
    params = params.validate()
    job = job or Job()
    if len(db) == 0:
        raise BadInput("the viseme database is empty: nothing to train on",
                       hint="check the training list and that the utterances have features")
    chans = tuple(db.channels)
    by_id = {u.recording.id: u for u in utterances if u.alignment is not None}
    items: dict[str, list] = {}
    for t in db.items:
        items.setdefault(t.utterance, []).append(t)
    Xs, ys, ids, seen, frames = [], [], [], set(), []
    for k, (uid, its) in enumerate(items.items()):
        job.step(0, 3, f"trivi-forest: context of {uid}")
        u = by_id.get(uid)
        if u is None:
            raise BadInput(f"utterance {uid!r} of the database is not among the training "
                           "utterances (its phones give the context)", where=uid)
        phones = u.alignment.phones
        X = context_features(phones)
        rows = [t.index for t in its]
        if max(rows) >= len(phones):
            raise BadInput(f"the database does not match utterance {uid!r}'s alignment",
                           where=uid, hint="rebuild the database")
        Xs.append(X[rows])
        ys.append(np.stack([t.traj for t in its]))             # (n, C, P)
        fr = utterance_frames(u, chans)
        frames.append(fr[1] if fr is not None else ys[-1].mean(axis=2))
        ids.append(uid)
        seen.update(p.label for p in phones)
    remove, offset = utterance_offsets(frames, params.normalise)
    ys = [(v - r[None, :, None]).reshape(len(v), -1) for v, r in zip(ys, remove)]
    C, P = len(chans), db.items[0].traj.shape[1]
    n = sum(len(x) for x in Xs)
    forest, centre, gain, resid = fit_with_gain(params, Xs, ys, C, job, "trivi-forest", keep)
    if keep is not None:
        keep["ids"] = list(ids)
    offset = offset + resid
    job.step(3, 3, f"trivi-forest: {C}/{C} channels trained")
    have = [by_id[i] for i in ids]
    vals = frame_values(have, chans)
    rec = training_record(ids, chans, "frames" if len(vals) else "database",
                          vals if len(vals) else db_values(db), database_version,
                          n_trivisemes=int(n))
    return TrivisemeForest("trivi-forest", params, chans, rec, [], forest, offset, centre, gain,
                           CONTEXT, P, tuple(sorted(seen)))
