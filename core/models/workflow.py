"""Train-and-test and evaluation runs on a project, shared by the GUI's Models workspace and the
CLI (no Qt): the split, training through `train_model`, scoring, the stored metadata.

Job functions only read the project; the caller stores the result (the GUI through an undoable
command).
"""
from __future__ import annotations

import hashlib
import time
import warnings
from dataclasses import dataclass, field
from datetime import datetime, timezone
from typing import Literal, Sequence

from ..errors import BadInput
from ..evaluation import evaluate
from ..jobs import Job
from ..staleness import stamp_model_meta
from ..synthesis import DEFAULT_BETA
from ..trees import TreeWarning
from . import family, model_metadata, model_text, resolve, train_model

Subset = Literal["test", "train", "all"]
SUBSETS: tuple[tuple[Subset, str], ...] = (("test", "held-out list"), ("train", "training list"),
                                          ("all", "all utterances"))


@dataclass
class TrainSettings:
    """Everything a training run needs besides the data; stored with the model."""

    algorithm: str = "best"
    params: object = None                    # the family's params (None: its defaults)
    test_fraction: float = 0.1
    split_seed: int = 0
    beta: float = DEFAULT_BETA


@dataclass
class TrainResult:
    """A trained model, ready to be stored: its text and its metadata (settings, scores)."""

    name: str
    model_json: str
    meta: dict
    model: object = None             # the model itself (saves parsing it again)
    warnings: list[str] = field(default_factory=list)


def sub_job(job: Job, lo: float, hi: float, label: str = "") -> Job:
    """A Job whose progress maps onto [lo, hi] of `job`'s (0..1000), sharing its cancel event."""
    def progress(done: int, total: int, msg: str) -> None:
        frac = lo + (hi - lo) * (done / total if total else 0.0)
        job.step(int(frac * 1000), 1000, f"{label}{msg}" if msg else label)
    return Job(progress=progress, cancel_event=job.cancel_event)


def split_ids(ids: Sequence[str], test_fraction: float = 0.1, seed: int = 0,
              groups: dict[str, str] | None = None) -> tuple[list[str], list[str]]:
    """(training ids, held-out ids): round(fraction·N) ids held out at random from the seed,
    repeated sentences (`groups`, see core.experiments.repeat_groups) kept on one side."""
    from ..experiments import make_split
    ids = sorted(set(ids))
    if len(ids) < 2:
        raise BadInput(f"{len(ids)} utterance(s) in the database: need at least 2 to hold one "
                       "out for testing", hint="import more utterances and rebuild the database")
    sp = make_split(ids, test_fraction=test_fraction, n_subsets=1, seed=seed, groups=groups)
    return sp.train, sp.test


def project_groups(project) -> dict[str, str]:
    """Repeat groups of a project's recordings (from their transcripts)."""
    from ..experiments.protocol import sentence_key
    out = {}
    for r in project.recordings():
        key = sentence_key(r.transcript or "")
        out[r.id] = f"text:{key}" if key else f"id:{r.id}"
    return out


def model_sha(model_json: str) -> str:
    """Short fingerprint of a model's text (tells a cached evaluation it is still current)."""
    return hashlib.sha1(model_json.encode("utf-8")).hexdigest()[:16]


def load_utterances(project, ids: Sequence[str], job: Job | None, label: str = "") -> list:
    """The project's utterances of the ids, in order."""
    out = []
    for k, uid in enumerate(ids):
        if job is not None:
            job.step(k, len(ids), f"{label}{uid}")
        out.append(project.utterance(uid))
    return out


def train_job(project, name: str, settings: TrainSettings, job: Job) -> TrainResult:
    """Train on the training list of the project's database, then score on the held-out list."""
    alg = resolve(settings.algorithm)
    params = settings.params if settings.params is not None else family(alg).make_params()
    db, db_version = project.load_viseme_db_versioned()
    if db is None or len(db) == 0:
        raise BadInput("the project has no viseme database", file=str(project.path),
                       hint="build it first (Build database)")
    train_ids, test_ids = split_ids(db.utterance_ids(), settings.test_fraction,
                                    settings.split_seed, project_groups(project))
    sub = db.subset(train_ids)
    utts = load_utterances(project, train_ids, sub_job(job, 0.0, 0.05, "loading "))
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", TreeWarning)
        model = train_model(alg, utts, params, db=sub, job=sub_job(job, 0.05, 0.75, ""),
                            database_version=db_version)
    seconds = time.perf_counter() - t0
    tests = load_utterances(project, test_ids, sub_job(job, 0.75, 0.8, "loading "))
    ev = evaluate(model, tests, beta=settings.beta, label=name,
                  job=sub_job(job, 0.8, 1.0, "testing: "))
    text = model_text(model)
    md = model_metadata(model)
    notes = [str(w.message) for w in caught if issubclass(w.category, TreeWarning)]
    meta = {
        "algorithm": alg, "label": md["label"], "requested": settings.algorithm,
        "params": md["params"],
        "split": {"seed": int(settings.split_seed), "test_fraction": float(settings.test_fraction),
                  "train": list(train_ids), "test": list(test_ids), "repeat_safe": True},
        "beta": float(settings.beta), "channels": list(model.channels),
        "n_trivisemes": len(sub), "n_leaves": [int(n) for n in _leaves(model)],
        "train_seconds": round(seconds, 4),
        "trained_at": datetime.now(timezone.utc).isoformat(timespec="milliseconds"),
        "warnings": notes, "sha": model_sha(text), "protocol": "thesis",
        "test": ev.as_dict(),
    }
    meta = stamp_model_meta(meta, db_version)       # so a later edit of the data marks it stale
    job.step(1000, 1000, "trained and tested")
    return TrainResult(name, text, meta, model, notes)


def _leaves(model) -> list[int]:
    n = getattr(model, "n_leaves", None)
    if n is not None:
        return list(n)
    forest = getattr(model, "forest", None)
    return [int((forest.left == -1).sum())] if forest is not None else []


def subset_ids(meta: dict, subset: Subset, all_ids: Sequence[str]) -> list[str]:
    """The utterance ids of a model's held-out list, training list or all of the database."""
    split = meta.get("split") or {}
    if subset == "test":
        return list(split.get("test", []))
    if subset == "train":
        return list(split.get("train", []))
    return sorted(all_ids)


def evaluate_job(project, name: str, model, meta: dict, subset: Subset, job: Job,
                 baseline: bool = True) -> dict:
    """Score `model` on one of its lists (RMSE, offset-removed RMSE, R², r, UAI per channel).

    With `baseline`, the static viseme and DecisionTreeRegressor fitted on the same training
    list are scored beside it. Scores of training utterances are marked `seen_in_training`.
    Returns `EvaluationResult.as_dict()` plus "model", "sha", "subset", "baseline(s)".
    """
    db = None
    db_ids: list[str] = []
    if subset == "all" or baseline:
        db = project.load_viseme_db()
        db_ids = db.utterance_ids() if db is not None else []
    ids = subset_ids(meta, subset, db_ids)
    if not ids:
        raise BadInput(f"model {name!r} has no {dict(SUBSETS)[subset]}",
                       hint="retrain it from this workspace, which stores its split")
    utts = load_utterances(project, ids, sub_job(job, 0.0, 0.2, "loading "))
    beta = float(meta.get("beta", DEFAULT_BETA))
    ev = evaluate(model, utts, beta=beta, label=name, job=sub_job(job, 0.2, 0.7, "scoring: "))
    out = ev.as_dict()
    trained = set((getattr(model, "training", None) or {}).get("utterances", []) or
                  subset_ids(meta, "train", []))
    seen = sorted(set(ev.utterances) & trained)
    out.update(model=name, sha=meta.get("sha", ""), subset=subset, baseline=None,
               baselines=[], seen_in_training=seen, protocol="thesis")
    if baseline:
        from ..baselines import RegressionTreeBaseline, StaticViseme
        train_ids = subset_ids(meta, "train", [])
        tr = load_utterances(project, train_ids, sub_job(job, 0.7, 0.8, "loading "))
        if tr:
            static = StaticViseme.fit(tr, tuple(model.channels))
            bev = evaluate(static, utts, beta=beta, label="static viseme",
                           job=sub_job(job, 0.8, 0.9, "baseline: "))
            out["baseline"] = {"label": "static viseme", "summary": bev.as_dict()["summary"]}
            out["baselines"].append(out["baseline"])
            if db is not None and len(db.subset(train_ids)):
                sub = db.subset(train_ids)
                chans = [c for c in model.channels if c in sub.channels]
                if chans == list(model.channels) and tuple(sub.channels) == tuple(chans):
                    dtr = RegressionTreeBaseline.fit(sub)
                    dev = evaluate(dtr, utts, beta=beta, label="DecisionTreeRegressor",
                                   job=sub_job(job, 0.9, 1.0, "baseline: "))
                    out["baselines"].append({"label": "DecisionTreeRegressor",
                                             "summary": dev.as_dict()["summary"]})
    job.step(1000, 1000, "evaluated")
    return out


def evaluation_key(name: str, subset: Subset) -> str:
    """Name under which an evaluation of model `name` on `subset` is stored."""
    return f"{name} · {subset}"
