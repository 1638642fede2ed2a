"""The thesis experiments (METHOD §6): training-size curve, the two sweeps and the final table."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, Sequence

import numpy as np

from ..errors import BadInput
from ..jobs import Job
from ..model import Utterance
from .output import read_sidecar, write_output
from .protocol import (ALGORITHMS, BASELINES, DEFAULT_EPS_REL, DEFAULT_IMPROVEMENT,
                       DEFAULT_OCCUPANCY, IMPROVEMENT_VALUES, OCCUPANCY_VALUES, TRAINING_SIZES,
                       TREE_ALGORITHMS, Split, make_split, task_seed, training_groups,
                       training_sizes)
from .runner import ExperimentData, Settings, Task, TaskResult, merge, prepare, run_tasks

Kind = Literal["training-size", "sweep-occupancy", "sweep-improvement", "sweep-eps", "final",
               "all"]
KINDS: tuple[str, ...] = ("training-size", "sweep-occupancy", "sweep-improvement", "sweep-eps",
                          "final", "all")
EPS_VALUES: tuple[float, ...] = (0.01, 0.03, 0.1, 0.3, 1.0)
"""SS-CART regulariser ε_rel values of the optional sweep-eps."""


@dataclass
class ExperimentConfig:
    """Settings of an experiment run (every field is recorded with the results)."""

    test_fraction: float = 0.1
    n_subsets: int = 12
    seed: int = 0
    jobs: int = 1
    beta: float = 0.5
    algorithms: tuple[str, ...] = ALGORITHMS
    occupancy_values: tuple[int, ...] = OCCUPANCY_VALUES
    improvement_values: tuple[float, ...] = IMPROVEMENT_VALUES
    sizes: tuple[int, ...] = TRAINING_SIZES
    eps_rel: float = DEFAULT_EPS_REL
    max_folds: int | None = None             # None: every leave-one-subset-out fold
    normalised: bool = True                  # final: also report the per-utterance normalised run
    eps_values: tuple[float, ...] = EPS_VALUES
    sweep_eps: bool = False                  # "all": also sweep SS-CART's ε_rel before final

    def as_dict(self) -> dict:
        d = dict(self.__dict__)
        for k in ("algorithms", "occupancy_values", "improvement_values", "sizes", "eps_values"):
            d[k] = list(d[k])
        d.pop("jobs")                        # the job count never changes a result
        return d


@dataclass
class ExperimentOutput:
    """The rows of one experiment, its per-task rows, what it chose and the files it wrote."""

    kind: str
    rows: list[dict]
    task_rows: list[dict]
    meta: dict
    best: dict = field(default_factory=dict)
    files: list[Path] = field(default_factory=list)
    per_channel: dict = field(default_factory=dict)
    grid: list[dict] = field(default_factory=list)        # occupancy × threshold (CV rows)
    grid_tasks: list[dict] = field(default_factory=list)  # the same per fold


def _summary_row(base: dict, results: Sequence[TaskResult]) -> dict:
    ev = merge(results)
    row = dict(base)
    row["n_eval"] = len(ev.utterances)
    row["n_train"] = int(np.mean([len(r.task.train) for r in results]))
    row.update(ev.summary())
    leaves = [r.n_leaves for r in results if math.isfinite(r.n_leaves)]
    row["n_leaves"] = float(np.mean(leaves)) if leaves else float("nan")
    row["train_s"] = float(sum(r.train_seconds for r in results))
    return row


def _folds(split: Split, config: ExperimentConfig) -> list[int]:
    k = split.n_subsets if config.max_folds is None else min(config.max_folds, split.n_subsets)
    if split.n_subsets < 2:
        raise BadInput("leave-one-subset-out needs at least 2 subsets")
    return list(range(k))


def _meta(kind: str, data: ExperimentData, split: Split, config: ExperimentConfig) -> dict:
    return {"experiment": kind, "config": config.as_dict(), "seed": config.seed,
            "split": split.as_dict(), "channels": list(data.channels),
            "normalised": data.normalised, "n_trivisemes": len(data.db)}


# ---------------------------------------------------------------------------------------------

def training_size(data: ExperimentData, split: Split, config: ExperimentConfig,
                  job: Job | None = None) -> ExperimentOutput:
    """Fig. 7.1: train on 1, 2, 3, 6 and all subsets (default settings), score on the test set."""
    tasks = []
    default = Settings(DEFAULT_OCCUPANCY, DEFAULT_IMPROVEMENT, config.eps_rel)
    for alg in config.algorithms:
        for size in training_sizes(split.n_subsets, config.sizes):
            for g, group in enumerate(training_groups(split.n_subsets, size)):
                ids = tuple(sorted(i for k in group for i in split.subsets[k]))
                tasks.append(Task(("training-size", alg, size, g), alg, default, ids,
                                  tuple(split.test), task_seed(config.seed, alg, size, g),
                                  (("subsets", size), ("group", g))))
    res = run_tasks(data, tasks, config.jobs, job, "training-size")
    rows = []
    for alg in config.algorithms:
        for size in training_sizes(split.n_subsets, config.sizes):
            part = [r for r in res
                    if r.task.algorithm == alg and dict(r.task.tags)["subsets"] == size]
            row = _summary_row({"algorithm": alg, "subsets": size, "groups": len(part),
                                **default.as_dict()}, part)
            g_rmse = [r.result.mean("rmse") for r in part]
            row["rmse_std_groups"] = float(np.std(g_rmse)) if len(g_rmse) > 1 else 0.0
            rows.append(row)
    out = ExperimentOutput("training-size", rows, [r.row() for r in res],
                           _meta("training-size", data, split, config))
    return out


def sweep_occupancy(data: ExperimentData, split: Split, config: ExperimentConfig,
                    job: Job | None = None) -> ExperimentOutput:
    """Fig. 7.2: leave-one-subset-out CV over min_occupancy (threshold at its default).

    Each tree is grown once per (occupancy, fold) at the lowest threshold of the improvement
    sweep and scored at every threshold (exact, see `pruning`), so the whole occupancy ×
    threshold grid is recorded (`grid`) and the improvement sweep needs no training.
    """
    algs = [a for a in config.algorithms if a != "static"]
    values = tuple(sorted({float(v) for v in config.improvement_values} | {DEFAULT_IMPROVEMENT}))
    tasks = []
    for alg in algs:
        imps = values if alg in TREE_ALGORITHMS else ()
        for occ in config.occupancy_values:
            s = Settings(int(occ), imps[0] if imps else DEFAULT_IMPROVEMENT, config.eps_rel)
            for k in _folds(split, config):
                tasks.append(Task(("sweep-occupancy", alg, int(occ), k), alg, s,
                                  tuple(split.without(k)), tuple(split.subsets[k]),
                                  task_seed(config.seed, alg, "fold", k),
                                  (("fold", k),), improvements=imps))
    res = run_tasks(data, tasks, config.jobs, job, "sweep-occupancy")
    grid = []
    for alg in algs:
        for occ in config.occupancy_values:
            for imp in (values if alg in TREE_ALGORITHMS else (DEFAULT_IMPROVEMENT,)):
                part = [r for r in res if r.task.algorithm == alg and
                        r.task.settings.min_occupancy == int(occ) and
                        r.task.settings.min_improvement == imp]
                grid.append(_summary_row({"algorithm": alg, **part[0].task.settings.as_dict(),
                                          "folds": len(part)}, part))
    rows = [r for r in grid if r["min_improvement"] == DEFAULT_IMPROVEMENT]
    best = {}
    for alg in algs:
        mine = [r for r in rows if r["algorithm"] == alg]
        b = min(mine, key=lambda r: (_key(r["rmse"]), r["min_occupancy"]))
        best[alg] = {"min_occupancy": int(b["min_occupancy"]), "cv_rmse": b["rmse"]}
    out = ExperimentOutput("sweep-occupancy", rows,
                           [r.row() for r in res if r.task.settings.min_improvement ==
                            DEFAULT_IMPROVEMENT],
                           _meta("sweep-occupancy", data, split, config), best=best)
    out.grid = grid
    out.grid_tasks = [r.row() for r in res]
    return out


def sweep_improvement(occupancy: ExperimentOutput | dict, config: ExperimentConfig
                      ) -> ExperimentOutput:
    """Fig. 7.3: CV over min_improvement at each tree's best occupancy, read off the grid the
    occupancy sweep recorded (an ExperimentOutput or its JSON record)."""
    if isinstance(occupancy, ExperimentOutput):
        grid, tasks, meta, occ_best = (occupancy.grid, occupancy.grid_tasks, occupancy.meta,
                                       occupancy.best)
    else:
        grid, tasks, meta, occ_best = (occupancy["grid"], occupancy["grid_tasks"],
                                       {k: occupancy[k] for k in occupancy
                                        if k not in ("rows", "task_rows", "grid", "grid_tasks",
                                                     "best", "per_channel")},
                                       occupancy["best"])
    algs = [a for a in config.algorithms if a in TREE_ALGORITHMS and a in occ_best]
    values = sorted(float(v) for v in config.improvement_values)
    rows, task_rows, best = [], [], {}
    for alg in algs:
        occ = int(occ_best[alg]["min_occupancy"])
        mine = [r for r in grid if r["algorithm"] == alg and r["min_occupancy"] == occ
                and float(r["min_improvement"]) in values]
        mine.sort(key=lambda r: float(r["min_improvement"]))
        rows += mine
        task_rows += [r for r in tasks if r["algorithm"] == alg and r["min_occupancy"] == occ
                      and float(r["min_improvement"]) in values]
        b = min(mine, key=lambda r: (_key(r["rmse"]), -float(r["min_improvement"])))
        best[alg] = {"min_occupancy": occ, "min_improvement": float(b["min_improvement"]),
                     "cv_rmse": b["rmse"]}
    return ExperimentOutput("sweep-improvement", rows, task_rows,
                            {**meta, "experiment": "sweep-improvement"}, best=best)


def sweep_eps(data: ExperimentData, split: Split, config: ExperimentConfig,
              tuned: dict[str, dict], job: Job | None = None) -> ExperimentOutput:
    """Leave-one-subset-out CV over SS-CART's ε_rel at its tuned occupancy and threshold."""
    t = tuned.get("ss-cart", {})
    occ = int(t.get("min_occupancy", DEFAULT_OCCUPANCY))
    imp = float(t.get("min_improvement", DEFAULT_IMPROVEMENT))
    tasks = []
    for eps in config.eps_values:
        for k in _folds(split, config):
            tasks.append(Task(("sweep-eps", float(eps), k), "ss-cart",
                              Settings(occ, imp, float(eps)),
                              tuple(split.without(k)), tuple(split.subsets[k]),
                              task_seed(config.seed, "ss-cart", "fold", k), (("fold", k),)))
    res = run_tasks(data, tasks, config.jobs, job, "sweep-eps")
    rows = []
    for eps in config.eps_values:
        part = [r for r in res if r.task.settings.eps_rel == float(eps)]
        rows.append(_summary_row({"algorithm": "ss-cart", **part[0].task.settings.as_dict(),
                                  "folds": len(part)}, part))
    b = min(rows, key=lambda r: (_key(r["rmse"]), r["eps_rel"]))
    best = {"ss-cart": {"min_occupancy": occ, "min_improvement": imp,
                        "eps_rel": float(b["eps_rel"]), "cv_rmse": b["rmse"]}}
    return ExperimentOutput("sweep-eps", rows, [r.row() for r in res],
                            _meta("sweep-eps", data, split, config), best=best)


def final(data: ExperimentData, split: Split, config: ExperimentConfig, tuned: dict[str, dict],
          job: Job | None = None, normalised: ExperimentData | None = None) -> ExperimentOutput:
    """Tables 7.1/7.2: every algorithm at default and at tuned settings, trained on all
    non-test utterances and scored on the test set; optionally also under normalisation."""
    tasks = []
    sets = [("thesis", data)] + ([("normalised", normalised)] if normalised is not None else [])
    for proto, d in sets:
        for alg in config.algorithms:
            variants = [("default", Settings(DEFAULT_OCCUPANCY, DEFAULT_IMPROVEMENT,
                                             config.eps_rel))]
            if alg != "static":
                t = tuned.get(alg, {})
                variants.append(("tuned", Settings(int(t.get("min_occupancy", DEFAULT_OCCUPANCY)),
                                                   float(t.get("min_improvement",
                                                               DEFAULT_IMPROVEMENT)),
                                                   float(t.get("eps_rel", config.eps_rel)))))
            for name, s in variants:
                key = ("final", [p for p, _ in sets].index(proto), ALGORITHMS.index(alg), name)
                tasks.append((proto, d, Task(key, alg, s,
                                             tuple(split.train), tuple(split.test),
                                             task_seed(config.seed, alg, "final"),
                                             (("protocol", proto), ("setting", name)))))
    results: list[TaskResult] = []
    for proto, d in sets:
        mine = [t for p, _, t in tasks if p == proto]
        results += run_tasks(d, mine, config.jobs, job, f"final ({proto})")
    rows, task_rows, per_channel = [], [], {}
    for r in results:
        row = r.row()
        rows.append(row)
        per_channel[f"{row['protocol']}/{row['algorithm']}/{row['setting']}"] = \
            r.result.as_dict()["per_channel"]
    return ExperimentOutput("final", rows, task_rows, _meta("final", data, split, config),
                            best=tuned, per_channel=per_channel)


def _same_settings(a: dict | None, b: dict | None) -> bool:
    """Whether two tuned-setting records agree on occupancy and threshold."""
    return bool(a and b) and int(a.get("min_occupancy", -1)) == int(b.get("min_occupancy", -2)) \
        and float(a.get("min_improvement", -1)) == float(b.get("min_improvement", -2))


def _key(v) -> float:
    return v if isinstance(v, float) and math.isfinite(v) else float("inf")


# ---------------------------------------------------------------------------------------------

def _matching(meta: dict | None, split: Split, config: ExperimentConfig) -> bool:
    """Whether a saved result was made with this split and these settings."""
    if not meta:
        return False
    cfg = dict(meta.get("config", {}))
    mine = config.as_dict()
    keys = ("test_fraction", "n_subsets", "seed", "beta", "eps_rel", "max_folds",
            "occupancy_values", "improvement_values")
    return meta.get("split", {}).get("test") == split.test and \
        meta.get("split", {}).get("subsets") == [list(s) for s in split.subsets] and \
        all(cfg.get(k) == mine.get(k) for k in keys)


def run_experiment(kind: str, utterances: Sequence[Utterance], out_dir: str | Path,
                   config: ExperimentConfig | None = None, job: Job | None = None
                   ) -> list[ExperimentOutput]:
    """Run one experiment (or "all") and write CSV + JSON + PNG into out_dir.

    `final` and `sweep-improvement` reuse earlier sweeps from out_dir when they were made with
    the same split and settings, else run them first (and write them too).
    """
    if kind not in KINDS:
        raise BadInput(f"unknown experiment {kind!r}", hint=f"one of {', '.join(KINDS)}")
    config = config or ExperimentConfig()
    bad = [a for a in config.algorithms if a not in ALGORITHMS]
    if bad:
        raise BadInput(f"unknown algorithm(s) {bad}", hint=f"known: {', '.join(ALGORITHMS)}")
    out_dir = Path(out_dir)
    job = job or Job()
    data = prepare(utterances, beta=config.beta, job=None)
    split = make_split(data.ids, config.test_fraction, config.n_subsets, config.seed)
    outputs: list[ExperimentOutput] = []

    clock = [time.perf_counter()]

    def emit(o: ExperimentOutput) -> ExperimentOutput:
        now = time.perf_counter()
        o.meta["elapsed_s"] = round(now - clock[0], 3)
        clock[0] = now
        o.files = write_output(out_dir, o)
        outputs.append(o)
        return o

    if kind in ("training-size", "all"):
        emit(training_size(data, split, config, job))
    occ_out: ExperimentOutput | dict | None = None
    imp_best = None
    if kind in ("sweep-improvement", "sweep-eps", "final"):
        saved = read_sidecar(out_dir, "sweep-occupancy")
        if _matching(saved, split, config) and "grid" in saved:
            occ_out = saved
    if kind in ("final", "sweep-eps"):
        saved = read_sidecar(out_dir, "sweep-improvement")
        if occ_out is not None and _matching(saved, split, config):
            imp_best = saved.get("best", {})
    if occ_out is None and kind != "training-size":
        occ_out = emit(sweep_occupancy(data, split, config, job))
    if kind in ("sweep-improvement", "all") or (kind in ("final", "sweep-eps") and
                                                 imp_best is None):
        imp_best = emit(sweep_improvement(occ_out, config)).best
    occ_best = occ_out.best if isinstance(occ_out, ExperimentOutput) else \
        (occ_out or {}).get("best", {})
    eps_best = None
    if kind == "final" and "ss-cart" in (imp_best or {}):
        saved = read_sidecar(out_dir, "sweep-eps")
        if _matching(saved, split, config) and \
                saved.get("config", {}).get("eps_values") == list(config.eps_values) and \
                _same_settings(saved.get("best", {}).get("ss-cart"), imp_best["ss-cart"]):
            eps_best = saved["best"]["ss-cart"]["eps_rel"]
    if kind == "sweep-eps" or (kind == "all" and config.sweep_eps):
        if "ss-cart" not in (imp_best or {}):
            raise BadInput("sweep-eps needs SS-CART among the algorithms")
        eps_best = emit(sweep_eps(data, split, config, imp_best, job)).best["ss-cart"]["eps_rel"]
    if kind in ("final", "all"):
        tuned = {a: dict(v) for a, v in imp_best.items()}
        if eps_best is not None:
            tuned["ss-cart"]["eps_rel"] = float(eps_best)
        for a in BASELINES:
            if a in occ_best:
                tuned[a] = {"min_occupancy": occ_best[a]["min_occupancy"]}
        norm = prepare(utterances, normalise=True, beta=config.beta) if config.normalised else None
        emit(final(data, split, config, tuned, job, normalised=norm))
    return outputs


def load_best(out_dir: str | Path) -> dict:
    """The tuned settings recorded by an earlier `final` run (empty if none)."""
    saved = read_sidecar(Path(out_dir), "final")
    return dict(saved.get("best", {})) if saved else {}

