"""Fuzz every reader with many hostile inputs: count unexpected exceptions and slow cases.

Run: .venv/bin/python benchmarks/fuzz.py [--examples 10000] [--only textgrid,lab]
Prints, per reader, the examples run, how many were refused (BadInput/ProjectError) or accepted,
the unexpected exceptions (a bug each: their first samples are printed) and the slowest case.
Exit 1 if any reader had an unexpected exception or a case over 10 s. Writes only to a
temporary folder. The targets are shared with the CI test (tests/core/fuzz_targets.py).
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys
import time
import traceback
from pathlib import Path

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests" / "core")]

from hypothesis import HealthCheck, Phase, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import fuzz_targets as ft  # noqa: E402
from core.errors import BadInput, ProjectError  # noqa: E402

SLOW_S = 10.0


def fixtures(tmp: Path):
    """The seed model JSON, shape-key map JSON and fixture project."""
    from corrupt_rows import full_project
    from core.demo import generate_corpus
    from core.export import ShapeKeyMap
    from core.store import Project
    generate_corpus(tmp / "corpus", n_utterances=2, seed=4, size=(160, 120), with_audio=False)
    project = full_project(tmp / "p.vlab", tmp / "corpus")
    with Project.open(project) as p:
        model_json = p.load_model("md")
    return model_json, ShapeKeyMap.default().to_json(), project


def fuzz(target: ft.Target, n: int, tmp: Path) -> dict:
    """Run `n` examples of one target; never stops at a failure (every example is counted)."""
    stats = {"examples": 0, "refused": 0, "unexpected": 0, "max_s": 0.0, "samples": []}
    work = tmp / target.name
    work.mkdir()

    @settings(max_examples=n, deadline=None, database=None, phases=[Phase.generate],
              suppress_health_check=list(HealthCheck))
    @given(data=st.data())
    def run(data):
        value = data.draw(target.strategy())
        t0 = time.perf_counter()
        try:
            target.check(value, work)
        except (BadInput, ProjectError):      # a check lets these through only when right
            stats["refused"] += 1
        except Exception:                     # noqa: BLE001 - counting bugs is the point
            stats["unexpected"] += 1
            if len(stats["samples"]) < 3:
                stats["samples"].append((repr(value)[:300], traceback.format_exc(limit=-3)))
        stats["max_s"] = max(stats["max_s"], time.perf_counter() - t0)
        stats["examples"] += 1
    run()
    return stats


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--examples", type=int, default=10_000, help="examples per reader")
    ap.add_argument("--only", default="", help="comma-separated reader names")
    args = ap.parse_args(argv)
    tmp = ft.scratch()
    try:
        targets = ft.targets(*fixtures(tmp))
        only = {s for s in args.only.split(",") if s}
        bad = False
        print(f"{'reader':<14}{'examples':>10}{'unexpected':>12}{'slowest s':>11}{'wall s':>9}")
        for t in targets:
            if only and t.name not in only:
                continue
            t0 = time.perf_counter()
            s = fuzz(t, args.examples, tmp)
            wall = time.perf_counter() - t0
            print(f"{t.name:<14}{s['examples']:>10}{s['unexpected']:>12}{s['max_s']:>11.3f}"
                  f"{wall:>9.1f}", flush=True)
            for value, tb in s["samples"]:
                print(f"  example: {value}\n  {tb.strip()}".replace("\n", "\n  "))
            bad |= s["unexpected"] > 0 or s["max_s"] > SLOW_S
        return 1 if bad else 0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
