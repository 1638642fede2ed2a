"""Benchmark: tree training (7 channels) per algorithm vs scikit-learn, and synthesis speed.

Run: .venv/bin/python benchmarks/bench_trees.py [CORPUS_DIR] [--repeat N]
Uses ../shared/corpus/vtl-speaker-a with the fixed split (108 train / 12 test) when present,
else a demo corpus generated into a temporary folder. Targets: ≤ 2 s per algorithm for 7
channels on the 108-utterance training set; synthesis ≥ 500× real time.
"""
from __future__ import annotations

import argparse
import atexit
import shutil
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from core.evaluation import GRID_STEP  # noqa: E402
from core.importers.corpus import read_corpus  # noqa: E402
from core.synthesis import synthesise  # noqa: E402
from core.trees import ALGORITHMS, TreeParams, train  # noqa: E402
from core.visemes import build_database  # noqa: E402


def best_of(fn, repeat: int) -> tuple[float, object]:
    """Smallest wall time of `repeat` calls (the machine is shared) and the last result."""
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def load(corpus: Path | None, demo: bool = False):
    if corpus is None:
        shared = REPO.parent / "shared" / "corpus" / "vtl-speaker-a"
        if shared.exists() and not demo:
            corpus = shared
        else:
            from core.demo import generate_corpus
            corpus = Path(tempfile.mkdtemp(prefix="bench-demo-"))
            atexit.register(shutil.rmtree, corpus, ignore_errors=True)
            print(f"using a demo corpus generated in {corpus}")
            generate_corpus(corpus, n_utterances=24, seed=0)
    utts = read_corpus(corpus).utterances
    return corpus, utts


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("corpus", nargs="?", type=Path)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--demo", action="store_true", help="use a generated demo corpus")
    args = ap.parse_args(argv)

    corpus, utts = load(args.corpus, args.demo)
    from core.experiments.protocol import make_split
    split = make_split([u.recording.id for u in utts], seed=0)
    train_ids = set(split.train)
    db, _ = build_database([u for u in utts if u.recording.id in train_ids])
    test_utts = [u for u in utts if u.recording.id not in train_ids and u.alignment is not None]
    print(f"corpus {corpus}: {len(train_ids)} training utterances, {len(db)} trivisemes, "
          f"{len(db.channels)} channels {db.channels}")
    params = TreeParams()

    # scikit-learn peer: one DecisionTreeRegressor per channel, 10 outputs, one-hot context
    from sklearn.tree import DecisionTreeRegressor
    from core.baselines import ContextEncoder
    X = ContextEncoder().encode(db.triphones())
    Ys = [db.trajectories(c) for c in db.channels]

    def fit_sklearn():
        return [DecisionTreeRegressor(min_samples_leaf=params.min_occupancy, random_state=0).fit(X, y)
                for y in Ys]
    t_sk, sk = best_of(fit_sklearn, args.repeat)
    print(f"\nsklearn DecisionTreeRegressor, {len(db.channels)} channels: {t_sk:.3f} s "
          f"(leaves {[int(t.get_n_leaves()) for t in sk]})")

    print(f"\ntraining ({params}), best of {args.repeat}:")
    print(f"{'algorithm':10} {'time s':>8} {'vs sklearn':>10} {'target':>7}  leaves per channel")
    models = {}
    for alg in ALGORITHMS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            t, m = best_of(lambda: train(db, alg, params), args.repeat)
        models[alg] = m
        leaves = [len(tr.leaves) for tr in m.trees]
        print(f"{alg:10} {t:8.3f} {t / t_sk:9.2f}x {'ok' if t <= 2.0 else 'SLOW':>7}  {leaves}")

    print("\nsynthesis (md-cart model, test utterances), time per utterance:")
    m = models["md-cart"]
    for label, rate in (("25 Hz", 25.0), ("2.4 ms grid", 1 / GRID_STEP)):
        times, durs = [], []
        for u in test_utts:
            ph = u.alignment.phones
            dur = ph[-1].end - ph[0].start
            t, _ = best_of(lambda: synthesise(m, ph, rate=rate), max(5, args.repeat))
            times.append(t)
            durs.append(dur)
        times, durs = np.array(times), np.array(durs)
        rt = durs / times
        print(f"  {label:12} mean {times.mean() * 1e3:6.2f} ms for {durs.mean():.2f} s of speech: "
              f"{rt.mean():7.0f}x real time (min {rt.min():.0f}x) "
              f"{'ok' if rt.min() >= 500 else 'SLOW'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
