"""Boundary error of the automatic aligner against reference phone times.

Usage: python benchmarks/eval_alignment.py [--corpus DIR] [--emur DIR] [--n N] [--offset MS] [--json]

- `--corpus`: a folder in the corpus format with `corpus.json` (texts) and `<id>.TextGrid`
  (phones tier: the true times of ../shared/corpus/vtl-speaker-a's synthetic speech).
- `--emur`: the emuR `ae` demo (real speech, 20 kHz): transcripts in `<id>.txt`, hand-corrected
  phones in the `Phonetic` tier (SAMPA-style labels, mapped by resources/phones/sampa.json).
Phones are paired by edit distance (core.alignment_score), so boundaries of phones the aligner
labels differently still count. The aligner gets only the audio and the text.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from core.alignment import AlignOptions, align_audio  # noqa: E402
from core.alignment_score import BoundaryScore, boundary_errors  # noqa: E402
from core.textgrid_io import read_alignment  # noqa: E402

SHARED = Path(__file__).resolve().parents[2] / "shared"


def corpus_items(folder: Path, n: int | None = None) -> list[tuple[str, Path, str, Path]]:
    """(id, wav, text, TextGrid) of a corpus-format folder."""
    meta = json.loads((folder / "corpus.json").read_text(encoding="utf-8"))
    utts = meta["utterances"][:n] if n else meta["utterances"]
    return [(u["id"], folder / f"{u['id']}.wav", u["text"], folder / f"{u['id']}.TextGrid")
            for u in utts]


def emur_items(folder: Path, n: int | None = None) -> list[tuple[str, Path, str, Path]]:
    """(id, wav, text, TextGrid) of the emuR ae demo."""
    out = [(p.stem, p, p.with_suffix(".txt").read_text(encoding="utf-8").strip(),
            p.with_suffix(".TextGrid")) for p in sorted(folder.glob("*.wav"))]
    return out[:n] if n else out


def evaluate(items, phone_tier="phones", alphabet="xsampa", options: AlignOptions | None = None,
             verbose: bool = False) -> tuple[BoundaryScore, list[str]]:
    """Align each item and score it against its reference; returns the pooled score, failures."""
    total, failed = BoundaryScore.empty(), []
    for uid, wav, text, grid in items:
        ref = read_alignment(grid, phone_tier=phone_tier, alphabet=alphabet)
        try:
            hyp, _ = align_audio(wav, text, options=options)
        except Exception as exc:  # report and go on: a failure is part of the figure
            failed.append(f"{uid}: {exc}")
            continue
        s = boundary_errors(ref.phones, hyp.phones, ref.xmin, ref.xmax)
        if verbose:
            print(uid, json.dumps({k: round(v, 2) for k, v in s.summary().items()}))
        total = total + s
    return total, failed


def _line(name: str, score: BoundaryScore, failed: list[str], seconds: float) -> str:
    s = score.summary()
    if not s.get("n"):
        return f"{name}: no boundaries scored ({len(failed)} failed)"
    return (f"{name}: {s['n']} of {s['n_reference']} boundaries paired "
            f"({100 * s['coverage']:.1f} %), median {s['median_ms']:.1f} ms, "
            f"90 % {s['p90_ms']:.1f} ms, within 20 ms {100 * s['within_20ms']:.1f} %, "
            f"within 40 ms {100 * s['within_40ms']:.1f} %, bias {s['bias_ms']:+.1f} ms, "
            f"{len(failed)} failed, {seconds:.1f} s")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--corpus", default=str(SHARED / "corpus" / "vtl-speaker-a"))
    ap.add_argument("--emur", default=str(SHARED / "realdata" / "emuR_ae_demo"),
                    help="emuR ae demo folder ('' to skip)")
    ap.add_argument("--n", type=int, default=None, help="only the first N utterances")
    ap.add_argument("--offset", type=float, default=None, help="frame offset in ms")
    ap.add_argument("--json", action="store_true", help="print the summaries as JSON")
    ap.add_argument("-v", "--verbose", action="store_true", help="one line per utterance")
    args = ap.parse_args(argv)
    opt = AlignOptions() if args.offset is None else AlignOptions(frame_offset=args.offset / 1000)
    results = {}
    runs = []
    if args.corpus:
        runs.append(("corpus", Path(args.corpus), corpus_items, "phones", "xsampa"))
    if args.emur and Path(args.emur).is_dir():
        runs.append(("emur", Path(args.emur), emur_items, "Phonetic", "sampa"))
    for key, folder, items_fn, tier, alphabet in runs:
        t = time.time()
        score, failed = evaluate(items_fn(folder, args.n), tier, alphabet, opt, args.verbose)
        results[key] = dict(score.summary(), folder=str(folder), failed=failed,
                            seconds=round(time.time() - t, 1))
        if not args.json:
            print(_line(str(folder), score, failed, time.time() - t))
            for f in failed:
                print("  failed:", f)
    if args.json:
        print(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
