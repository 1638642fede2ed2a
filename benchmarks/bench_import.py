"""Benchmark: import a corpus folder into a fresh project and build its viseme database.

    .venv/bin/python benchmarks/bench_import.py [CORPUS_DIR ...]

Default: ../shared/corpus/vtl-speaker-a (acceptance: import + build ≤ 10 s) and grid-s1.
Baseline measured in the same run: just reading the raw CSV files with numpy.
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from core.model import N_POINTS  # noqa: E402
from core.project_ops import build_database, import_corpus, project_info  # noqa: E402
from core.store import Project  # noqa: E402

DEFAULT = [REPO.parent / "shared" / "corpus" / "vtl-speaker-a", REPO.parent / "shared" / "corpus" / "grid-s1"]


def numpy_baseline(folder: Path) -> float:
    """Seconds to read every <id>.features.csv and <id>.markers.csv with numpy alone."""
    t = time.perf_counter()
    for p in sorted(folder.glob("*.features.csv")) + sorted(folder.glob("*.markers.csv")):
        np.genfromtxt(p, delimiter=",", skip_header=1)
    return time.perf_counter() - t


def bench(folder: Path) -> dict:
    base = numpy_baseline(folder)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        with Project.create(Path(tmp) / "bench.vlab") as proj:
            rep = import_corpus(proj, folder)
            t1 = time.perf_counter()
            b = build_database(proj)
            t2 = time.perf_counter()
            db = proj.load_viseme_db()
            info = project_info(proj)
    shapes = {t.traj.shape for t in db.items}
    return dict(folder=folder.name, utterances=rep.n_utterances, phones=rep.n_phones,
                trivisemes=b.n_trivisemes, skipped_missing=b.skipped_missing_data,
                skipped_past_end=b.skipped_past_end, shapes=sorted(shapes),
                channels=len(db.channels), import_s=t1 - t0, read_s=rep.read_seconds,
                write_s=rep.write_seconds, build_s=t2 - t1, total_s=t2 - t0, numpy_csv_s=base,
                distinct_triphones=info.get("n_distinct_triphones"), problems=len(rep.problems))


def main(argv: list[str]) -> int:
    folders = [Path(a) for a in argv] or [f for f in DEFAULT if f.exists()]
    if not folders:
        print("no corpus found (../shared is absent); pass CORPUS_DIR")
        return 2
    for f in folders:
        r = bench(f)
        ok = r["total_s"] <= 10.0 and r["shapes"] == [(r["channels"], N_POINTS)]
        print(f"{r['folder']}: {r['utterances']} utterances, {r['phones']} phones, "
              f"{r['trivisemes']} trivisemes (left out: {r['skipped_missing']} missing data, "
              f"{r['skipped_past_end']} past end), {r['distinct_triphones']} distinct triphones, "
              f"shapes {r['shapes']}")
        print(f"  import {r['import_s']:.2f} s (read+validate {r['read_s']:.2f} s, write "
              f"{r['write_s']:.2f} s) + build-db {r['build_s']:.2f} s = {r['total_s']:.2f} s "
              f"[{'OK' if ok else 'FAIL'} vs 10 s]; baseline numpy CSV read {r['numpy_csv_s']:.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
