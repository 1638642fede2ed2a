"""Benchmark: the analysis (ensemble, per-phone errors, closure, lag) on a corpus, and the FFT lag
search against the plain per-lag Pearson loop it replaced (same data, same run).

Run: .venv/bin/python benchmarks/bench_analysis.py [CORPUS_DIR] [--utterances N] [--repeat R]
Uses ../shared/corpus/vtl-speaker-a (first N utterances, default 60) when present, else a demo
corpus generated into a temporary folder. Pin BLAS/OpenMP to one thread for timings.
"""
from __future__ import annotations

import argparse
import math
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from core.analysis import (closure_report, ensemble, lag_curve, lag_report,  # noqa: E402
                           make_selection, phone_error_table)
from core.evaluation import GRID_STEP  # noqa: E402
from core.importers.corpus import read_corpus  # noqa: E402
from core.trees import TreeParams, train  # noqa: E402
from core.visemes import build_database  # noqa: E402


def loop_lag_curve(s: np.ndarray, m: np.ndarray, K: int):
    """The baseline: Pearson r at each lag, one pass per lag (what lag_curve did before FFT)."""
    n = len(s)
    lags = np.arange(-K, K + 1)
    r = np.full(len(lags), np.nan)
    for j, k in enumerate(lags):
        a, b = (s[k:], m[:n - k]) if k >= 0 else (s[:n + k], m[-k:])
        ok = np.isfinite(a) & np.isfinite(b)
        if ok.sum() >= 3:
            a, b = a[ok] - a[ok].mean(), b[ok] - b[ok].mean()
            den = math.sqrt(float((a * a).sum() * (b * b).sum()))
            r[j] = float((a * b).sum()) / den if den > 0 else np.nan
    return lags, r


def best_of(fn, repeat: int):
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("corpus", nargs="?", default=None)
    ap.add_argument("--utterances", type=int, default=60)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    shared = Path(os.environ.get("VISEMELAB_SHARED", REPO.parent / "shared"))
    src = Path(args.corpus) if args.corpus else shared / "corpus" / "vtl-speaker-a"
    tmp = Path(tempfile.mkdtemp(prefix="bench-analysis-"))
    try:
        if src.is_dir():
            ids = sorted(p.name[:-len(".TextGrid")] for p in src.glob("*.TextGrid"))
            for uid in ids[:args.utterances]:
                for ext in (".TextGrid", ".features.csv"):
                    if (src / f"{uid}{ext}").exists():
                        shutil.copy(src / f"{uid}{ext}", tmp / f"{uid}{ext}")
            label = f"{src.name} ({min(len(ids), args.utterances)} utterances)"
        else:
            from core.demo import generate_corpus
            generate_corpus(tmp, n_utterances=min(args.utterances, 12), seed=0, with_audio=False)
            label = "demo corpus"
        utts = read_corpus(tmp).utterances
        db, _ = build_database(utts)
        models = [(alg, train(db, alg, TreeParams(min_occupancy=3))) for alg in ("md-cart",
                                                                               "km-cart")]
        print(f"data: {label}, {len(db)} trivisemes, 2 models; best of {args.repeat}")
        steps = {
            "ensemble (bilabials, bottom_y)": lambda: ensemble(
                utts, "bottom_y", make_selection(attribute="bilabial"), models, context=0.25),
            "per-phone error table (bottom_y)": lambda: phone_error_table(utts, models,
                                                                          "bottom_y"),
            "bilabial closure": lambda: closure_report(utts, models),
            "lag report (7 channels, ±200 ms)": lambda: lag_report(utts, models),
        }
        for name, fn in steps.items():
            t, _ = best_of(fn, args.repeat)
            print(f"  {name:<36} {t:7.3f} s")
        def all_three(cache):
            phone_error_table(utts, models, "bottom_y", cache=cache)
            closure_report(utts, models, cache=cache)
            lag_report(utts, models, cache=cache)
        t_sep, _ = best_of(lambda: all_three(None), args.repeat)
        t_shared, _ = best_of(lambda: all_three({}), args.repeat)
        print(f"errors + closure + lag: each synthesising {t_sep:.3f} s, one shared synthesis "
              f"{t_shared:.3f} s, ratio {t_sep / t_shared:.2f}×")
        # the lag search alone, FFT vs the per-lag loop, on the same synthesised/measured pairs
        from core.analysis.scores import _grid_pair
        pairs = [_grid_pair(models[0][1], u, ["bottom_y"], 0.5, GRID_STEP)[1:] for u in utts]
        K = int(round(0.2 / GRID_STEP))
        t_loop, loop_r = best_of(lambda: [loop_lag_curve(s[:, 0], m[:, 0], K)[1]
                                          for m, s in pairs], args.repeat)
        t_fft, fft_r = best_of(lambda: [lag_curve(s[:, 0], m[:, 0], K)[1] for m, s in pairs],
                               args.repeat)
        diff = max(float(np.nanmax(np.abs(a - b))) for a, b in zip(loop_r, fft_r))
        print(f"lag search, {len(pairs)} utterances × {2 * K + 1} lags: per-lag loop "
              f"{t_loop:.3f} s, FFT {t_fft:.3f} s, ratio {t_loop / t_fft:.1f}× "
              f"(max |Δr| {diff:.1e})")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
