"""Calibration from hand alignments (core.alignment.calibrate), measured on held-out recordings.

Usage: python benchmarks/eval_alignment_calibration.py [--corpus DIR] [--realdata DIR]
                                                       [--draws N] [--seed S] [--cache DIR] [--json]

For each data set every recording is aligned once (pocketsphinx + refinement, as `visemelab
align`), then, for each K and each of several random draws (fixed seed), the calibration is
fitted on K recordings, whose reference phones play the hand-made alignments, and applied to the
automatic alignments of the *other* recordings only; the boundary error there (share within
20 ms, median |error|) is reported before (uncalibrated) and after, pooled over the draws.

Data: vtl-speaker-a (120 utterances; reference = the synthesiser's phone times), K = 5, 10, 20, 40;
the emuR ae demo (7 utterances, hand-corrected labels), K = 3 and 5, every subset (35 and 21).
Variants: the levels below the class (direction; manners either side; and phones either side)
and the shrinkage prior (weight n / (n + prior)); the per-class figures of the default.
Last, a calibration fitted on one corpus applied to the other: why a constant does not transfer.
`--cache DIR` keeps the automatic alignments as JSON between runs (delete it after changing the
aligner). The helpers (data sets, scoring) are benchmarks/eval_alignment.py's.
"""
from __future__ import annotations

import argparse
import itertools
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from eval_alignment import CLASSES, SHARED, corpus_items, emur_items, phone_class  # noqa: E402

from core.alignment import align_samples  # noqa: E402
from core.alignment.calibrate import apply_calibration, fit_calibration  # noqa: E402
from core.alignment.score import BoundaryScore, boundary_errors  # noqa: E402
from core.model import Alignment, Interval  # noqa: E402


def automatic(items, cache: Path | None, name: str) -> tuple[list, list, list]:
    """(ids, references, automatic alignments) of the items that aligned; each aligned once."""
    ids, refs, hyps = [], [], []
    folder = cache / name.split()[0] if cache else None
    if folder:
        folder.mkdir(parents=True, exist_ok=True)
    for it in items:
        f = folder / f"{it.uid}.json" if folder else None
        try:
            ref = it.reference()
            if f and f.is_file():
                d = json.loads(f.read_text(encoding="utf-8"))
                hyp = Alignment([Interval(*p) for p in d["phones"]], [], d["xmin"], d["xmax"])
            else:
                hyp, _ = align_samples(it.samples(), it.text, source=it.uid)
                if f:
                    f.write_text(json.dumps({"xmin": hyp.xmin, "xmax": hyp.xmax, "phones": [
                        [p.start, p.end, p.label] for p in hyp.phones]}), encoding="utf-8")
        except Exception as exc:   # a failure is reported, not hidden
            print(f"  {it.uid}: failed: {exc}", file=sys.stderr)
            continue
        ids.append(it.uid)
        refs.append(ref)
        hyps.append(hyp)
    return ids, refs, hyps


def score(refs, hyps) -> BoundaryScore:
    s = BoundaryScore.empty()
    for r, h in zip(refs, hyps):
        s = s + boundary_errors(r.phones, h.phones, r.xmin, r.xmax)
    return s


def figures(s: BoundaryScore) -> dict:
    a = s.abs_ms
    return {"n": int(len(a)), "within_20ms": round(100 * float(np.mean(a <= 20)), 1),
            "median_ms": round(float(np.median(a)), 1),
            "bias_ms": round(float(np.mean(s.errors)) * 1000, 1)}


def by_class(s: BoundaryScore) -> dict:
    """Figures per class of the reference labels either side (eval_alignment's phone_class)."""
    cls = np.array([phone_class(*lab) for lab in s.labels])
    return {c: figures(BoundaryScore(s.errors[cls == c], int(np.sum(cls == c)),
                                     [lab for lab, k in zip(s.labels, cls) if k == c]))
            for c in CLASSES if np.any(cls == c)}


def draws_of(n: int, k: int, n_draws: int, rng) -> list[tuple[int, ...]]:
    """Every k-subset when there are at most n_draws of them, else n_draws random ones."""
    from math import comb
    if comb(n, k) <= max(n_draws, 50):
        return list(itertools.combinations(range(n), k))
    return [tuple(sorted(rng.choice(n, k, replace=False))) for _ in range(n_draws)]


def held_out(refs, hyps, ks, n_draws, seed, variants) -> dict:
    """{variant: {K: figures before / after, pooled over the draws' held-out recordings}}."""
    out: dict = {}
    for vname, kw in variants.items():
        out[vname] = {}
        for k in ks:
            rng = np.random.default_rng(seed)      # the same draws for every variant
            before, after = BoundaryScore.empty(), BoundaryScore.empty()
            per_draw = []
            draws = draws_of(len(refs), k, n_draws, rng)
            for train in draws:
                cal = fit_calibration([(refs[i], hyps[i]) for i in train], **kw)
                test = [i for i in range(len(refs)) if i not in train]
                b = score([refs[i] for i in test], [hyps[i] for i in test])
                a = score([refs[i] for i in test],
                          [apply_calibration(hyps[i], cal) for i in test])
                before, after = before + b, after + a
                per_draw.append(figures(a)["within_20ms"] - figures(b)["within_20ms"])
            out[vname][k] = {"draws": len(draws), "before": figures(before),
                             "after": figures(after), "before_by_class": by_class(before),
                             "after_by_class": by_class(after),
                             "gain_pp_min": round(min(per_draw), 1),
                             "gain_pp_max": round(max(per_draw), 1)}
    return out


VARIANTS = {
    "class, prior 1": {"prior": 1.0, "detail": "class"},
    "class, prior 10": {"prior": 10.0, "detail": "class"},
    "class x direction, prior 1": {"prior": 1.0, "detail": "direction"},
    "class x manners either side, prior 1": {"prior": 1.0, "detail": "manner"},
    "class x manners x phones either side, prior 0 (no shrinkage)": {"prior": 0.0,
                                                                      "detail": "phone"},
    "class x manners x phones either side, prior 1 (default)": {"prior": 1.0, "detail": "phone"},
    "class x manners x phones either side, prior 3": {"prior": 3.0, "detail": "phone"},
    "class x manners x phones either side, prior 10": {"prior": 10.0, "detail": "phone"},
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--corpus", default=str(SHARED / "corpus" / "vtl-speaker-a"),
                    help="corpus-format folder with true phone times ('' to skip)")
    ap.add_argument("--realdata", default=str(SHARED / "realdata"),
                    help="../shared/realdata, for the emuR ae demo ('' to skip)")
    ap.add_argument("--draws", type=int, default=10,
                    help="random draws of the calibration recordings per K (default 10)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the draws (default 0)")
    ap.add_argument("--cache", default=None, metavar="DIR",
                    help="keep the automatic alignments here as JSON between runs")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = ap.parse_args(argv)
    cache = Path(args.cache) if args.cache else None
    sets = []
    if args.corpus and (Path(args.corpus) / "corpus.json").is_file():
        sets.append((Path(args.corpus).name, corpus_items(Path(args.corpus)), (5, 10, 20, 40)))
    if args.realdata and (Path(args.realdata) / "emuR_ae_demo").is_dir():
        sets.append(("emuR ae (hand labels)", emur_items(Path(args.realdata) / "emuR_ae_demo"),
                     (3, 5)))
    results: dict = {}
    data = {}
    for name, items, ks in sets:
        ids, refs, hyps = automatic(items, cache, name)
        data[name] = (refs, hyps)
        res = {"recordings": len(ids), "all, uncalibrated": figures(score(refs, hyps)),
               "held_out": held_out(refs, hyps, ks, args.draws, args.seed, VARIANTS)}
        results[name] = res
        if not args.json:
            a = res["all, uncalibrated"]
            print(f"{name}: {len(ids)} recordings, {a['n']} boundaries, uncalibrated "
                  f"{a['within_20ms']:.1f} % within 20 ms, median {a['median_ms']:.1f} ms, "
                  f"bias {a['bias_ms']:+.1f} ms")
            for vname, byk in res["held_out"].items():
                print(f"  {vname}")
                for k, v in byk.items():
                    b, f = v["before"], v["after"]
                    print(f"    K {k:2d} ({v['draws']:2d} draws, {b['n']:5d} held-out boundary "
                          f"scores): within 20 ms {b['within_20ms']:5.1f} -> "
                          f"{f['within_20ms']:5.1f} % (per draw {v['gain_pp_min']:+.1f} .. {v['gain_pp_max']:+.1f} pp), "
                          f"median {b['median_ms']:4.1f} -> {f['median_ms']:4.1f} ms, bias "
                          f"{b['bias_ms']:+.1f} -> {f['bias_ms']:+.1f} ms")
                    if "(default)" in vname:
                        for c, cb in v["before_by_class"].items():
                            ca = v["after_by_class"][c]
                            print(f"        {c:16s} n {cb['n']:5d}: within 20 ms "
                                  f"{cb['within_20ms']:5.1f} -> {ca['within_20ms']:5.1f} %, "
                                  f"median {cb['median_ms']:4.1f} -> {ca['median_ms']:4.1f} ms, "
                                  f"bias {cb['bias_ms']:+.1f} -> {ca['bias_ms']:+.1f} ms")
    names = list(data)
    for src, dst in itertools.permutations(names, 2):   # a convention does not transfer
        cal = fit_calibration(list(zip(*data[src])))
        refs, hyps = data[dst]
        b = figures(score(refs, hyps))
        a = figures(score(refs, [apply_calibration(h, cal) for h in hyps]))
        results[f"fitted on {src}, applied to {dst}"] = {"before": b, "after": a}
        if not args.json:
            print(f"fitted on all of {src}, applied to {dst}: within 20 ms "
                  f"{b['within_20ms']:.1f} -> {a['within_20ms']:.1f} %, median "
                  f"{b['median_ms']:.1f} -> {a['median_ms']:.1f} ms")
            for line in cal.describe(levels=0):
                print("    " + line)
    if args.json:
        print(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
