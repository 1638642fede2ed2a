"""The thesis experiments (METHOD §6): training-size curve, the sweeps and the final table
(`driver.run_experiment` runs them, alone or all together)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, Sequence

import numpy as np

from ..errors import BadInput
from ..jobs import Job
from ..trees import TreeParams
from .protocol import (ALGORITHMS, DEFAULT_EPS_REL, DEFAULT_IMPROVEMENT, DEFAULT_OCCUPANCY,
                       ENSEMBLE_OCCUPANCY, IMPROVEMENT_VALUES, NEW_ALGORITHMS, OCCUPANCY_VALUES,
                       PROTOCOLS, TRAINING_SIZES, TREE_ALGORITHMS, Split, task_seed,
                       training_groups, training_sizes)
from .runner import (ExperimentData, Task, TaskCache, TaskResult, default_settings, merge,
                     run_batch, run_tasks, settings_dict)
from ..synthesis import DEFAULT_BETA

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
    beta: float = DEFAULT_BETA
    algorithms: tuple[str, ...] = ALGORITHMS
    scheduler: str | None = None             # a Dask scheduler address: run tasks there
    occupancy_values: tuple[int, ...] = OCCUPANCY_VALUES
    improvement_values: tuple[float, ...] = IMPROVEMENT_VALUES
    sizes: tuple[int, ...] = TRAINING_SIZES
    eps_rel: float = DEFAULT_EPS_REL
    max_folds: int | None = None             # None: every leave-one-subset-out fold
    normalised: bool = True                  # final: also report the per-utterance normalised run
    eps_values: tuple[float, ...] = EPS_VALUES
    sweep_eps: bool = False                  # "all": also sweep SS-CART's ε_rel before final
    ensemble_occupancy: tuple[int, ...] = ENSEMBLE_OCCUPANCY   # the forests' occupancy grid
    ensemble_folds: int | None = 2           # CV folds for the forests (None: every fold)
    widen: int = 2                           # times a grid is widened when its best is at an edge
    family_params: dict = field(default_factory=dict)   # {family: {setting: value}} overrides

    def extra(self, algorithm: str) -> tuple[tuple[str, object], ...]:
        """A family's setting overrides, as a Task carries them."""
        return tuple(sorted((self.family_params or {}).get(algorithm, {}).items()))

    def as_dict(self) -> dict:
        d = dict(self.__dict__)
        for k in ("algorithms", "occupancy_values", "improvement_values", "sizes", "eps_values"):
            d[k] = list(d[k])
        d.pop("jobs")                        # the job count never changes a result
        d.pop("scheduler")                   # nor where the tasks ran
        d["ensemble_occupancy"] = list(d["ensemble_occupancy"])
        d["family_params"] = {k: dict(v) for k, v in sorted((d["family_params"] or {}).items())}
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

def _training_size_tasks(split: Split, config: ExperimentConfig) -> list[Task]:
    """The curve's tasks. Its last point (every subset) is the final table's default run: the
    same training list, settings, test list and seed, so a suite trains it once."""
    tasks = []
    for alg in config.algorithms:
        default = default_settings(alg, config.eps_rel)
        for size in training_sizes(split.n_subsets, config.sizes):
            for g, group in enumerate(training_groups(split.n_subsets, size)):
                ids = tuple(sorted(i for k in group for i in split.subsets[k]))
                seed = task_seed(config.seed, alg, "final") if size == split.n_subsets else \
                    task_seed(config.seed, alg, size, g)
                tasks.append(Task(("training-size", alg, size, g), alg, default, ids,
                                  tuple(split.test), seed,
                                  (("subsets", size), ("group", g)),
                                  extra=config.extra(alg)))
    return tasks


def training_size(data: ExperimentData, split: Split, config: ExperimentConfig,
                  job: Job | None = None, cache: TaskCache | None = None) -> ExperimentOutput:
    """Fig. 7.1: train on 1, 2, 3, 6 and all subsets (default settings), score on the test set."""
    res = run_tasks(data, _training_size_tasks(split, config), config.jobs, job,
                    "training-size", config.scheduler, cache)
    rows = []
    for alg in config.algorithms:
        for size in training_sizes(split.n_subsets, config.sizes):
            part = [r for r in res
                    if r.task.algorithm == alg and dict(r.task.tags)["subsets"] == size]
            row = _summary_row({"algorithm": alg, "subsets": size, "groups": len(part),
                                **settings_dict(part[0].task.settings)}, part)
            g_rmse = [r.result.mean("rmse") for r in part]
            row["rmse_std_groups"] = float(np.std(g_rmse)) if len(g_rmse) > 1 else 0.0
            rows.append(row)
    out = ExperimentOutput("training-size", rows, [r.row() for r in res],
                           _meta("training-size", data, split, config))
    return out


def _occupancy_grid(alg: str, config: ExperimentConfig) -> tuple[int, ...]:
    return tuple(config.ensemble_occupancy if alg in NEW_ALGORITHMS else config.occupancy_values)


def _alg_folds(alg: str, split: Split, config: ExperimentConfig) -> list[int]:
    folds = _folds(split, config)
    if alg in NEW_ALGORITHMS and config.ensemble_folds is not None:
        folds = folds[:max(1, config.ensemble_folds)]
    return folds


def _widened(values: Sequence[int], best: int) -> list[int]:
    """New occupancy values beyond the edge the best one sits on ([] when none is possible)."""
    vals = sorted(set(int(v) for v in values))
    if best == vals[-1]:
        return [best * 2, best * 4]
    if best == vals[0] and best > 1:
        return sorted({max(1, best // 2), max(1, best // 4)} - set(vals))
    return []


def _thresholds(config: ExperimentConfig) -> tuple[float, ...]:
    """The thresholds every tree of the occupancy sweep is scored at (the default too)."""
    return tuple(sorted({float(v) for v in config.improvement_values} | {DEFAULT_IMPROVEMENT}))


def _sweep_tasks(alg: str, occs, split: Split, config: ExperimentConfig,
                 imps: Sequence[float] | None = None, stage: str = "sweep-occupancy"
                 ) -> list[Task]:
    """One task per (occupancy, fold): trees grown at the lowest threshold, scored at each."""
    if imps is None:
        imps = _thresholds(config) if alg in TREE_ALGORITHMS else ()
    imps = tuple(sorted(float(v) for v in imps))
    out = []
    for occ in occs:
        st = TreeParams(int(occ), imps[0] if imps else DEFAULT_IMPROVEMENT, config.eps_rel)
        for k in _alg_folds(alg, split, config):
            out.append(Task((stage, alg, int(occ), k), alg, st,
                            tuple(split.without(k)), tuple(split.subsets[k]),
                            task_seed(config.seed, alg, "fold", k),
                            (("fold", k),), improvements=imps,
                            extra=config.extra(alg)))
    return out


def _edge_note(what: str, b: float, grid: Sequence[float], widened: Sequence[float],
               lower: float) -> tuple[str | None, str]:
    """(which edge of the grid `b` is at, or None; the sentence the report gives), where
    `lower` is the smallest value the parameter can take."""
    grid = sorted(grid)
    at_edge = len(grid) >= 2 and b in (grid[0], grid[-1])
    side = ("lowest" if b == grid[0] else "highest") if at_edge else None
    head = f"grid widened with {', '.join(f'{v:g}' for v in widened)}; " if widened else ""
    if not at_edge:
        return None, head + f"best {what} {b:g} now lies inside the grid"
    if side == "lowest" and b <= lower:
        return side, head + (f"best {what} {b:g} is the lower bound of its range ({what} >= "
                             f"{lower:g}), not a grid edge that can widen")
    return side, head + (f"best {what} {b:g} is the {side} value tried (the widening limit "
                         f"was reached)")


def sweep_occupancy(data: ExperimentData, split: Split, config: ExperimentConfig,
                    job: Job | None = None, cache: TaskCache | None = None) -> ExperimentOutput:
    """Fig. 7.2: leave-one-subset-out CV over min_occupancy (threshold at its default).

    Each tree is grown once per (occupancy, fold) at the lowest threshold of the improvement
    sweep and scored at every threshold (exact, see `pruning`), so the whole occupancy ×
    threshold grid is recorded (`grid`) and the improvement sweep needs no training. The
    forests use their own grid and at most `ensemble_folds` folds. Only training utterances
    are scored (each fold's held-out subset). When a family's best value lies at an edge of
    its grid, the grid is widened (up to `config.widen` times) and the record says so
    (`edges`); occupancy 1 is the smallest there is, and is reported as such.
    """
    algs = [a for a in config.algorithms if a != "static"]
    values = _thresholds(config)
    grids = {a: list(_occupancy_grid(a, config)) for a in algs}

    def tasks_for(alg: str, occs) -> list[Task]:
        return _sweep_tasks(alg, occs, split, config)

    res = run_tasks(data, [t for a in algs for t in tasks_for(a, grids[a])], config.jobs, job,
                    "sweep-occupancy", config.scheduler, cache)
    widened: dict[str, list[int]] = {}
    for _round in range(max(0, int(config.widen))):
        best = _occupancy_best(res, algs, grids)
        more = {}
        for alg in algs:
            b = best[alg]["min_occupancy"]
            if len(grids[alg]) >= 2 and b in (min(grids[alg]), max(grids[alg])):
                new = _widened(grids[alg], b)
                if new:
                    more[alg] = new
                    widened.setdefault(alg, []).extend(new)
        if not more:
            break
        for alg, new in more.items():
            grids[alg] = sorted(set(grids[alg]) | set(new))
        res = sorted(res + run_tasks(data, [t for a, n in more.items() for t in tasks_for(a, n)],
                                     config.jobs, job, "sweep-occupancy (widened)",
                                     config.scheduler, cache), key=lambda r: r.task.key)
    edges: dict[str, dict] = {}
    best = _occupancy_best(res, algs, grids)
    for alg in algs:
        b = best[alg]["min_occupancy"]
        side, note = _edge_note("occupancy", b, grids[alg], widened.get(alg, []), 1)
        if side is None and alg not in widened:
            continue
        edges[alg] = {"value": b, "edge": side, "note": note,
                      "lower_bound": side == "lowest" and b <= 1,
                      "widened": widened.get(alg, [])}
    grid = []
    for alg in algs:
        for occ in grids[alg]:
            for imp in (values if alg in TREE_ALGORITHMS else (DEFAULT_IMPROVEMENT,)):
                part = [r for r in res if r.task.algorithm == alg and
                        r.task.settings.min_occupancy == int(occ) and
                        r.task.settings.min_improvement == imp]
                grid.append(_summary_row({"algorithm": alg,
                                          **settings_dict(part[0].task.settings),
                                          "folds": len(part)}, part))
    rows = [r for r in grid if r["min_improvement"] == DEFAULT_IMPROVEMENT]
    for alg, e in edges.items():
        best[alg]["edge"] = e["note"]
    out = ExperimentOutput("sweep-occupancy", rows,
                           [r.row() for r in res if r.task.settings.min_improvement ==
                            DEFAULT_IMPROVEMENT],
                           _meta("sweep-occupancy", data, split, config), best=best)
    out.meta["edges"] = edges
    out.meta["occupancy_grids"] = {a: [int(v) for v in g] for a, g in grids.items()}
    out.grid = grid
    out.grid_tasks = [r.row() for r in res]
    return out


def _occupancy_best(res: Sequence[TaskResult], algs, grids) -> dict:
    """Per family, the occupancy of the lowest CV RMSE (at the default threshold)."""
    best = {}
    for alg in algs:
        rows = []
        for occ in grids[alg]:
            part = [r for r in res if r.task.algorithm == alg and
                    r.task.settings.min_occupancy == int(occ) and
                    r.task.settings.min_improvement == DEFAULT_IMPROVEMENT]
            if part:
                rows.append((merge(part).mean("rmse"), int(occ)))
        rmse, occ = min(rows, key=lambda r: (_key(r[0]), r[1]))
        best[alg] = {"min_occupancy": occ, "cv_rmse": rmse}
    return best


def _widened_thresholds(values: Sequence[float], best: float) -> list[float]:
    """New thresholds beyond the edge the best one sits on ([] at 0, the lower bound)."""
    vals = sorted(set(float(v) for v in values))
    if len(vals) < 2:
        return []
    if best == vals[-1]:
        return [best * 2, best * 4]
    if best == vals[0] and best > 0:
        return sorted({best / 4, best / 2} - set(vals))
    return []


def sweep_improvement(occupancy: ExperimentOutput | dict, config: ExperimentConfig,
                      data: ExperimentData | None = None, split: Split | None = None,
                      job: Job | None = None, cache: TaskCache | None = None
                      ) -> ExperimentOutput:
    """Fig. 7.3: CV over min_improvement at each tree's best occupancy, read off the grid the
    occupancy sweep recorded (an ExperimentOutput or its JSON record).

    Given the data and split, a tree whose best threshold lies at an edge of the values tried
    gets more (2× and 4× the highest, or a half and a quarter of the lowest), up to
    `config.widen` times, each a CV run at that occupancy (grown at the lowest new threshold,
    scored at each); `meta["edges"]` and the family's `best` say so. A threshold of 0 is the
    smallest there is: reported as the lower bound, never widened."""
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
    mine: dict[str, list[dict]] = {}
    mine_tasks: dict[str, list[dict]] = {}
    occs = {a: int(occ_best[a]["min_occupancy"]) for a in algs}
    for alg in algs:
        occ = occs[alg]
        mine[alg] = sorted((r for r in grid if r["algorithm"] == alg and
                            r["min_occupancy"] == occ and float(r["min_improvement"]) in values),
                           key=lambda r: float(r["min_improvement"]))
        mine_tasks[alg] = [r for r in tasks if r["algorithm"] == alg and r["min_occupancy"] == occ
                           and float(r["min_improvement"]) in values]

    def pick(alg: str) -> dict:
        return min(mine[alg], key=lambda r: (_key(r["rmse"]), -float(r["min_improvement"])))

    tried = {a: [float(r["min_improvement"]) for r in mine[a]] for a in algs}
    widened: dict[str, list[float]] = {}
    for _round in range(max(0, int(config.widen)) if data is not None and split else 0):
        more = {a: new for a in algs
                if (new := _widened_thresholds(tried[a], float(pick(a)["min_improvement"])))}
        if not more:
            break
        batch = [t for a, new in more.items()
                 for t in _sweep_tasks(a, [occs[a]], split, config, new, "sweep-improvement")]
        res = run_tasks(data, batch, config.jobs, job, "sweep-improvement (widened)",
                        config.scheduler, cache)
        for alg, new in more.items():
            for imp in new:
                part = [r for r in res if r.task.algorithm == alg and
                        r.task.settings.min_improvement == imp]
                mine[alg].append(_summary_row({"algorithm": alg,
                                               **settings_dict(part[0].task.settings),
                                               "folds": len(part)}, part))
                mine_tasks[alg] += [r.row() for r in part]
            mine[alg].sort(key=lambda r: float(r["min_improvement"]))
            tried[alg] = sorted(tried[alg] + new)
            widened.setdefault(alg, []).extend(new)
    rows, task_rows, best, edges = [], [], {}, {}
    for alg in algs:
        rows += mine[alg]
        task_rows += mine_tasks[alg]
        b = pick(alg)
        best[alg] = {"min_occupancy": occs[alg], "min_improvement": float(b["min_improvement"]),
                     "cv_rmse": b["rmse"]}
        side, note = _edge_note("threshold", float(b["min_improvement"]), tried[alg],
                                widened.get(alg, []), 0.0)
        if side is not None or alg in widened:
            edges[alg] = {"value": float(b["min_improvement"]), "edge": side, "note": note,
                          "lower_bound": side == "lowest" and float(b["min_improvement"]) <= 0,
                          "widened": widened.get(alg, [])}
            best[alg]["edge"] = note
    out = ExperimentOutput("sweep-improvement", rows, task_rows,
                           {**meta, "experiment": "sweep-improvement"}, best=best)
    out.meta["edges"] = edges
    return out


def sweep_eps(data: ExperimentData, split: Split, config: ExperimentConfig,
              tuned: dict[str, dict], job: Job | None = None,
              cache: TaskCache | None = None) -> ExperimentOutput:
    """Leave-one-subset-out CV over SS-CART's ε_rel at its tuned occupancy and threshold.

    When the best ε_rel lies at an edge of the values tried, more are tried beyond it (2× and
    4× the highest, a half and a quarter of the lowest), up to `config.widen` times; 0 is the
    lower bound of the range and is reported as such (`meta["edges"]`, `best`)."""
    t = tuned.get("ss-cart", {})
    occ = int(t.get("min_occupancy", DEFAULT_OCCUPANCY))
    imp = float(t.get("min_improvement", DEFAULT_IMPROVEMENT))

    def tasks_for(values) -> list[Task]:
        return [Task(("sweep-eps", float(eps), k), "ss-cart", TreeParams(occ, imp, float(eps)),
                     tuple(split.without(k)), tuple(split.subsets[k]),
                     task_seed(config.seed, "ss-cart", "fold", k), (("fold", k),))
                for eps in values for k in _folds(split, config)]

    tried = sorted({float(v) for v in config.eps_values})
    res = run_tasks(data, tasks_for(tried), config.jobs, job, "sweep-eps", config.scheduler,
                    cache)

    def table() -> list[dict]:
        rows = []
        for eps in tried:
            part = [r for r in res if r.task.settings.eps_rel == eps]
            rows.append(_summary_row({"algorithm": "ss-cart",
                                      **settings_dict(part[0].task.settings),
                                      "folds": len(part)}, part))
        return rows

    def pick(rows: list[dict]) -> dict:
        return min(rows, key=lambda r: (_key(r["rmse"]), r["eps_rel"]))

    rows = table()
    widened: list[float] = []
    for _round in range(max(0, int(config.widen))):
        new = _widened_thresholds(tried, float(pick(rows)["eps_rel"]))
        if not new:
            break
        res = sorted(res + run_tasks(data, tasks_for(new), config.jobs, job,
                                     "sweep-eps (widened)", config.scheduler, cache),
                     key=lambda r: r.task.key)
        tried = sorted(tried + new)
        widened += new
        rows = table()
    b = pick(rows)
    best = {"ss-cart": {"min_occupancy": occ, "min_improvement": imp,
                        "eps_rel": float(b["eps_rel"]), "cv_rmse": b["rmse"]}}
    side, note = _edge_note("eps_rel", float(b["eps_rel"]), tried, widened, 0.0)
    edges = {}
    if side is not None or widened:
        edges["ss-cart"] = {"value": float(b["eps_rel"]), "edge": side, "note": note,
                            "lower_bound": side == "lowest" and float(b["eps_rel"]) <= 0,
                            "widened": widened}
        best["ss-cart"]["edge"] = note
    out = ExperimentOutput("sweep-eps", rows, [r.row() for r in res],
                           _meta("sweep-eps", data, split, config), best=best)
    out.meta["edges"] = edges
    return out


def _final_tasks(data: ExperimentData, split: Split, config: ExperimentConfig,
                 tuned: dict[str, dict], normalised: ExperimentData | None = None
                 ) -> list[tuple[str, ExperimentData, Task]]:
    """(protocol, data, task) of the final table: default and tuned settings per family."""
    tasks = []
    sets = [("thesis", data)] + ([("rest-pose", normalised)] if normalised is not None else [])
    for proto, d in sets:
        for alg in config.algorithms:
            default = default_settings(alg, config.eps_rel)
            variants = [("default", default)]
            if alg != "static":
                t = tuned.get(alg, {})
                variants.append(("tuned", TreeParams(
                    int(t.get("min_occupancy", default.min_occupancy)),
                    float(t.get("min_improvement", DEFAULT_IMPROVEMENT)),
                    float(t.get("eps_rel", config.eps_rel)))))
            for name, st in variants:
                key = ("final", [p for p, _ in sets].index(proto), ALGORITHMS.index(alg), name)
                tasks.append((proto, d, Task(key, alg, st,
                                             tuple(split.train), tuple(split.test),
                                             task_seed(config.seed, alg, "final"),
                                             (("protocol", proto), ("setting", name)),
                                             extra=config.extra(alg))))
    return tasks


def final(data: ExperimentData, split: Split, config: ExperimentConfig, tuned: dict[str, dict],
          job: Job | None = None, normalised: ExperimentData | None = None,
          cache: TaskCache | None = None) -> ExperimentOutput:
    """Tables 7.1/7.2 for every family: default and tuned settings, trained on all non-test
    utterances and scored on the test set, under the thesis protocol and (given `normalised`)
    the rest-pose protocol. Both protocols run in one batch; a tuned row whose settings are
    the defaults is the default row's run (the same training, seed and scores)."""
    tasks = _final_tasks(data, split, config, tuned, normalised)
    sets = [("thesis", data)] + ([("rest-pose", normalised)] if normalised is not None else [])
    results, _ = run_batch([(d, t) for _, d, t in tasks], config.jobs, job, "final",
                           config.scheduler, cache)
    rows, task_rows, per_channel = [], [], {}
    for r in results:
        row = r.row()
        rows.append(row)
        per_channel[f"{row['protocol']}/{row['algorithm']}/{row['setting']}"] = \
            r.result.as_dict()["per_channel"]
    meta = _meta("final", data, split, config)
    meta["protocols"] = {p: PROTOCOLS[p] for p, _ in sets}
    if normalised is not None and normalised.normalisation:
        meta["normalisation_reference"] = normalised.normalisation.get("reference")
    return ExperimentOutput("final", rows, task_rows, meta, best=tuned, per_channel=per_channel)


def _key(v) -> float:
    return v if isinstance(v, float) and math.isfinite(v) else float("inf")
