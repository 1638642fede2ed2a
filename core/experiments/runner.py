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
from ..synthesis import DEFAULT_BETA
from ..visemes import build_database
from .pruning import ThresholdView
from ..trees import TreeParams
from .protocol import DEFAULT_EPS_REL, DEFAULT_IMPROVEMENT, DEFAULT_OCCUPANCY, TREE_ALGORITHMS


Settings = TreeParams
"""The settings of one run are the trees' TreeParams (one source of truth); other families read
what they have of it (min_occupancy) through core.models.make_params. Its seed is unused here:
every task carries its own."""


def settings_dict(s: TreeParams) -> dict:
    """The settings columns of a result row (the task's seed is recorded on its own)."""
    d = s.as_dict()
    d.pop("seed", None)
    return d


def default_settings(algorithm: str, eps_rel: float = DEFAULT_EPS_REL) -> TreeParams:
    """The default settings of a family (its own default occupancy for the non-thesis ones)."""
    from ..models import family
    occ = family(algorithm).make_params().as_dict().get("min_occupancy", DEFAULT_OCCUPANCY)
    return TreeParams(int(occ), DEFAULT_IMPROVEMENT, float(eps_rel))


@dataclass
class ExperimentData:
    """Everything tasks share, built once: utterances, the full database, the DTR design matrix."""

    channels: tuple[str, ...]
    utterances: dict[str, Utterance]
    db: VisemeDB
    X: np.ndarray                            # (N, F) one-hot context of every db item
    item_utt: np.ndarray                     # (N,) utterance id of every db item
    beta: float = DEFAULT_BETA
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
            normalise: bool = False, beta: float = DEFAULT_BETA, job: Job | None = None,
            reference_ids: Sequence[str] | None = None) -> ExperimentData:
    """Keep the utterances with phones and features, (optionally normalise them), build the db.

    Normalising is the rest-pose protocol: each utterance's own leading-silence rest pose is
    removed, and the face-size reference is the median of the `reference_ids` (the training
    utterances; all when None).
    """
    usable = [u for u in utterances if u.alignment is not None and u.features is not None
              and u.alignment.phones]
    if not usable:
        raise BadInput("no utterance has both a phone alignment and a feature track",
                       hint="import TextGrids and features (or markers) first")
    info = None
    if normalise:
        usable, norm = normalise_utterances(usable, reference_ids=reference_ids)
        info = norm.as_dict()
    db, _report = build_database(usable, tuple(channels) if channels else None, job=job)
    if len(db) == 0:
        raise BadInput("the database is empty: no segment had data")
    enc = ContextEncoder()
    X = enc.encode(db.triphones())
    item_utt = np.array([t.utterance for t in db.items], dtype=object)
    return ExperimentData(tuple(db.channels), {u.recording.id: u for u in usable}, db, X,
                          item_utt, beta=beta, normalised=normalise, normalisation=info)


def fit_predictor(data: ExperimentData, algorithm: str, settings: TreeParams,
                  train_ids: Sequence[str], seed: int, extra: dict | None = None):
    """Train one predictor (any family of core.models) on the given utterances; `extra` holds
    family settings beyond the trees' (e.g. a forest's n_estimators)."""
    from ..models import FAMILIES, THESIS, make_params, train_model
    if not train_ids:
        raise BadInput("the training list is empty")
    if algorithm == "static":
        return StaticViseme.fit([data.utterances[i] for i in train_ids], data.channels)
    rows = data.rows(train_ids)
    db = VisemeDB(data.db.channels, [data.db.items[i] for i in rows])
    if algorithm == "dtr":
        return RegressionTreeBaseline.fit(db, min_samples_leaf=settings.min_occupancy,
                                          random_state=seed, X=data.X[rows])
    if algorithm in THESIS:
        from ..trees import train
        return train(db, algorithm, replace(settings, seed=int(seed)))
    if algorithm not in FAMILIES:
        raise BadInput(f"unknown algorithm {algorithm!r}")
    params = make_params(algorithm, **{**(extra or {}),
                                       "min_occupancy": int(settings.min_occupancy),
                                       "seed": int(seed)})
    return train_model(algorithm, [data.utterances[i] for i in train_ids], params, db=db)


def n_leaves(predictor) -> float:
    """Mean leaves per channel tree (NaN for the static viseme)."""
    if isinstance(predictor, RegressionTreeBaseline):
        return float(np.mean(predictor.n_leaves))
    trees = getattr(predictor, "trees", None)
    if trees:
        return float(np.mean([len(t.leaves) for t in trees]))
    forest = getattr(predictor, "forest", None)
    if forest is not None:                   # leaves per tree of the forest
        return float((forest.left == -1).sum()) / forest.n_trees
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
    extra: tuple[tuple[str, object], ...] = ()   # family settings beyond TreeParams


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
        out = {"algorithm": t.algorithm, **dict(t.tags), **settings_dict(t.settings),
               "n_train": len(t.train), "n_eval": len(self.result.utterances), "seed": t.seed}
        out.update(self.result.summary())
        out["n_leaves"] = self.n_leaves
        out["train_s"] = self.train_seconds
        return out


def run_task(data: ExperimentData, task: Task) -> list[TaskResult]:
    """Train on task.train, score on task.evaluate (and each pruned threshold, if any)."""
    return label_results(task, _run_raw(data, task))


def _run_raw(data: ExperimentData, task: Task) -> list[tuple[EvaluationResult, float, float]]:
    """(scores, mean leaves, training seconds) of a task, one per threshold it scores."""
    t0 = time.perf_counter()
    pred = fit_predictor(data, task.algorithm, task.settings, list(task.train), task.seed,
                         dict(task.extra))
    dt = time.perf_counter() - t0
    utts = [data.utterances[i] for i in task.evaluate]
    if not task.improvements or task.algorithm not in TREE_ALGORITHMS:
        res = evaluate(pred, utts, beta=data.beta, step=data.step, label=task.algorithm)
        return [(res, n_leaves(pred), dt)]
    values = sorted(float(v) for v in task.improvements)
    results = evaluate_thresholds(pred, utts, values, data.beta, data.step, task.algorithm)
    view = ThresholdView(pred, values)
    return [(res, view_leaves(view, k), dt / len(values)) for k, res in enumerate(results)]


def label_results(task: Task, raw: Sequence[tuple[EvaluationResult, float, float]]
                  ) -> list[TaskResult]:
    """The TaskResults of a task from its raw scores (one per threshold of a tree sweep)."""
    if not task.improvements or task.algorithm not in TREE_ALGORITHMS:
        res, leaves, dt = raw[0]
        return [TaskResult(task, res, leaves, dt)]
    values = sorted(float(v) for v in task.improvements)
    out = []
    for imp, (res, leaves, dt) in zip(values, raw):
        sub = replace(task, key=task.key + (imp,), improvements=(),
                      settings=replace(task.settings, min_improvement=imp))
        out.append(TaskResult(sub, res, leaves, dt))
    return out


def task_identity(task: Task) -> tuple:
    """What a task's scores depend on (its data aside): not its key nor its tags. Families
    other than the thesis's trees read only the occupancy of the settings."""
    trees = task.algorithm in TREE_ALGORITHMS
    settings = task.settings if trees else \
        (None if task.algorithm == "static" else int(task.settings.min_occupancy))
    imps = tuple(sorted(float(v) for v in task.improvements)) if trees else ()
    return (task.algorithm, settings, tuple(task.train), tuple(task.evaluate), int(task.seed),
            imps, tuple(task.extra))


class TaskCache:
    """Scores of the tasks a suite has run, by data set and `task_identity`: a task that
    trains the same family with the same settings and seed on the same utterances and scores
    the same ones (e.g. the final table's tuned row when tuning kept the default, or a task
    run ahead in a shared batch) is answered from here instead of being trained again."""

    def __init__(self) -> None:
        self._raw: dict[tuple, list] = {}
        self.hits = 0

    @staticmethod
    def _key(data: ExperimentData, task: Task) -> tuple:
        return (id(data),) + task_identity(task)

    def get(self, data: ExperimentData, task: Task) -> list[TaskResult] | None:
        raw = self._raw.get(self._key(data, task))
        return None if raw is None else label_results(task, raw)

    def has(self, data: ExperimentData, task: Task) -> bool:
        return self._key(data, task) in self._raw

    def put(self, data: ExperimentData, task: Task, raw: list) -> None:
        self._raw[self._key(data, task)] = raw


class _Cached:
    """A predictor returning one precomputed (N, C, n) array (for the triphones it was made for)."""

    def __init__(self, channels, values: np.ndarray) -> None:
        self.channels, self.values = channels, values

    def predict(self, triphones) -> np.ndarray:
        assert len(triphones) == len(self.values)
        return self.values


def evaluate_thresholds(model, utterances: Sequence[Utterance], thresholds: Sequence[float],
                        beta: float = DEFAULT_BETA, step: float = GRID_STEP, label: str = ""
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


TASK_WEIGHT = {"ss-cart": 1.3, "km-cart": 1.0, "md-cart": 1.0, "dtr": 0.15, "static": 0.02,
               "window": 26.0, "trivi-forest": 7.5, "blend": 46.0}
"""Relative training cost of the algorithms at the same size and occupancy (measured)."""


def task_cost(task: Task) -> float:
    """A rough relative cost of a task, for scheduling only: trees of small occupancy have many
    more nodes, and every threshold of a sweep is scored."""
    occ = max(1, int(task.settings.min_occupancy))
    grow = TASK_WEIGHT.get(task.algorithm, 1.0) * len(task.train) * (0.1 + 1.0 / occ ** 0.7)
    return grow + 0.15 * len(task.evaluate) * max(1, len(task.improvements))


def _run_chunk(datas: tuple, items: list[tuple[int, Task]]) -> list[list]:
    return [_run_raw(datas[i], t) for i, t in items]


def run_tasks(data: ExperimentData, tasks: Sequence[Task], jobs: int = 1,
              job: Job | None = None, label: str = "", scheduler=None,
              cache: TaskCache | None = None) -> list[TaskResult]:
    """Run tasks (in parallel with jobs > 1, or on a Dask cluster with `scheduler`) and return
    their results sorted by task key: the same results whatever ran where. Tasks that `cache`
    already holds (or that repeat one another) are not run again."""
    return run_batch([(data, t) for t in tasks], jobs, job, label, scheduler, cache)[0]


def run_batch(pairs: Sequence[tuple[ExperimentData, Task]], jobs: int = 1,
              job: Job | None = None, label: str = "", scheduler=None,
              cache: TaskCache | None = None) -> tuple[list[TaskResult], TaskCache]:
    """Run (data, task) pairs of several data sets in one parallel batch (no worker waits for
    a slow task of another batch), through `cache`; (their results sorted by task key, the
    cache, which holds them all afterwards)."""
    from ..parallel import run_tasks as run_parallel
    job = job or Job()
    cache = cache if cache is not None else TaskCache()
    datas: list[ExperimentData] = []
    todo: dict[tuple, tuple[int, Task]] = {}
    for d, t in pairs:
        if cache.has(d, t):
            cache.hits += 1
            continue
        i = next((k for k, x in enumerate(datas) if x is d), None)
        if i is None:
            datas.append(d)
            i = len(datas) - 1
        key = TaskCache._key(d, t)
        if key in todo:
            cache.hits += 1
        else:
            todo[key] = (i, t)
    items = sorted(todo.values(), key=lambda it: (it[1].key, it[0]))
    if scheduler is None and (jobs is None or jobs <= 1 or len(items) <= 1):
        chunks = [[it] for it in items]
    else:
        # longest tasks first, packed greedily into chunks of about equal cost that are handed
        # out longest first, so every worker stays busy to the end; chunks keep the data
        # transfer per call low
        order = sorted(items, key=lambda it: (-task_cost(it[1]), it[1].key, it[0]))
        n_chunks = min(len(items), max(max(jobs, 2) * 24, 1))   # a few seconds each
        chunks = [[] for _ in range(n_chunks)]
        load = [0.0] * n_chunks
        for it in order:
            c = min(range(n_chunks), key=lambda c: (load[c], c))
            chunks[c].append(it)
            load[c] += task_cost(it[1])
        chunks = [c for _, c in sorted(zip(load, chunks), key=lambda lc: -lc[0]) if c]
    if chunks:
        parts = run_parallel(_run_chunk, chunks, jobs=jobs or 1, scheduler=scheduler, job=job,
                             shared=tuple(datas), label=label, weight=len,
                             describe=lambda c: ", ".join(sorted({t.algorithm for _, t in c})))
        for chunk, part in zip(chunks, parts):
            for (i, t), raw in zip(chunk, part):
                cache.put(datas[i], t, raw)
    results = [r for d, t in pairs for r in cache.get(d, t)]
    return sorted(results, key=lambda r: r.task.key), cache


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
