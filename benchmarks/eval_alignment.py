"""Boundary error of the automatic aligner against reference TextGrids (vtl-speaker-a, emuR).

Usage: python benchmarks/eval_alignment.py [--corpus DIR] [--n N] [--emur DIR]
Prints the median and 90th percentile of |boundary error| over matched phone boundaries.
"""
from __future__ import annotations

import argparse
import difflib
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from core.alignment import align_audio  # noqa: E402
from core.model import SILENCE  # noqa: E402


def boundary_errors(ref, hyp) -> list[float]:
    """|Δt| of the boundaries between matched phone pairs (labels aligned with difflib)."""
    rl = [p.label for p in ref]
    hl = [p.label for p in hyp]
    sm = difflib.SequenceMatcher(a=rl, b=hl, autojunk=False)
    errs = []
    for block in sm.get_matching_blocks():
        for k in range(block.size):
            r, h = ref[block.a + k], hyp[block.b + k]
            if r.label == SILENCE and (block.a + k == 0):
                errs.append(abs(r.end - h.end))      # only the end of a leading silence
                continue
            errs.append(abs(r.start - h.start))
    return errs


def eval_corpus(folder: Path, n: int | None) -> np.ndarray:
    from core.textgrid_io import read_alignment
    meta = json.loads((folder / "corpus.json").read_text())
    utts = meta["utterances"][:n] if n else meta["utterances"]
    errs: list[float] = []
    for u in utts:
        ref = read_alignment(folder / f"{u['id']}.TextGrid")
        hyp, _ = align_audio(folder / f"{u['id']}.wav", u["text"])
        errs += boundary_errors(ref.phones, hyp.phones)
    return np.asarray(errs)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--corpus", default=str(Path(__file__).resolve().parents[2] / "shared/corpus/vtl-speaker-a"))
    ap.add_argument("--n", type=int, default=None)
    args = ap.parse_args()
    t = time.time()
    e = eval_corpus(Path(args.corpus), args.n)
    print(f"{args.corpus}: {len(e)} boundaries, median {1000*np.median(e):.1f} ms, "
          f"90% {1000*np.percentile(e, 90):.1f} ms, within 20 ms {100*np.mean(e <= 0.02):.1f}%, "
          f"{time.time()-t:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
