"""Inner cross-validation on the training utterances only: how `best` and the defaults were chosen.

The fixed repeat-safe split (seed 0, 10 % test, 12 subsets) of a corpus; the 12 training
subsets are dealt into 3 folds (subset k goes to fold k mod 3, so repeated sentences stay
together); every candidate is trained on two folds and scores the third. The test utterances
are never loaded into a model or a score. Each candidate's held-out tracks (on the 2.4 ms
evaluation grid) are cached as npz in --cache, so weighted pairs (`--pairs a+b`) are scored
without training again. Prints RMSE, offset-removed RMSE and UAI, each RMSE as a ratio to
DecisionTreeRegressor's in the same folds.

  OMP_NUM_THREADS=1 .venv/bin/python benchmarks/cv_models.py --corpus grid \\
      --candidates "dtr;trivi-forest;window;window,normalise=none;blend" \\
      --cache /tmp/cv-grid [--pairs window+trivi-forest]
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")
REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402

from benchmarks.bench_models import CORPORA, _value  # noqa: E402
from core.evaluation import channel_scores, grid_times, interp_no_fill, synthesise_any  # noqa: E402
from core.experiments.protocol import make_split, repeat_groups  # noqa: E402
from core.experiments.runner import prepare  # noqa: E402
from core.model import FeatureTrack  # noqa: E402
from core.models import make_params, train_model  # noqa: E402

N_FOLDS = 3


def parse(candidate: str) -> tuple[str, dict]:
    """"family,key=value,..." → (family, settings)."""
    alg, *kv = candidate.split(",")
    return alg, {k: _value(v) for k, v in (x.split("=", 1) for x in kv)}


def cache_name(candidate: str) -> str:
    return candidate.replace(",", "_").replace("=", "") + ".npz"


def folds(split) -> list[tuple[list[str], list[str]]]:
    out = []
    for k in range(N_FOLDS):
        test = sorted(i for j, s in enumerate(split.subsets) if j % N_FOLDS == k for i in s)
        train = sorted(i for j, s in enumerate(split.subsets) if j % N_FOLDS != k for i in s)
        out.append((train, test))
    return out


def held_out_tracks(data, split, candidate: str) -> dict[str, np.ndarray]:
    """{uid: synthesised (T, C)} and {"y/" + uid: measured} of every fold's held-out utterances."""
    alg, sets = parse(candidate)
    out = {}
    for train, test in folds(split):
        m = train_model(alg, [data.utterances[i] for i in train], make_params(alg, **sets),
                        db=data.subset(train))
        for uid in test:
            u = data.utterances[uid]
            ph = u.alignment.phones
            g = grid_times(ph[0].start, ph[-1].end)
            s = synthesise_any(m, ph, beta=data.beta, times=g)
            f = u.features
            idx = [f.channels.index(c) for c in m.channels]
            out[uid] = interp_no_fill(s, g).astype(np.float32)
            out["y/" + uid] = interp_no_fill(
                FeatureTrack(tuple(m.channels), f.times, f.values[:, idx]), g).astype(np.float32)
    return out


def score(preds: list[np.ndarray], ys: list[np.ndarray]) -> tuple[float, float, float]:
    """(RMSE, offset-removed RMSE, UAI): mean over utterances of the channel means."""
    rm, ro, ua = [], [], []
    for s, y in zip(preds, ys):
        sc = [channel_scores(s[:, c], y[:, c]) for c in range(s.shape[1])]
        rm.append(np.nanmean([x["rmse"] for x in sc]))
        ro.append(np.nanmean([x["rmse_offset"] for x in sc]))
        ua.append(np.nanmean([x["uai"] for x in sc]))
    return float(np.mean(rm)), float(np.mean(ro)), float(np.mean(ua))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--corpus", default="grid", help="vtl, grid or a corpus folder")
    ap.add_argument("--candidates", default="dtr;trivi-forest;window;blend",
                    help="family[,key=value...] separated by ';' (dtr is always added)")
    ap.add_argument("--cache", required=True, help="folder for the held-out tracks (npz)")
    ap.add_argument("--pairs", nargs="*", default=[], metavar="A+B",
                    help="also score w·A + (1-w)·B for w = 0.3 … 0.7 (cache names)")
    a = ap.parse_args(argv)
    from core.sources import load_utterances
    path = CORPORA.get(a.corpus, Path(a.corpus))
    data = prepare(load_utterances(path))
    split = make_split(data.ids, 0.1, 12, 0, groups=repeat_groups(data.utterances.values()))
    cache = Path(a.cache)
    cache.mkdir(parents=True, exist_ok=True)
    cands = [c for c in a.candidates.split(";") if c]
    if "dtr" not in cands:
        cands.insert(0, "dtr")
    print(f"# cv_models: {path.name}, {len(split.train)} training utterances in {N_FOLDS} "
          f"repeat-safe folds (the {len(split.test)} test utterances unused); "
          f"load average {os.getloadavg()[0]:.1f}")
    tracks = {}
    for c in cands:
        f = cache / cache_name(c)
        if not f.exists():
            t0 = time.process_time()
            arrays = held_out_tracks(data, split, c)
            np.savez(f, **arrays)
            print(f"  {c}: {N_FOLDS} folds trained in {time.process_time() - t0:.1f} s CPU",
                  file=sys.stderr, flush=True)
        with np.load(f, allow_pickle=False) as z:
            tracks[cache_name(c)[:-4]] = {k: z[k] for k in z.files}
    ids = sorted(k for k in tracks["dtr"] if not k.startswith("y/"))
    ys = [tracks["dtr"]["y/" + i] for i in ids]
    base = score([tracks["dtr"][i] for i in ids], ys)
    print(f"{'candidate':<52}{'RMSE':>8}{'×DTR':>7}{'RMSE-off':>10}{'×DTR':>7}{'UAI':>7}")

    def line(name, s):
        print(f"{name:<52}{s[0]:8.4f}{s[0] / base[0]:7.3f}{s[1]:10.4f}{s[1] / base[1]:7.3f}"
              f"{s[2]:7.3f}")
    for name, tr in tracks.items():
        line(name, score([tr[i] for i in ids], ys))
    for p in a.pairs:
        x, z = p.split("+")
        for w in (0.3, 0.5, 0.7):
            line(f"{w:.1f}·{x} + {1 - w:.1f}·{z}",
                 score([w * tracks[x][i] + (1 - w) * tracks[z][i] for i in ids], ys))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
