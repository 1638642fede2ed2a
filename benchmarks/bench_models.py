"""Every model family against DecisionTreeRegressor, measured in the same run (issue #10 targets).

For each corpus: the fixed repeat-safe split (seed 0, 10 % test, 12 subsets), every family at
its defaults trained on all training utterances and scored on the test set, under the thesis
protocol and the rest-pose protocol (each utterance minus its own leading-silence rest pose;
face size scaled to the training median). Prints RMSE ± sd, offset-removed RMSE, R², r, the
under-articulation index, each RMSE as a ratio to DecisionTreeRegressor's, the training CPU
time (one thread) and synthesis speed as multiples of real time.

  OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 \\
      .venv/bin/python benchmarks/bench_models.py [--corpus vtl grid] [--families a,b]
      [--set window.train_rate=50 ...]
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

from core.evaluation import evaluate, synthesise_any  # noqa: E402
from core.experiments.protocol import make_split, repeat_groups  # noqa: E402
from core.experiments.runner import prepare  # noqa: E402
from core.models import ALGORITHMS, BEST, make_params, train_model  # noqa: E402

SHARED = Path(os.environ.get("VISEMELAB_SHARED", REPO.parent / "shared"))
CORPORA = {"vtl": SHARED / "corpus" / "vtl-speaker-a", "grid": SHARED / "corpus" / "grid-s1"}
TARGETS = {"vtl": "best <= 0.80x DTR RMSE and under-articulation >= 0.95 (thesis protocol)",
           "grid": "best <= 0.95x DTR offset-removed RMSE (aim 0.90x), and no worse than DTR "
                   "on the thesis protocol"}


def _value(text: str):
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return text


def overrides(items) -> dict[str, dict]:
    """--set family.key=value pairs as {family: {key: value}}."""
    out: dict[str, dict] = {}
    for it in items or []:
        name, val = it.split("=", 1)
        fam, key = name.split(".", 1)
        out.setdefault(fam, {})[key] = _value(val)
    return out


def synth_speed(model, utts) -> tuple[float, float]:
    """(× real time at 25 Hz, × real time on the 2.4 ms evaluation grid), CPU time."""
    from core.evaluation import grid_times
    dur = sum(u.alignment.phones[-1].end - u.alignment.phones[0].start for u in utts)
    out = []
    for mode in ("25", "grid"):
        best = float("inf")
        for _ in range(3):
            t0 = time.process_time()
            for u in utts:
                ph = u.alignment.phones
                if mode == "25":
                    synthesise_any(model, ph, rate=25.0)
                else:
                    synthesise_any(model, ph, times=grid_times(ph[0].start, ph[-1].end))
            best = min(best, time.process_time() - t0)
        out.append(dur / max(best, 1e-9))
    return out[0], out[1]


def run_corpus(name: str, path: Path, families, sets, protocols=("thesis", "rest-pose")
               ) -> list[dict]:
    from core.sources import load_utterances
    utts = load_utterances(path)
    data = prepare(utts)
    split = make_split(data.ids, 0.1, 12, 0, groups=repeat_groups(data.utterances.values()))
    norm = prepare(list(data.utterances.values()), normalise=True, reference_ids=split.train)
    print(f"\n## {name}: {path.name}, {len(split.train)} train / {len(split.test)} test "
          f"(repeat-safe split, seed 0); load average {os.getloadavg()[0]:.1f}")
    rows = []
    for proto, d in (("thesis", data), ("rest-pose", norm)):
        if proto not in protocols:
            continue
        train = [d.utterances[i] for i in split.train]
        test = [d.utterances[i] for i in split.test]
        for alg in families:
            params = make_params(alg, **sets.get(alg, {}))
            t0 = time.process_time()
            model = train_model(alg, train, params, db=d.subset(split.train))
            cpu = time.process_time() - t0
            ev = evaluate(model, test, beta=d.beta)
            row = {"corpus": name, "protocol": proto, "algorithm": alg, "train_cpu_s": cpu,
                   **ev.summary()}
            if proto == "thesis":
                row["x_rt_25"], row["x_rt_grid"] = synth_speed(model, test)
            if alg == "blend":
                row["note"] = (f"blend ({proto}): UAI {row['uai']:.4f}; window weight per channel "
                               + " ".join(f"{c}={w:.2f}" for c, w in
                                          zip(model.channels, model.weight))
                               + f"; window occupancy {model.window.params.min_occupancy} "
                               f"(held-out MSE on halves "
                               f"{model.window.training.get('occupancy_on_halves')})")
            rows.append(row)
            print(f"  trained {proto}/{alg} in {cpu:.1f} s CPU", file=sys.stderr, flush=True)
    print_table(rows)
    return rows


def print_table(rows: list[dict]) -> None:
    for proto in dict.fromkeys(r["protocol"] for r in rows):
        mine = [r for r in rows if r["protocol"] == proto]
        peer = next((r for r in mine if r["algorithm"] == "dtr"), None)
        print(f"\nprotocol: {proto}")
        print(f"{'algorithm':<14}{'RMSE ± sd':>18}{'×DTR':>7}{'RMSE-off':>10}{'×DTR':>7}"
              f"{'R²':>8}{'r':>7}{'UAI':>7}{'train s':>9}{'×RT 25Hz':>10}{'×RT grid':>10}")
        for r in mine:
            ratio = r["rmse"] / peer["rmse"] if peer else float("nan")
            ratio_o = r["rmse_offset"] / peer["rmse_offset"] if peer else float("nan")
            tag = "*" if r["algorithm"] == BEST else " "
            rt = (f"{r['x_rt_25']:10.0f}{r['x_rt_grid']:10.0f}" if "x_rt_25" in r else "")
            print(f"{r['algorithm'] + tag:<14}{r['rmse']:10.4f} ± {r['rmse_std']:.4f}"
                  f"{ratio:7.3f}{r['rmse_offset']:10.4f}{ratio_o:7.3f}{r['r2']:8.3f}"
                  f"{r['r']:7.3f}{r['uai']:7.3f}{r['train_cpu_s']:9.1f}{rt}")
    print("(* = best; training is CPU seconds of one thread; ×RT = seconds of speech per "
          "second of synthesis CPU)")
    for r in rows:
        if r.get("note"):
            print(r["note"])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--corpus", nargs="+", default=["vtl", "grid"],
                    help="vtl, grid or corpus folders")
    ap.add_argument("--families", default=",".join(ALGORITHMS))
    ap.add_argument("--set", nargs="*", default=[], metavar="FAMILY.KEY=VALUE")
    ap.add_argument("--protocols", default="thesis,rest-pose")
    a = ap.parse_args(argv)
    fams = [f.strip() for f in a.families.split(",") if f.strip()]
    if "dtr" not in fams:
        fams.append("dtr")
    sets = overrides(a.set)
    print(f"# bench_models: families {', '.join(fams)}; best = {BEST}; overrides {sets}")
    for c in a.corpus:
        path = CORPORA.get(c, Path(c))
        if not path.exists():
            print(f"skipped {c}: {path} not found")
            continue
        run_corpus(c, path, fams, sets, tuple(a.protocols.split(",")))
        if c in TARGETS:
            print(f"target ({c}): {TARGETS[c]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
