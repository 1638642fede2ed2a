"""Running many train-and-score tasks: data prepared once, tasks in parallel through joblib.

Results never depend on the job count: every task carries its own seed and its inputs, and the
results come back sorted by task key.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Iterable, Sequence

import numpy as np

from ..baselines import ContextEncoder, RegressionTreeBaseline, StaticViseme
from ..errors import BadInput
from ..evaluation import (GRID_STEP, METRICS, EvaluationResult, collect, evaluate,
                          normalise_utterances, score_utterance)
from ..jobs import Job
from ..model import Utterance, VisemeDB
from ..visemes import build_database
from .pruning import ThresholdView
from .protocol import DEFAULT_EPS_REL, DEFAULT_IMPROVEMENT, DEFAULT_OCCUPANCY, TREE_ALGORITHMS


@dataclass(frozen=True)
class Settings:
    """Tree settings of one run (baselines use min_occupancy as min_samples_leaf, or nothing)."""

    min_occupancy: int = DEFAULT_OCCUPANCY
    min_improvement: float = DEFAULT_IMPROVEMENT
    eps_rel: float = DEFAULT_EPS_REL

    def as_dict(self) -> dict:
        return {"min_occupancy": int(self.min_occupancy),
                "min_improvement": float(self.min_improvement), "eps_rel": float(self.eps_rel)}


@dataclass
class ExperimentData:
    """Everything tasks share, built once: utterances, the full database, the DTR design matrix."""

    channels: tuple[str, ...]
    utterances: dict[str, Utterance]
    db: VisemeDB
    X: np.ndarray                            # (N, F) one-hot context of every db item
    item_utt: np.ndarray                     # (N,) utterance id of every db item
    beta: float = 0.5
    step: float = GRID_STEP
    normalised: bool = False
    normalisation: dict | None = None

    @property
    def ids(self) -> list[str]:
        return sorted(self.utterances)

    def rows(self, ids: Iterable[str]) -> np.ndarray:
        """Indices of the db items of the given utterances, in db order."""
        keep = set(ids)
        return np.flatnonzero(np.fromiter((u in keep for u in self.item_utt), dtype=bool,
                                          count=len(self.item_utt)))

    def subset(self, ids: Iterable[str]) -> VisemeDB:
        return VisemeDB(self.db.channels, [self.db.items[i] for i in self.rows(ids)])


def prepare(utterances: Sequence[Utterance], channels: Sequence[str] | None = None,
            normalise: bool = False, beta: float = 0.5, job: Job | None = None) -> ExperimentData:
    """Keep the utterances with phones and features, (optionally normalise them), build the db."""
    usable = [u for u in utterances if u.alignment is not None and u.features is not None
              and u.alignment.phones]
    if not usable:
        raise BadInput("no utterance has both a phone alignment and a feature track",
                       hint="import TextGrids and features (or markers) first")
    info = None
    if normalise:
        usable, norm = normalise_utterances(usable)
        info = norm.as_dict()
    db, _report = build_database(usable, tuple(channels) if channels else None, job=job)
    if len(db) == 0:
        raise BadInput("the database is empty: no segment had data")
    enc = ContextEncoder()
    X = enc.encode(db.triphones())
    item_utt = np.array([t.utterance for t in db.items], dtype=object)
    return ExperimentData(tuple(db.channels), {u.recording.id: u for u in usable}, db, X,
                          item_utt, beta=beta, normalised=normalise, normalisation=info)


def fit_predictor(data: ExperimentData, algorithm: str, settings: Settings,
                  train_ids: Sequence[str], seed: int):
    """Train one predictor (a tree Model or a baseline) on the given utterances."""
    if not train_ids:
        raise BadInput("the training list is empty")
    if algorithm == "static":
        return StaticViseme.fit([data.utterances[i] for i in train_ids], data.channels)
    rows = data.rows(train_ids)
    db = VisemeDB(data.db.channels, [data.db.items[i] for i in rows])
    if algorithm == "dtr":
        return RegressionTreeBaseline.fit(db, min_samples_leaf=settings.min_occupancy,
                                          random_state=seed, X=data.X[rows])
    if algorithm not in TREE_ALGORITHMS:
        raise BadInput(f"unknown algorithm {algorithm!r}")
    from ..trees import TreeParams, train
    return train(db, algorithm, TreeParams(min_occupancy=int(settings.min_occupancy),
                                           min_improvement=float(settings.min_improvement),
                                           eps_rel=float(settings.eps_rel), seed=int(seed)))


def n_leaves(predictor) -> float:
    """Mean leaves per channel tree (NaN for the static viseme)."""
    if isinstance(predictor, RegressionTreeBaseline):
        return float(np.mean(predictor.n_leaves))
    trees = getattr(predictor, "trees", None)
    if trees:
        return float(np.mean([len(t.leaves) for t in trees]))
    return float("nan")


@dataclass(frozen=True)
class Task:
    """One train-and-score run; `key` sorts results, `tags` go into the result rows."""

    key: tuple
    algorithm: str
    settings: Settings
    train: tuple[str, ...]
    evaluate: tuple[str, ...]
    seed: int
    tags: tuple[tuple[str, object], ...] = ()
    improvements: tuple[float, ...] = ()     # trees: also score these thresholds, by pruning


@dataclass
class TaskResult:
    """Scores of one task: per evaluated utterance and channel, plus training facts."""

    task: Task
    result: EvaluationResult
    n_leaves: float
    train_seconds: float

    def row(self) -> dict:
        """A flat row: tags, settings, sizes, seed, summary metrics."""
        t = self.task
        out = {"algorithm": t.algorithm, **dict(t.tags), **t.settings.as_dict(),
               "n_train": len(t.train), "n_eval": len(self.result.utterances), "seed": t.seed}
        out.update(self.result.summary())
        out["n_leaves"] = self.n_leaves
        out["train_s"] = self.train_seconds
        return out


def run_task(data: ExperimentData, task: Task) -> list[TaskResult]:
    """Train on task.train, score on task.evaluate (and each pruned threshold, if any)."""
    t0 = time.perf_counter()
    pred = fit_predictor(data, task.algorithm, task.settings, list(task.train), task.seed)
    dt = time.perf_counter() - t0
    utts = [data.utterances[i] for i in task.evaluate]
    if not task.improvements or task.algorithm not in TREE_ALGORITHMS:
        res = evaluate(pred, utts, beta=data.beta, step=data.step, label=task.algorithm)
        return [TaskResult(task, res, n_leaves(pred), dt)]
    values = sorted(float(v) for v in task.improvements)
    results = evaluate_thresholds(pred, utts, values, data.beta, data.step, task.algorithm)
    view = ThresholdView(pred, values)
    out = []
    for k, (imp, res) in enumerate(zip(values, results)):
        sub = replace(task, key=task.key + (imp,), improvements=(),
                      settings=replace(task.settings, min_improvement=imp))
        out.append(TaskResult(sub, res, view_leaves(view, k), dt / len(values)))
    return out


class _Cached:
    """A predictor returning one precomputed (N, C, n) array (for the triphones it was made for)."""

    def __init__(self, channels, values: np.ndarray) -> None:
        self.channels, self.values = channels, values

    def predict(self, triphones) -> np.ndarray:
        assert len(triphones) == len(self.values)
        return self.values


def evaluate_thresholds(model, utterances: Sequence[Utterance], thresholds: Sequence[float],
                        beta: float = 0.5, step: float = GRID_STEP, label: str = ""
                        ) -> list[EvaluationResult]:
    """Score a tree Model as if trained at each threshold (one tree walk per utterance)."""
    from ..visemes import triphones as make_triphones
    view = ThresholdView(model, thresholds)
    scored: list[list] = [[] for _ in thresholds]
    for u in utterances:
        uid = u.recording.id
        if u.alignment is None or u.features is None or not u.alignment.phones:
            for lst in scored:
                lst.append((uid, None))
            continue
        tri = [tp.labels for tp in make_triphones(u.alignment.phones)]
        allp = view.predict_all(tri)
        sc = None
        for k, lst in enumerate(scored):
            # a higher threshold often prunes nothing on this utterance's path: same predictions,
            # same scores (the scoring is a pure function of them)
            if sc is None or not np.array_equal(allp[k], allp[k - 1]):
                sc = score_utterance(_Cached(view.channels, allp[k]), u, beta, step)
            lst.append((uid, sc))
    return [collect(view.channels, sc, beta, step, label) for sc in scored]


def view_leaves(view: ThresholdView, k: int) -> float:
    """Mean leaves per channel of the tree the k-th threshold of a view stands for."""
    counts = []
    for (q, yes, no, forced, dd, means, thr) in view._trees:
        n, stack = 0, [0]
        while stack:
            i = stack.pop()
            if q[i] < 0 or (not forced[i] and dd[i] < thr[k]):
                n += 1
            else:
                stack += [int(yes[i]), int(no[i])]
        counts.append(n)
    return float(np.mean(counts))


TASK_WEIGHT = {"ss-cart": 1.3, "km-cart": 1.0, "md-cart": 1.0, "dtr": 0.15, "static": 0.02}
"""Relative training cost of the algorithms at the same size and occupancy (measured)."""


def task_cost(task: Task) -> float:
    """A rough relative cost of a task, for scheduling only: trees of small occupancy have many
    more nodes, and every threshold of a sweep is scored."""
    occ = max(1, int(task.settings.min_occupancy))
    grow = TASK_WEIGHT.get(task.algorithm, 1.0) * len(task.train) * (0.1 + 1.0 / occ ** 0.7)
    return grow + 0.15 * len(task.evaluate) * max(1, len(task.improvements))


def _run_chunk(data: ExperimentData, tasks: list[Task]) -> tuple[int, list[TaskResult]]:
    return len(tasks), [r for t in tasks for r in run_task(data, t)]


def run_tasks(data: ExperimentData, tasks: Sequence[Task], jobs: int = 1,
              job: Job | None = None, label: str = "") -> list[TaskResult]:
    """Run tasks (in parallel with jobs > 1) and return their results sorted by task key."""
    job = job or Job()
    tasks = sorted(tasks, key=lambda t: t.key)
    total = len(tasks)
    results: list[TaskResult] = []
    if jobs is None or jobs <= 1 or total <= 1:
        for k, t in enumerate(tasks):
            job.step(k, total, f"{label} {t.algorithm} {dict(t.tags)}".strip())
            results.extend(run_task(data, t))
    else:
        from joblib import Parallel, delayed
        # longest tasks first, packed greedily into chunks of about equal cost that are handed
        # out longest first, so both workers stay busy to the end; chunks keep the data
        # transfer per call low
        order = sorted(tasks, key=lambda t: (-task_cost(t), t.key))
        n_chunks = min(total, max(jobs * 24, 1))     # a few seconds each: prompt progress/Ctrl-C
        chunks: list[list[Task]] = [[] for _ in range(n_chunks)]
        load = [0.0] * n_chunks
        for t in order:
            i = min(range(n_chunks), key=lambda c: (load[c], c))
            chunks[i].append(t)
            load[i] += task_cost(t)
        chunks = [c for _, c in sorted(zip(load, chunks), key=lambda lc: -lc[0]) if c]
        done = 0
        job.step(0, total, label)
        with Parallel(n_jobs=jobs, return_as="generator_unordered") as par:
            for n_done, part in par(delayed(_run_chunk)(data, c) for c in chunks):
                results.extend(part)
                done += n_done
                job.step(done, total, label)
    job.step(total, total, label)
    return sorted(results, key=lambda r: r.task.key)


def merge(results: Sequence[TaskResult], label: str = "") -> EvaluationResult:
    """Pool the per-utterance scores of several tasks (e.g. all folds of one setting)."""
    if not results:
        raise BadInput("nothing to merge")
    first = results[0].result
    scores = {m: np.concatenate([r.result.scores[m] for r in results], axis=0)
              for m in METRICS + ("n",)}
    ids = [u for r in results for u in r.result.utterances]
    return EvaluationResult(first.channels, ids, scores, beta=first.beta, step=first.step,
                            label=label or first.label)
