"""Training the thesis's trees (METHOD §4): questions, forced tiers, one grown tree per channel."""
from __future__ import annotations

import warnings
from typing import Literal, Sequence

import numpy as np

from ..errors import BadInput
from ..jobs import Job
from ..model import VisemeDB
from .framework import ALGORITHMS, TreeParams, grow
from .model_io import Model, Node, Tree

Algorithm = Literal["md-cart", "km-cart", "ss-cart"]

FORCED_TIERS: tuple[tuple[str, str, str], ...] = (("C", "attr", "vowel"), ("L", "attr", "vowel"),
                                                  ("R", "attr", "vowel"))
"""The forced first three tiers, in order: is the centre, then the left, then the right a vowel?"""


class TreeWarning(UserWarning):
    """Training finished, but the settings left a tree without any split."""


def train(db: VisemeDB, algorithm: Algorithm, params: TreeParams | None = None,
          job: Job | None = None, channels: Sequence[str] | None = None) -> Model:
    """Train one tree per channel (all of db.channels by default) with the chosen criterion."""
    from ..phonetics import Inventory, Question, answer_matrix, priority_key, question_set
    if algorithm not in ALGORITHMS:
        raise BadInput(f"unknown algorithm {algorithm!r}", where="algorithm",
                       hint=f"choose one of {', '.join(ALGORITHMS)}")
    params = (params or TreeParams()).validate()
    if len(db) == 0:
        raise BadInput("the viseme database is empty: nothing to train on",
                       hint="check the training list and that the utterances have features")
    chans = tuple(db.channels) if channels is None else tuple(channels)
    unknown = [c for c in chans if c not in db.channels]
    if unknown or not chans:
        raise BadInput(f"channel(s) {unknown or '(none)'} not in the database",
                       where="channels", hint=f"the database has {list(db.channels)}")
    job = job or Job()

    questions = list(question_set(Inventory.default()))
    forced = []
    for spec in FORCED_TIERS:
        q = Question(*spec)
        if q not in questions:
            questions.append(q)
        forced.append(questions.index(q))
    answers = np.asarray(answer_matrix(db.triphones(), questions), dtype=bool)
    order = sorted(range(len(questions)),
                   key=lambda i: (priority_key(questions[i]), questions[i].position,
                                  questions[i].kind, questions[i].name))
    rank = np.empty(len(questions), dtype=np.int64)
    rank[order] = np.arange(len(questions))

    grown = []
    notes = []
    for k, ch in enumerate(chans):
        job.step(k, len(chans), f"{algorithm}: training channel {ch}")
        P = db.trajectories(ch)
        if not np.isfinite(P).all():
            raise BadInput(f"channel {ch} has missing (NaN) trajectory points in the database",
                           where=ch, hint="rebuild the database")
        t = grow(P, answers, algorithm, params, rank, tuple(forced))
        if len(t.nodes) == 1:
            msg = (f"{ch}: no split possible with min_occupancy={params.min_occupancy}, "
                   f"min_improvement={params.min_improvement} on {len(db)} trivisemes; "
                   f"the tree is a single leaf")
            notes.append(msg)
            warnings.warn(msg, TreeWarning, stacklevel=2)
        grown.append(t)
    job.step(len(chans), len(chans),
             f"{algorithm}: {len(chans)}/{len(chans)} channels trained")

    used = sorted({n.question for t in grown for n in t.nodes if n.question is not None})
    remap = {q: i for i, q in enumerate(used)}
    items = db.items
    trees = []
    for ch, t in zip(chans, grown):
        nodes = []
        for g in t.nodes:
            if g.is_leaf:
                nodes.append(Node(len(g.members), g.mean, std=g.std,
                                  members=tuple((items[i].utterance, int(items[i].index))
                                                for i in g.members)))
            else:
                nodes.append(Node(len(g.members), g.mean, remap[g.question], g.yes, g.no,
                                  g.forced, g.delta_d, g.score))
        trees.append(Tree(ch, nodes, t.root_deviation, t.threshold, t.eps))
    training = {"n_trivisemes": len(db), "utterances": list(db.utterance_ids())}
    return Model(algorithm, params, chans, tuple(questions[i] for i in used), tuple(trees),
                 training=training, warnings=notes)
