"""What the models workspace computes (no Qt): split, train + test, evaluate, DB summary, provenance.

The job functions run in the worker thread and only read the project; their results are applied
on the GUI thread (a trained model through an undoable command).
"""
from __future__ import annotations

import hashlib
import time
import warnings
from dataclasses import dataclass, field
from datetime import datetime, timezone
from typing import Literal, Sequence

from core.errors import BadInput
from core.evaluation import evaluate
from core.jobs import Job
from core.trees import TreeParams, TreeWarning, train

Subset = Literal["test", "train", "all"]
SUBSETS: tuple[tuple[Subset, str], ...] = (("test", "held-out list"), ("train", "training list"),
                                          ("all", "all utterances"))


@dataclass
class TrainSettings:
    """Everything a training run needs besides the data; stored with the model."""

    algorithm: str = "md-cart"
    params: TreeParams = field(default_factory=TreeParams)
    test_fraction: float = 0.1
    split_seed: int = 0
    beta: float = 0.5


@dataclass
class TrainResult:
    """A trained model, ready to be stored: its JSON text and its metadata (settings, scores)."""

    name: str
    model_json: str
    meta: dict
    model: object = None             # the core.trees.Model itself (saves parsing it again)


def sub_job(job: Job, lo: float, hi: float, label: str = "") -> Job:
    """A Job whose progress maps onto [lo, hi] of `job`'s (0..1000), sharing its cancel event."""
    def progress(done: int, total: int, msg: str) -> None:
        frac = lo + (hi - lo) * (done / total if total else 0.0)
        job.step(int(frac * 1000), 1000, f"{label}{msg}" if msg else label)
    return Job(progress=progress, cancel_event=job.cancel_event)


def split_ids(ids: Sequence[str], test_fraction: float = 0.1, seed: int = 0
              ) -> tuple[list[str], list[str]]:
    """(training ids, held-out ids): round(fraction·N) ids held out at random from the seed."""
    from core.experiments import make_split
    ids = sorted(set(ids))
    if len(ids) < 2:
        raise BadInput(f"{len(ids)} utterance(s) in the database: need at least 2 to hold one "
                       "out for testing", hint="import more utterances and rebuild the database")
    sp = make_split(ids, test_fraction=test_fraction, n_subsets=1, seed=seed)
    return sp.train, sp.test


def model_sha(model_json: str) -> str:
    """Short fingerprint of a model's JSON (tells a cached evaluation it is still current)."""
    return hashlib.sha1(model_json.encode("utf-8")).hexdigest()[:16]


def _load_utterances(project, ids: Sequence[str], job: Job | None, label: str) -> list:
    out = []
    for k, uid in enumerate(ids):
        if job is not None:
            job.step(k, len(ids), f"{label}{uid}")
        out.append(project.utterance(uid))
    return out


def train_job(project, name: str, settings: TrainSettings, job: Job) -> TrainResult:
    """Train on the training list of the project's database, then score on the held-out list."""
    db = project.load_viseme_db()
    if db is None or len(db) == 0:
        raise BadInput("the project has no viseme database", file=str(project.path),
                       hint="build it first (Build database)")
    train_ids, test_ids = split_ids(db.utterance_ids(), settings.test_fraction,
                                    settings.split_seed)
    sub = db.subset(train_ids)
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", TreeWarning)
        model = train(sub, settings.algorithm, settings.params,
                      job=sub_job(job, 0.0, 0.75, "training: "))
    seconds = time.perf_counter() - t0
    utts = _load_utterances(project, test_ids, sub_job(job, 0.75, 0.8, "loading "), "")
    ev = evaluate(model, utts, beta=settings.beta, label=name,
                  job=sub_job(job, 0.8, 1.0, "testing: "))
    text = model.to_json()
    meta = {
        "algorithm": settings.algorithm, "params": settings.params.as_dict(),
        "split": {"seed": int(settings.split_seed), "test_fraction": float(settings.test_fraction),
                  "train": list(train_ids), "test": list(test_ids)},
        "beta": float(settings.beta), "channels": list(model.channels),
        "n_trivisemes": len(sub), "n_leaves": [int(n) for n in model.n_leaves],
        "train_seconds": round(seconds, 4),
        "trained_at": datetime.now(timezone.utc).isoformat(timespec="milliseconds"),
        "warnings": [str(w.message) for w in caught if issubclass(w.category, TreeWarning)],
        "sha": model_sha(text),
        "test": ev.as_dict(),
    }
    job.step(1000, 1000, "trained and tested")
    return TrainResult(name, text, meta, model)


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

    With `baseline`, the static viseme fitted on the same training list is scored beside it.
    Returns `EvaluationResult.as_dict()` plus "model", "sha", "subset" and "baseline".
    """
    db_ids = []
    if subset == "all":
        db = project.load_viseme_db()
        db_ids = db.utterance_ids() if db is not None else []
    ids = subset_ids(meta, subset, db_ids)
    if not ids:
        raise BadInput(f"model {name!r} has no {dict(SUBSETS)[subset]}",
                       hint="retrain it from this workspace, which stores its split")
    utts = _load_utterances(project, ids, sub_job(job, 0.0, 0.2, "loading "), "")
    beta = float(meta.get("beta", 0.5))
    ev = evaluate(model, utts, beta=beta, label=name, job=sub_job(job, 0.2, 0.7, "scoring: "))
    out = ev.as_dict()
    out.update(model=name, sha=meta.get("sha", ""), subset=subset, baseline=None)
    if baseline:
        from core.baselines import StaticViseme
        train_ids = subset_ids(meta, "train", [])
        tr = _load_utterances(project, train_ids, sub_job(job, 0.7, 0.85, "loading "), "")
        if tr:
            static = StaticViseme.fit(tr, tuple(model.channels))
            bev = evaluate(static, utts, beta=beta, label="static viseme",
                           job=sub_job(job, 0.85, 1.0, "baseline: "))
            out["baseline"] = {"label": "static viseme", "summary": bev.as_dict()["summary"]}
    job.step(1000, 1000, "evaluated")
    return out


def evaluation_key(name: str, subset: Subset) -> str:
    """Name under which an evaluation of model `name` on `subset` is stored."""
    return f"{name} · {subset}"


def database_summary(db, report: dict | None) -> dict:
    """Counts and coverage of the viseme database for the database panel."""
    from core.phonetics import Inventory
    from core.visemes import coverage
    inv = Inventory.default().phones
    cov = coverage(db, inv)
    n_inv = len([p for p in inv if p != "sil"])
    seen = [p for p in cov.phone_counts if p != "sil"]
    unseen = [p for p in cov.unseen_phones if p != "sil"]
    n_left = sum(len(v) for v in cov.unseen_left_contexts.values())
    n_right = sum(len(v) for v in cov.unseen_right_contexts.values())
    centres = len(cov.unseen_left_contexts)
    possible = 2 * centres * len(set(inv))
    rep = report or {}
    rare = sorted((c, p) for p, c in cov.phone_counts.items() if p != "sil")[:5]
    return {
        "n_utterances": len(db.utterance_ids()), "n_trivisemes": len(db),
        "channels": list(db.channels), "n_phones_seen": len(seen), "n_inventory": n_inv,
        "unseen_phones": unseen, "n_triphones": len(cov.triphone_counts),
        "unseen_contexts": n_left + n_right, "possible_contexts": possible,
        "seen_contexts": possible - n_left - n_right,
        "rarest": [(p, c) for c, p in rare],
        "skipped": int(rep.get("skipped_missing_data", 0)) + int(rep.get("skipped_past_end", 0)),
        "without_data": list(rep.get("utterances_without_data", [])),
    }


def parse_triphone(text: str) -> tuple[str, str, str]:
    """'l-c+r' → (l, c, r); a lone phone 'c' → ('sil', c, 'sil')."""
    t = text.strip()
    if "-" in t and "+" in t:
        left, rest = t.split("-", 1)
        centre, right = rest.rsplit("+", 1)
        return left.strip(), centre.strip(), right.strip()
    if not t:
        raise BadInput("type a triphone as l-c+r (e.g. sil-p+a) or a phone")
    return "sil", t, "sil"


def utterance_items(utt_ids: Sequence[str], meta: dict, channel: str) -> list[tuple[str, str]]:
    """(id, label) for the fit view's utterance box: held-out first, with their test RMSE."""
    split = meta.get("split") or {}
    test, train = set(split.get("test", [])), set(split.get("train", []))
    ids = [u for u in utt_ids if u in test] + [u for u in utt_ids if u not in test]
    per = {row.get("id"): row.get("channels", {}).get(channel, {}).get("rmse")
           for row in (meta.get("test") or {}).get("per_utterance", [])}
    items = []
    for u in ids:
        tag = "held-out" if u in test else ("training" if u in train else "")
        rmse = per.get(u)
        extra = f"   RMSE {rmse:.3f}" if isinstance(rmse, (int, float)) else ""
        items.append((u, f"{u}   {tag}{extra}".rstrip()))
    return items
