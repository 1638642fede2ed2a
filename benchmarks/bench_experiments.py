"""Benchmark: `experiment all` with every model family and 2 jobs, against a baseline checkout.

Run: .venv/bin/python benchmarks/bench_experiments.py [CORPUS_DIR] [--jobs N]
         [--baseline-repo DIR] [--only-baseline] [--out DIR]

Uses ../shared/corpus/vtl-speaker-a when present, else a demo corpus generated into a temporary
folder. Each run is a child process with BLAS/OpenMP pinned to one thread per job
(OMP_NUM_THREADS=1 etc.). With `--baseline-repo` (e.g. a `git worktree` of an older commit)
the same suite is run with this checkout's code, then with that one's, back to back in the
same session (or both at once with `--concurrent`), and the report gives:
- wall and CPU time of both runs, the load average before and after each (the machine may be
  shared), and the new / baseline wall ratio;
- per stage and per family, the summed training seconds of the tasks (where the time goes);
- whether the figures are the same: every result row of every stage compared, timing columns
  (train_s, elapsed) left out;
- a yardstick measured in each run: one scikit-learn DecisionTreeRegressor per channel on the
  full training set (suite wall / yardstick).
Target (issue 10): the whole suite, every family, 2 jobs, ≤ 10 min on vtl-speaker-a.
"""
from __future__ import annotations

import argparse
import atexit
import json
import math
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
TARGET_S = 600.0
PIN = {k: "1" for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                        "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")}
TIMING = {"train_s", "elapsed_s"}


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
    shared = Path(os.environ.get("VISEMELAB_SHARED", REPO.parent / "shared"))
    shared = shared / "corpus" / "vtl-speaker-a"
    if shared.exists() and not demo:
        return shared
    from core.demo import generate_corpus
    out = Path(tempfile.mkdtemp(prefix="bench-demo-"))
    atexit.register(shutil.rmtree, out, ignore_errors=True)
    print(f"using a demo corpus generated in {out}")
    generate_corpus(out, n_utterances=48, seed=0)
    return out


def _plain(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if hasattr(v, "item"):
        return _plain(v.item())
    return v


def child(corpus: Path, jobs: int, out: Path, result: Path) -> None:
    """One suite run with the code on sys.path; its figures and timings go to `result`."""
    from core.experiments import ExperimentConfig, make_split, prepare, run_experiment
    from core.sources import load_utterances
    from core.baselines import RegressionTreeBaseline
    load0 = os.getloadavg()
    utts = load_utterances(corpus)
    data = prepare(utts)
    split = make_split(data.ids, 0.1, 12, 0)
    db = data.subset(split.train)
    t_dtr = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        RegressionTreeBaseline.fit(db, min_samples_leaf=5, random_state=0)
        t_dtr = min(t_dtr, time.perf_counter() - t0)
    stop_workers()
    cpu0 = cpu_seconds()
    t0 = time.perf_counter()
    outs = run_experiment("all", utts, out, ExperimentConfig(jobs=jobs))
    wall = time.perf_counter() - t0
    stop_workers()
    cpu1 = cpu_seconds()
    stages, figures = [], {}
    for o in outs:
        rows = o.grid_tasks or o.task_rows or o.rows
        per_alg: dict[str, float] = {}
        for r in rows:
            per_alg[r["algorithm"]] = per_alg.get(r["algorithm"], 0.0) + float(
                r.get("train_s") or 0.0)
        stages.append({"kind": o.kind, "wall": o.meta.get("elapsed_s", 0.0), "tasks": len(rows),
                       "train_s": per_alg})
        figures[o.kind] = {"rows": [{k: _plain(v) for k, v in r.items() if k not in TIMING}
                                    for r in o.rows],
                           "grid": [{k: _plain(v) for k, v in r.items() if k not in TIMING}
                                    for r in o.grid],
                           "best": json.loads(json.dumps(o.best, default=_plain))}
    result.write_text(json.dumps({
        "wall": wall, "cpu_main": cpu1[0] - cpu0[0], "cpu_workers": cpu1[1] - cpu0[1],
        "dtr": t_dtr, "n_tri": len(db), "n_utts": len(utts), "stages": stages,
        "load_before": load0, "load_after": os.getloadavg(), "figures": figures},
        default=_plain))


def start_child(repo: Path, corpus: Path, jobs: int, keep: Path | None):
    """(the child process, its result file, its temporary folder)."""
    tmp = Path(tempfile.mkdtemp(prefix="bench-exp-"))
    atexit.register(shutil.rmtree, tmp, ignore_errors=True)
    out = keep if keep is not None else tmp / "out"
    res = tmp / "result.json"
    env = {**os.environ, **PIN, "PYTHONPATH": str(repo), "QT_QPA_PLATFORM": "offscreen"}
    cmd = [sys.executable, str(Path(__file__).resolve()), str(corpus), "--jobs", str(jobs),
           "--child", str(res), "--out", str(out), "--repo", str(repo)]
    return subprocess.Popen(cmd, env=env, cwd=str(repo)), res


def finish_child(proc, res: Path, save: Path | None = None, name: str = "") -> dict:
    if proc.wait() != 0:
        raise SystemExit(f"a benchmark run failed (exit {proc.returncode})")
    if save is not None:
        save.mkdir(parents=True, exist_ok=True)
        shutil.copy(res, save / f"{name}.json")
    return json.loads(res.read_text())


def compare(b: dict, t: dict) -> None:
    """Baseline `b` against this checkout's run `t`: wall, CPU, figures."""
    cpu_b, cpu_t = b["cpu_main"] + b["cpu_workers"], t["cpu_main"] + t["cpu_workers"]
    print(f"\nwall: {b['wall']:.1f} s -> {t['wall']:.1f} s ({t['wall'] / b['wall']:.2f}×); "
          f"normalised by each run's yardstick: "
          f"{(t['wall'] / t['dtr']) / (b['wall'] / b['dtr']):.2f}×")
    print(f"CPU: {cpu_b:.1f} s -> {cpu_t:.1f} s ({cpu_t / cpu_b:.2f}×)")
    diff = same_figures(b["figures"], t["figures"])
    print("figures (every result row and chosen setting): " + (
        "identical in every stage" if not diff else f"differ in {', '.join(diff)}"))
    for kind in sorted(b["figures"]):
        nb = {a: v.get("edge") for a, v in (b["figures"][kind].get("best") or {}).items()
              if v.get("edge")}
        nt = {a: v.get("edge") for a, v in (t["figures"].get(kind, {}).get("best") or {}).items()
              if v.get("edge")}
        if nb != nt:
            print(f"  {kind} edge notes: {nb}\n    -> {nt}")
    for kind in diff:
        for part in ("rows", "grid", "best"):
            x, y = b["figures"].get(kind, {}).get(part), t["figures"].get(kind, {}).get(part)
            if x == y:
                continue
            if part == "best":
                if _no_notes(x) != _no_notes(y):
                    print(f"  {kind} best: {_no_notes(x)}\n    -> {_no_notes(y)}")
                continue
            which = [(p.get("algorithm"), p.get("subsets", p.get("min_occupancy")))
                     for p, q in zip(x or [], y or []) if p != q]
            print(f"  {kind} {part}: {len(which)} of {len(x or [])} rows differ {which}"
                  f"{'' if len(x or []) == len(y or []) else f', {len(x or [])} -> {len(y or [])} rows'}")


def report(name: str, r: dict) -> None:
    cpu = r['cpu_main'] + r['cpu_workers']
    print(f"\n[{name}] experiment all: {r['wall']:.1f} s wall; CPU {cpu:.1f} s ({r['cpu_main']:.1f} main, {r['cpu_workers']:.1f} workers);"
          f" load average {r['load_before'][0]:.2f} before, {r['load_after'][0]:.2f} after; "
          f"yardstick (DTR × channels, {r['n_tri']} trivisemes) {r['dtr']:.3f} s, "
          f"suite / yardstick {r['wall'] / r['dtr']:.0f}×")
    algs = sorted({a for s in r["stages"] for a in s["train_s"]})
    print(f"{'stage':20} {'wall s':>7} {'tasks':>6} " + " ".join(f"{a[:8]:>8}" for a in algs)
          + "   (Σ training s per family; sweep-improvement's are sweep-occupancy's rows at the "
          "best occupancy, and a reused run counts in every row that uses it)")
    for s in r["stages"]:
        print(f"{s['kind']:20} {s['wall']:7.1f} {s['tasks']:6d} " +
              " ".join(f"{s['train_s'].get(a, 0.0):8.1f}" for a in algs))


def _no_notes(best) -> dict:
    return {a: {k: v for k, v in b.items() if k != "edge"} for a, b in (best or {}).items()}


def same_figures(a: dict, b: dict) -> list[str]:
    """The stages whose result rows or chosen settings differ (timing columns and the
    wording of edge notes left out)."""
    diff = []
    for kind in sorted(set(a) | set(b)):
        x, y = a.get(kind, {}), b.get(kind, {})
        if x.get("rows") != y.get("rows") or x.get("grid") != y.get("grid") or \
                _no_notes(x.get("best")) != _no_notes(y.get("best")):
            diff.append(kind)
    return diff


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("corpus", nargs="?", type=Path)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, help="keep the result folder of this checkout's run here")
    ap.add_argument("--demo", action="store_true", help="use a generated demo corpus")
    ap.add_argument("--baseline-repo", type=Path,
                    help="a checkout (e.g. `git worktree add /tmp/base main`) run first")
    ap.add_argument("--only-baseline", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--concurrent", action="store_true",
                    help="start both runs at once (each then sees the same machine load; on 2 "
                         "cores each gets about half of them)")
    ap.add_argument("--save", type=Path, help="keep each run's result record (JSON) here")
    ap.add_argument("--compare", nargs=2, type=Path, metavar=("BASELINE.json", "THIS.json"),
                    help="only compare two saved result records")
    ap.add_argument("--child", type=Path, help=argparse.SUPPRESS)
    ap.add_argument("--repo", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child is not None:
        sys.path.insert(0, str(args.repo or REPO))
        child(args.corpus, args.jobs, args.out, args.child)
        return 0
    if args.compare:
        b, t = (json.loads(p.read_text()) for p in args.compare)
        report(f"baseline {args.compare[0]}", b)
        report(f"this {args.compare[1]}", t)
        compare(b, t)
        return 0
    sys.path.insert(0, str(REPO))
    corpus = corpus_dir(args.corpus, args.demo)
    print(f"corpus {corpus}; {os.cpu_count()} CPUs; {args.jobs} job(s); "
          f"BLAS/OpenMP pinned to 1 thread per job; load average {os.getloadavg()[0]:.2f}")
    runs, started = {}, {}
    plan = ([] if args.only_baseline else [("this", REPO, args.out)]) + \
        ([("baseline", args.baseline_repo.resolve(), None)] if args.baseline_repo else [])
    for name, repo, keep in plan:
        started[name] = start_child(repo, corpus, args.jobs, keep)
        if not args.concurrent:
            runs[name] = finish_child(*started[name], args.save, name)
            report(f"{name} {repo}", runs[name])
    if args.concurrent:
        for name, repo, _ in plan:
            runs[name] = finish_child(*started[name], args.save, name)
            report(f"{name} {repo} (run concurrently)", runs[name])
    if "baseline" in runs and "this" in runs:
        compare(runs["baseline"], runs["this"])
    if "this" in runs:
        w = runs["this"]["wall"]
        print(f"target ≤ {TARGET_S:.0f} s: {'ok' if w <= TARGET_S else 'SLOW'} ({w:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
