"""Benchmark: the whole thesis experiment suite (`experiment all`) with 2 jobs, and a baseline.

Run: .venv/bin/python benchmarks/bench_experiments.py [CORPUS_DIR] [--jobs N] [--out DIR]
Uses ../shared/corpus/vtl-speaker-a when present, else a demo corpus generated into a temporary
folder. Prints the total wall and CPU time (this process and its joblib workers), the wall time
and summed training time of every stage, and, measured in the same run as a yardstick for a
noisy shared machine, the time to fit one scikit-learn DecisionTreeRegressor per channel on the
full training set. Target (issue 3): the whole suite in ≤ 5 min with 2 jobs.
"""
from __future__ import annotations

import argparse
import atexit
import os
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from core.experiments import ExperimentConfig, make_split, prepare, run_experiment  # noqa: E402
from core.sources import load_utterances  # noqa: E402

TARGET_S = 300.0


def cpu_seconds() -> tuple[float, float]:
    """(this process, its reaped children) user + system CPU seconds."""
    me = resource.getrusage(resource.RUSAGE_SELF)
    ch = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime, ch.ru_utime + ch.ru_stime


def stop_workers() -> None:
    """End joblib's reusable worker processes, so their CPU time is counted as children's."""
    try:
        from joblib.externals.loky import get_reusable_executor
        get_reusable_executor().shutdown(wait=True)
    except Exception:  # pragma: no cover - joblib internals moved
        pass


def corpus_dir(arg: Path | None, demo: bool) -> Path:
    if arg is not None:
        return arg
    shared = REPO.parent / "shared" / "corpus" / "vtl-speaker-a"
    if shared.exists() and not demo:
        return shared
    from core.demo import generate_corpus
    out = Path(tempfile.mkdtemp(prefix="bench-demo-"))
    atexit.register(shutil.rmtree, out, ignore_errors=True)
    print(f"using a demo corpus generated in {out}")
    generate_corpus(out, n_utterances=48, seed=0)
    return out


def dtr_baseline(utts, repeat: int = 3) -> tuple[float, int, int]:
    """Best-of wall time to fit one DecisionTreeRegressor per channel on the full training set."""
    from core.baselines import RegressionTreeBaseline
    data = prepare(utts)
    split = make_split(data.ids, 0.1, 12, 0)
    db = data.subset(split.train)
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        RegressionTreeBaseline.fit(db, min_samples_leaf=5, random_state=0)
        best = min(best, time.perf_counter() - t0)
    return best, len(db), len(db.channels)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("corpus", nargs="?", type=Path)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, help="result folder (default: a temporary one)")
    ap.add_argument("--demo", action="store_true", help="use a generated demo corpus")
    args = ap.parse_args(argv)

    corpus = corpus_dir(args.corpus, args.demo)
    out = args.out
    if out is None:
        out = Path(tempfile.mkdtemp(prefix="bench-exp-"))
        atexit.register(shutil.rmtree, out, ignore_errors=True)
    t_load = time.perf_counter()
    utts = load_utterances(corpus)
    t_load = time.perf_counter() - t_load
    print(f"corpus {corpus}: {len(utts)} utterances (read in {t_load:.1f} s); "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}")

    t_dtr, n_tri, n_ch = dtr_baseline(utts)
    print(f"baseline: DecisionTreeRegressor × {n_ch} channels on the full training set "
          f"({n_tri} trivisemes): {t_dtr:.3f} s (best of 3)")

    stop_workers()
    cpu0 = cpu_seconds()
    t0 = time.perf_counter()
    outs = run_experiment("all", utts, out, ExperimentConfig(jobs=args.jobs))
    wall = time.perf_counter() - t0
    stop_workers()
    cpu1 = cpu_seconds()
    cpu_main, cpu_workers = cpu1[0] - cpu0[0], cpu1[1] - cpu0[1]

    print(f"\nexperiment all, {args.jobs} job(s), results in {out}:")
    print(f"{'stage':20} {'wall s':>8} {'Σ train s':>10} {'tasks':>6}")
    for o in outs:
        rows = o.grid_tasks or o.task_rows or o.rows
        train_s = sum(float(r.get("train_s") or 0.0) for r in rows)
        print(f"{o.kind:20} {o.meta.get('elapsed_s', 0.0):8.1f} {train_s:10.1f} {len(rows):6d}")
    print(f"{'total':20} {wall:8.1f}")
    print(f"CPU: {cpu_main + cpu_workers:.1f} s ({cpu_main:.1f} s main process, "
          f"{cpu_workers:.1f} s workers); load average now {os.getloadavg()[0]:.2f}")
    print(f"suite wall / DecisionTreeRegressor fit: {wall / t_dtr:.0f}×")
    print(f"target ≤ {TARGET_S:.0f} s: {'ok' if wall <= TARGET_S else 'SLOW'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
