"""Run an experiment of any kind, or `all` of them in two parallel batches with a task cache,
reusing saved results that match; time estimates. The experiments themselves are in suites.py."""
from __future__ import annotations

import time
from pathlib import Path
from typing import Sequence

from ..jobs import Job
from ..model import Utterance
from ..trees import TreeParams
from ..errors import BadInput
from .output import read_sidecar, write_output
from .protocol import (ALGORITHMS, BASELINES, NEW_ALGORITHMS, TREE_ALGORITHMS, Split, make_split,
                       repeat_groups, training_groups, training_sizes)
from .runner import ExperimentData, Task, TaskCache, default_settings, prepare, run_batch
from .suites import (KINDS, ExperimentConfig, ExperimentOutput, _alg_folds, _final_tasks,
                     _occupancy_best, _occupancy_grid, _sweep_tasks, _training_size_tasks,
                     _widened, final, sweep_eps, sweep_improvement, sweep_occupancy,
                     training_size)


def _same_settings(a: dict | None, b: dict | None) -> bool:
    """Whether two tuned-setting records agree on occupancy and threshold."""
    return bool(a and b) and int(a.get("min_occupancy", -1)) == int(b.get("min_occupancy", -2)) \
        and float(a.get("min_improvement", -1)) == float(b.get("min_improvement", -2))


def _matching(meta: dict | None, split: Split, config: ExperimentConfig) -> bool:
    """Whether a saved result was made with this split and these settings."""
    if not meta:
        return False
    cfg = dict(meta.get("config", {}))
    mine = config.as_dict()
    keys = ("test_fraction", "n_subsets", "seed", "beta", "eps_rel", "max_folds",
            "occupancy_values", "improvement_values", "ensemble_occupancy", "ensemble_folds",
            "widen", "family_params")
    return meta.get("split", {}).get("test") == split.test and \
        meta.get("split", {}).get("subsets") == [list(s) for s in split.subsets] and \
        all(cfg.get(k) == mine.get(k) for k in keys)


SECONDS_PER_COST = 0.0156
"""Seconds of one core per unit of `task_cost` (measured on vtl-speaker-a; for estimates)."""


def estimate_seconds(step: str, split: Split, config: ExperimentConfig) -> float:
    """A rough wall-time estimate of one experiment step (from task counts and costs)."""
    from .runner import task_cost
    n_train = len(split.train)
    n_fold = n_train - n_train // max(split.n_subsets, 1)
    n_test = len(split.test)
    total = 0.0
    for alg in config.algorithms:
        st = default_settings(alg, config.eps_rel)
        if step == "training-size":
            for size in training_sizes(split.n_subsets, config.sizes):
                n = len(training_groups(split.n_subsets, size))
                total += n * task_cost(Task((), alg, st, ("",) * (n_train * size //
                                                                split.n_subsets),
                                            ("",) * n_test, 0))
        elif step == "sweep-occupancy" and alg != "static":
            imps = tuple(config.improvement_values) if alg in TREE_ALGORITHMS else ()
            for occ in _occupancy_grid(alg, config):
                t = Task((), alg, TreeParams(int(occ)), ("",) * n_fold,
                         ("",) * (n_train // split.n_subsets), 0, improvements=imps)
                total += len(_alg_folds(alg, split, config)) * task_cost(t)
        elif step == "final":
            k = (1 if alg == "static" else 2) * (2 if config.normalised else 1)
            total += k * task_cost(Task((), alg, st, ("",) * n_train, ("",) * n_test, 0))
    return total * SECONDS_PER_COST / max(1, config.jobs)


def _say(notify, text: str) -> None:
    if notify is not None:
        notify(text)


def run_experiment(kind: str, utterances: Sequence[Utterance], out_dir: str | Path,
                   config: ExperimentConfig | None = None, job: Job | None = None,
                   notify=None) -> list[ExperimentOutput]:
    """Run one experiment (or "all") and write CSV + JSON + PNG into out_dir.

    `final` and `sweep-improvement` reuse earlier sweeps from out_dir when they were made with
    the same split and settings, else run them first (and write them too); `notify(text)` is
    told so, with a time estimate, before anything runs. The split keeps repeated sentences
    on one side (`repeat_groups`).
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
    split = make_split(data.ids, config.test_fraction, config.n_subsets, config.seed,
                       groups=repeat_groups(data.utterances.values()))
    outputs: list[ExperimentOutput] = []

    clock = [time.perf_counter()]

    def emit(o: ExperimentOutput) -> ExperimentOutput:
        now = time.perf_counter()
        o.meta["elapsed_s"] = round(now - clock[0], 3)
        clock[0] = now
        o.files = write_output(out_dir, o)
        outputs.append(o)
        return o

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
    steps = (["training-size"] if kind in ("training-size", "all") else []) + \
        (["sweep-occupancy"] if occ_out is None and kind != "training-size" else []) + \
        (["final"] if kind in ("final", "all") else [])
    if kind in ("final", "sweep-improvement", "sweep-eps") and occ_out is None:
        _say(notify, f"{kind} needs the occupancy sweep, and {out_dir} holds none made with "
                     f"this split and settings: running sweep-occupancy first")
    est = sum(estimate_seconds(st, split, config) for st in steps)
    _say(notify, f"plan: {' -> '.join(steps) or kind} on {len(split.train)} training / "
                 f"{len(split.test)} test utterances, {len(config.algorithms)} families; "
                 f"roughly {_duration(est)} with {config.jobs} job(s) (a rough estimate)")
    cache = TaskCache()
    norm = prepare(list(data.utterances.values()), normalise=True, beta=config.beta,
                   reference_ids=split.train) if config.normalised and \
        kind in ("final", "all") else None
    first = _first_batch(steps, data, norm, split, config)
    if len({s for s, _, _ in first}) > 1:
        # the tasks known before any result (the curve, the sweeps' first grids, the final
        # table's default rows) run in two large batches, so no worker idles at the end of a
        # stage, and the stages then read their results from the cache: first the sweeps, then
        # the rest with the tuned final rows of the families whose choice is already settled
        # (the forests' long fits would otherwise run alone at the very end)
        sweeps = [(d, t) for s, d, t in first if s == "sweep-occupancy"]
        rest = [(d, t) for s, d, t in first if s != "sweep-occupancy"]
        if sweeps:
            run_batch(sweeps, config.jobs, job, "first batch (sweep-occupancy)",
                      config.scheduler, cache)
            if "final" in steps:
                rest += _settled_finals(cache, data, norm, split, config)
        run_batch(rest, config.jobs, job, "first batch (" + ", ".join(
            dict.fromkeys(s for s, _, _ in first if s != "sweep-occupancy")) + ")",
                  config.scheduler, cache)
    if kind in ("training-size", "all"):
        emit(training_size(data, split, config, job, cache))
    if occ_out is None and kind != "training-size":
        occ_out = emit(sweep_occupancy(data, split, config, job, cache))
    if kind in ("sweep-improvement", "all") or (kind in ("final", "sweep-eps") and
                                                 imp_best is None):
        imp_best = emit(sweep_improvement(occ_out, config, data, split, job, cache)).best
    occ_best = occ_out.best if isinstance(occ_out, ExperimentOutput) else \
        (occ_out or {}).get("best", {})
    eps_best, eps_note = None, None
    if kind == "final" and "ss-cart" in (imp_best or {}):
        saved = read_sidecar(out_dir, "sweep-eps")
        if _matching(saved, split, config) and \
                saved.get("config", {}).get("eps_values") == list(config.eps_values) and \
                _same_settings(saved.get("best", {}).get("ss-cart"), imp_best["ss-cart"]):
            eps_best = saved["best"]["ss-cart"]["eps_rel"]
            eps_note = saved["best"]["ss-cart"].get("edge")
    if kind == "sweep-eps" or (kind == "all" and config.sweep_eps):
        if "ss-cart" not in (imp_best or {}):
            raise BadInput("sweep-eps needs SS-CART among the algorithms")
        eps_out = emit(sweep_eps(data, split, config, imp_best, job, cache))
        eps_best = eps_out.best["ss-cart"]["eps_rel"]
        eps_note = eps_out.best["ss-cart"].get("edge")
    if kind in ("final", "all"):
        tuned = {a: dict(v) for a, v in imp_best.items()}
        if eps_best is not None:
            tuned["ss-cart"]["eps_rel"] = float(eps_best)
        for a in BASELINES + NEW_ALGORITHMS:
            if a in occ_best:
                tuned[a] = {"min_occupancy": occ_best[a]["min_occupancy"]}
        for a, b in occ_best.items():
            if a in tuned and b.get("edge"):
                notes = [f"occupancy: {b['edge']}"] + \
                    ([f"threshold: {tuned[a]['edge']}"] if tuned[a].get("edge") else [])
                tuned[a]["edge"] = "; ".join(notes)
            elif a in tuned and tuned[a].get("edge"):
                tuned[a]["edge"] = f"threshold: {tuned[a]['edge']}"
        if eps_note and "ss-cart" in tuned:
            tuned["ss-cart"]["edge"] = "; ".join(
                ([tuned["ss-cart"]["edge"]] if tuned["ss-cart"].get("edge") else []) +
                [f"eps_rel: {eps_note}"])
        emit(final(data, split, config, tuned, job, normalised=norm, cache=cache))
    return outputs


def _first_batch(steps: Sequence[str], data: ExperimentData, norm: ExperimentData | None,
                 split: Split, config: ExperimentConfig) -> list[tuple[str, ExperimentData, Task]]:
    """(stage, data, task) of every task the planned steps run whatever the results: the
    training-size curve, the occupancy sweep's first grids, the final table's default rows."""
    out = []
    if "training-size" in steps:
        out += [("training-size", data, t) for t in _training_size_tasks(split, config)]
    if "sweep-occupancy" in steps:
        out += [("sweep-occupancy", data, t) for a in config.algorithms if a != "static"
                for t in _sweep_tasks(a, _occupancy_grid(a, config), split, config)]
    if "final" in steps:
        out += [("final", d, t) for _, d, t in _final_tasks(data, split, config, {}, norm)
                if dict(t.tags)["setting"] == "default"]
    return out


def _settled_finals(cache: TaskCache, data: ExperimentData, norm: ExperimentData | None,
                    split: Split, config: ExperimentConfig) -> list[tuple[ExperimentData, Task]]:
    """The final table's tuned rows of the families that take only their occupancy from the
    sweep (forests, DTR) and whose best occupancy is already settled (not at an edge the
    sweep will widen), from the sweep's results in `cache`: the same tasks `final` makes."""
    out = []
    for alg in config.algorithms:
        if alg not in NEW_ALGORITHMS + ("dtr",):
            continue
        grid = list(_occupancy_grid(alg, config))
        res = [r for t in _sweep_tasks(alg, grid, split, config)
               for r in (cache.get(data, t) or [])]
        if not res:
            continue
        b = _occupancy_best(res, [alg], {alg: grid})[alg]["min_occupancy"]
        if config.widen > 0 and len(grid) >= 2 and b in (min(grid), max(grid)) and \
                _widened(grid, b):
            continue                         # the sweep widens its grid first
        out += [(d, t) for _, d, t in _final_tasks(data, split, config,
                                                   {alg: {"min_occupancy": b}}, norm)
                if t.algorithm == alg and dict(t.tags)["setting"] == "tuned"]
    return out


def _duration(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 90 else f"{seconds / 60:.0f} min"


def load_best(out_dir: str | Path) -> dict:
    """The tuned settings recorded by an earlier `final` run (empty if none)."""
    saved = read_sidecar(Path(out_dir), "final")
    return dict(saved.get("best", {})) if saved else {}

