"""Boundary error, by phone class, and confidence AUC of the automatic aligner; speed per recording.

Usage: python benchmarks/eval_alignment.py [--corpus DIR] [--realdata DIR] [--n N] [--no-refine]
                                           [--fit-confidence [--write-model PATH]] [--landmarks]
                                           [--json] [-v]

Data (each skipped when absent; the aligner gets only the audio and the text):
- `--corpus`: a corpus-format folder (corpus.json texts, `<id>.TextGrid` phones): by default
  ../shared/corpus/vtl-speaker-a, whose phone times are the synthesiser's ground truth.
- `--realdata`: ../shared/realdata: the emuR `ae` demo (hand-corrected `Phonetic` tier, SAMPA),
  MOCHA-TIMIT fsew0_001 (`.lab` phones), the two Haskins IEEE sentences (phones in the .mat).
  MOCHA's and Haskins' phones are the corpora's own labels (automatic alignment, corrected by
  the corpus makers where they were), so they are a second opinion rather than ground truth;
  and the XRMB JW11 "sa sa ..." task (`.lab` phones of XRMBtools).
Phones are paired by edit distance (core.alignment.score); a boundary's class comes from the
reference labels either side (stop release, fricative onset, vowel–vowel, nasal, other). The AUC
is that of (1 − confidence of the phone starting at the boundary) for errors over 20 ms.
`--no-refine` gives the aligner without the change-point pass (the figures before it).
`--fit-confidence` fits the per-phone confidence model (logistic regression, core.alignment.
confidence) on the first data set and reports its AUC there cross-validated by utterance and on
every other data set held out (then the same fitted on the second data set); `--write-model` stores it (resources/alignment/confidence.json is
written so). `--landmarks` measures, without the aligner, where the acoustic landmarks (energy
steps) sit relative to each data set's reference boundaries: the labelling convention.
`--witness` adds the video witness on the corpus: bilabial boundaries before and after snapping
to the lips of `<id>.markers.csv` (video rate); benchmarks/witness_offsets.py measures the video
against the reference boundaries without the aligner.
Speed: seconds of audio aligned per second (decoding, refinement, confidence), wall clock and
process CPU time (the latter is what one core gives on a loaded machine), one thread.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from core.alignment import AlignOptions, align_samples, load_audio_16k  # noqa: E402
from core.alignment.refine import RefineOptions  # noqa: E402
from core.alignment.score import BoundaryScore, auc, boundary_errors, pair_phones  # noqa: E402
from core.model import Alignment  # noqa: E402
from core.textgrid_io import read_alignment  # noqa: E402

SHARED = Path(os.environ.get("VISEMELAB_SHARED", Path(__file__).resolve().parents[2] / "shared"))
CLASSES = ("stop release", "fricative onset", "vowel-vowel", "nasal", "other")


@dataclass
class Item:
    """One recording to align: its id, a loader of 16 kHz int16 samples, text and reference."""

    uid: str
    samples: object            # callable () -> np.ndarray
    text: str
    reference: object          # callable () -> Alignment


def corpus_items(folder: Path, n: int | None = None) -> list[Item]:
    """Items of a corpus-format folder."""
    meta = json.loads((folder / "corpus.json").read_text(encoding="utf-8"))
    utts = meta["utterances"][:n] if n else meta["utterances"]
    return [Item(u["id"], lambda w=folder / f"{u['id']}.wav": load_audio_16k(w), u["text"],
                 lambda g=folder / f"{u['id']}.TextGrid": read_alignment(g)) for u in utts]


def emur_items(folder: Path, n: int | None = None) -> list[Item]:
    """Items of the emuR ae demo (hand-corrected Phonetic tier, SAMPA-style labels)."""
    out = [Item(p.stem, lambda w=p: load_audio_16k(w),
                p.with_suffix(".txt").read_text(encoding="utf-8").strip(),
                lambda g=p.with_suffix(".TextGrid"): read_alignment(g, phone_tier="Phonetic",
                                                                    alphabet="sampa"))
           for p in sorted(folder.glob("*.wav"))]
    return out[:n] if n else out


def mocha_items(folder: Path) -> list[Item]:
    """MOCHA-TIMIT fsew0_001 with its .lab phones."""
    from core.importers.mocha import read_mocha
    return [Item("fsew0_001", lambda: load_audio_16k(folder / "fsew0_001.wav"),
                 "This was easy for us.",
                 lambda: read_mocha(folder / "fsew0_001.ema").utterance.alignment)]


def haskins_items(folder: Path) -> list[Item]:
    """The Haskins IEEE sentences: audio and ARPAbet phones inside the .mat files."""
    import scipy.io

    from core.alignment import to_16k_int16
    from core.importers.haskins import read_haskins

    def audio(p):
        arr = scipy.io.loadmat(str(p), squeeze_me=True, struct_as_record=False)
        a = next(e for e in next(iter(v for k, v in arr.items() if not k.startswith("__")))
                 if str(e.NAME).upper() == "AUDIO")
        x = np.asarray(a.SIGNAL, dtype=float).ravel()
        return to_16k_int16(x / (np.max(np.abs(x)) + 1e-12) * 0.9, int(a.SRATE), str(p))
    return [Item(p.stem, lambda p=p: audio(p), "The birch canoe slid on the smooth planks.",
                 lambda p=p: read_haskins(p).utterance.alignment)
            for p in sorted(folder.glob("*.mat"))]


def xrmb_items(folder: Path) -> list[Item]:
    """X-ray Microbeam JW11 tp005: nine "sa" syllables, with the XRMBtools phone labels."""
    from core.importers.xrmb import read_xrmb
    return [Item("jw11_tp005", lambda: load_audio_16k(folder / "jw11_tp005.wav"),
                 " ".join(["sa"] * 9),
                 lambda: read_xrmb(folder / "jw11_tp005.txy").utterance.alignment)]


def _inventory():
    from core.phonetics.inventory import _default_inventory
    return _default_inventory()


def phone_class(left: str, right: str, inv=None) -> str:
    """The class of the boundary between reference phones `left` and `right` (the calibration's)."""
    from core.alignment.calibrate import boundary_class
    return boundary_class(left, right, inv)


@dataclass
class Result:
    """Pooled boundary score, per-class scores, confidences of the paired boundaries, timings."""

    score: BoundaryScore
    by_class: dict
    conf: list
    align_s: float
    audio_s: float
    cpu_s: float
    failed: list
    features: list


def evaluate(items: list[Item], options: AlignOptions | None = None, verbose: bool = False,
             keep_features: bool = False) -> Result:
    """Align each item and score it against its reference."""
    inv = _inventory()
    res = Result(BoundaryScore.empty(), {c: BoundaryScore.empty() for c in CLASSES}, [], 0.0, 0.0,
                 0.0, [], [])
    for it in items:
        try:
            ref: Alignment = it.reference()
            x = it.samples()
            t0, c0 = time.perf_counter(), time.process_time()
            hyp, report = align_samples(x, it.text, source=it.uid, options=options)
            res.align_s += time.perf_counter() - t0
            res.cpu_s += time.process_time() - c0
            res.audio_s += len(x) / 16000
        except Exception as exc:  # report and go on: a failure is part of the figure
            res.failed.append(f"{it.uid}: {exc}")
            continue
        s = boundary_errors(ref.phones, hyp.phones, ref.xmin, ref.xmax)
        res.score = res.score + s
        pairs = [(i, j) for i, j in pair_phones([p.label for p in ref.phones],
                                                [p.label for p in hyp.phones])
                 if ref.xmin + 1e-6 < ref.phones[i].start < ref.xmax - 1e-6]
        for (i, j), err, lab in zip(pairs, s.errors, s.labels):
            c = phone_class(*lab, inv)
            res.by_class[c] = res.by_class[c] + BoundaryScore(np.array([err]), 1, [lab])
            res.conf.append(report.confidence[j])
        if keep_features:
            res.features.append((hyp, report, pairs, s.errors))
        if verbose:
            print(" ", it.uid, json.dumps({k: round(v, 2) for k, v in s.summary().items()}))
    return res


def summary(res: Result) -> dict:
    """The figures of one data set."""
    out = dict(res.score.summary())
    out["failed"] = res.failed
    out["by_class"] = {c: {k: v for k, v in s.summary().items()
                           if k in ("n", "median_ms", "within_20ms", "bias_ms")}
                       for c, s in res.by_class.items() if len(s.errors)}
    if res.conf:
        err = res.score.abs_ms > 20.0
        out["auc_over_20ms"] = auc(1.0 - np.asarray(res.conf), err)
    out["x_real_time"] = res.audio_s / res.align_s if res.align_s else None
    out["x_real_time_cpu"] = res.audio_s / res.cpu_s if res.cpu_s else None
    return out


def _fitted_on(name: str) -> bool:
    """Whether the shipped confidence model was fitted on the data set called `name`."""
    from core.alignment.confidence import load_model
    return str(load_model().meta.get("fitted_on", "")).startswith(name + ":")


def _print(name: str, s: dict) -> None:
    if not s.get("n"):
        print(f"{name}: no boundaries scored; failed: {s.get('failed')}")
        return
    print(f"{name}: {s['n']} of {s['n_reference']} boundaries, median {s['median_ms']:.1f} ms, "
          f"90 % {s['p90_ms']:.1f} ms, within 20 ms {100 * s['within_20ms']:.1f} %, "
          f"bias {s['bias_ms']:+.1f} ms, AUC {s.get('auc_over_20ms', float('nan')):.3f}"
          f"{' (in-sample)' if _fitted_on(name) else ''}, "
          f"{s['x_real_time']:.1f}x real time ({s['x_real_time_cpu']:.1f}x in CPU time), "
          f"{len(s['failed'])} failed")
    for c, v in s["by_class"].items():
        print(f"    {c:16s} n {v['n']:4d}  median {v['median_ms']:5.1f} ms  within 20 ms "
              f"{100 * v['within_20ms']:5.1f} %  bias {v['bias_ms']:+5.1f} ms")


MODEL_FEATURES = ["log_peak", "local", "contrast", "gain", "sharp", "moved", "score_min",
                  "score_rel", "score_diff", "short", "log_dur_right", "log_dur_left", "agree",
                  "energy_step", "z_left", "z_right", "z_min", "z_abs", "spread",
                  "spread_low_high", "low_step", "high_step", "off_low", "off_high", "off_flux",
                  "off_median"]
"""The confidence model's features (core.alignment.confidence.RAW_FEATURES and DERIVED names)."""
CV_FOLDS = 5


def boundary_rows(res: Result) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Raw confidence features of every scored boundary, whether it is > 20 ms off, and the index
    of its utterance (rows of the phone that starts at the boundary; phone 0 takes phone 1's)."""
    rows, ys, groups = [], [], []
    for u, (hyp, report, pairs, errors) in enumerate(res.features):
        for (i, j), e in zip(pairs, errors):
            jj = j if j > 0 else 1
            if jj < len(report.features):
                rows.append(report.features[jj])
                ys.append(abs(e) * 1000 > 20.0)
                groups.append(u)
    from core.alignment.confidence import RAW_FEATURES
    return (np.asarray(rows).reshape(-1, len(RAW_FEATURES)), np.asarray(ys, bool),
            np.asarray(groups, int))


def fit_confidence(data: dict[str, tuple], train: str, write: str | None = None) -> dict:
    """Fit the confidence model on `train` (utterance-grouped cross-validation AUC there), apply
    it to the other data sets (held-out AUC), and write it as JSON when `write` is given."""
    from core.alignment.confidence import ConfidenceModel

    X, y, g = data[train]
    cv = np.zeros(len(y))
    for k in range(CV_FOLDS):
        test = g % CV_FOLDS == k
        if test.any() and (~test).any():
            m = ConfidenceModel.fit(X[~test], y[~test], MODEL_FEATURES)
            cv[test] = m.error_probability(X[test])
    out = {f"{train} (cross-validated by utterance, {CV_FOLDS} folds)": auc(cv, y)}
    model = ConfidenceModel.fit(X, y, MODEL_FEATURES)
    for name, (Xo, yo, _) in data.items():
        if name != train and len(yo):
            out[f"{name} (held out)"] = auc(model.error_probability(Xo), yo)
    out = {k: round(float(v), 3) for k, v in out.items()}
    for k, v in out.items():
        print(f"confidence AUC, fitted on {train}: {k}: {v:.3f}")
    if write:
        model.meta = {"fitted_on": f"{train}: {len(y)} boundaries, {int(y.sum())} over 20 ms",
                      "auc_of_error_probability_for_errors_over_20ms": out,
                      "learner": "sklearn LogisticRegression(C=1.0), standardised features"}
        Path(write).write_text(json.dumps(model.to_json(), indent=1) + "\n", encoding="utf-8")
        print("wrote", write)
    return out


LANDMARK_KINDS = {
    "sil -> speech, overall energy rise": ("sil", "speech", slice(None), +1),
    "speech -> sil, overall energy fall": ("speech", "sil", slice(None), -1),
    "vowel -> fricative, high-band rise": ("vowel", "fricative", (17, 24), +1),
    "fricative -> vowel, high-band fall": ("fricative", "vowel", (17, 24), -1),
    "stop -> vowel, low-band rise (voicing)": ("stop", "vowel", (0, 4), +1),
    "vowel -> stop, overall energy fall": ("vowel", "stop", slice(None), -1),
}


def landmark_offsets(items: list[Item]) -> dict:
    """Where the acoustic landmark sits relative to the reference boundaries, per kind of
    boundary: the steepest step of the reference-locked mean band energy within ±40 ms (ms,
    positive = the landmark comes after the reference boundary). No aligner involved."""
    from core.alignment.refine import log_mel
    inv = _inventory()

    def kind(lab):
        if lab == "sil":
            return "sil"
        for a in ("vowel", "fricative", "stop"):
            try:
                if inv.has(lab, a):
                    return a
            except Exception:
                pass
        return "speech-other"
    acc: dict[str, list] = {k: [] for k in LANDMARK_KINDS}
    for it in items:
        ref = it.reference()
        mel = log_mel(it.samples())
        for i in range(1, len(ref.phones)):
            kl, kr = kind(ref.phones[i - 1].label), kind(ref.phones[i].label)
            c = int(round(ref.phones[i].start * 1000))
            if c < 40 or c + 41 > len(mel):
                continue
            for name, (l, r, bands, _) in LANDMARK_KINDS.items():
                if (l == kl or (l == "speech" and kl != "sil")) and \
                        (r == kr or (r == "speech" and kr != "sil")):
                    sl = bands if isinstance(bands, slice) else slice(*bands)
                    e = np.logaddexp.reduce(mel[c - 40:c + 41, sl], axis=1)
                    acc[name].append(e - e.mean())
    out = {}
    for name, v in acc.items():
        if len(v) >= 3:
            d = np.gradient(np.mean(v, axis=0)) * LANDMARK_KINDS[name][3]
            out[name] = {"n": len(v), "landmark_ms": int(np.argmax(d)) - 40}
    return out


def witness(folder: Path, n: int | None = None, options: AlignOptions | None = None) -> dict:
    """Bilabial boundaries before and after snapping to the video (markers.csv at the video rate):
    how many are flagged, and their errors against the reference."""
    from core.alignment.witness import BILABIALS, snap_to_video, witness_flags
    from core.tracking.csvio import read_track_csv
    meta = json.loads((folder / "corpus.json").read_text(encoding="utf-8"))
    fps = float(meta.get("fps", 25.0))
    before, after, flagged_before, flagged_after = [], [], [], []
    by_edge: dict[str, list] = {"start": [[], []], "end": [[], []]}
    n_flags = n_bilabial = 0
    for it in corpus_items(folder, n):
        ref = it.reference()
        hyp, _ = align_samples(it.samples(), it.text, options=options)
        track = read_track_csv(folder / f"{it.uid}.markers.csv", fps)
        flags = witness_flags(hyp, track, fps)
        snapped = snap_to_video(hyp, flags)
        n_flags += len(flags)
        moved = {(f.phone, f.edge) for f in flags if f.video_time is not None}
        pairs = pair_phones(ref.labels(), hyp.labels())
        for i, j in pairs:
            if ref.phones[i].label not in BILABIALS or hyp.phones[j].label not in BILABIALS:
                continue
            n_bilabial += 1
            for edge, ri, hj in (("start", i, j), ("end", i + 1, j + 1)):
                if not (0 < ri < len(ref.phones) and hj < len(hyp.phones)):
                    continue
                e0 = abs(hyp.phones[hj].start - ref.phones[ri].start) * 1000
                e1 = abs(snapped.phones[hj].start - ref.phones[ri].start) * 1000
                before.append(e0)
                after.append(e1)
                if (j, edge) in moved:
                    flagged_before.append(e0)
                    flagged_after.append(e1)
                    by_edge[edge][0].append(e0)
                    by_edge[edge][1].append(e1)

    def st(v):
        v = np.round(np.asarray(v), 2)
        return {"n": int(len(v)), "median_ms": float(np.median(v)) if len(v) else None,
                "within_20ms": float(np.mean(v <= 20)) if len(v) else None,
                "within_40ms": float(np.mean(v <= 40)) if len(v) else None}
    return {"bilabial_phones": n_bilabial, "flags": n_flags,
            "bilabial_boundaries_before": st(before), "bilabial_boundaries_after": st(after),
            "snapped_before": st(flagged_before), "snapped_after": st(flagged_after),
            **{f"snapped_{k}_before": st(v[0]) for k, v in by_edge.items()},
            **{f"snapped_{k}_after": st(v[1]) for k, v in by_edge.items()}}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--corpus", default=str(SHARED / "corpus" / "vtl-speaker-a"),
                    help="corpus-format folder with true phone times ('' to skip)")
    ap.add_argument("--realdata", default=str(SHARED / "realdata"),
                    help="../shared/realdata ('' to skip)")
    ap.add_argument("--n", type=int, default=None, help="only the first N corpus utterances")
    ap.add_argument("--no-refine", action="store_true", help="without the spectral-change pass")
    ap.add_argument("--frame-rate", type=int, default=None,
                    help="pocketsphinx frames per second (default: AlignOptions' default)")
    ap.add_argument("--fit-confidence", action="store_true",
                    help="fit the confidence model on the corpus (first data set) and print its "
                         "cross-validated and held-out AUC")
    ap.add_argument("--write-model", default=None, metavar="PATH",
                    help="with --fit-confidence: write the fitted model as JSON (the shipped one "
                         "is resources/alignment/confidence.json)")
    ap.add_argument("--landmarks", action="store_true",
                    help="also print where acoustic landmarks sit relative to each data set's "
                         "reference boundaries (no aligner)")
    ap.add_argument("--witness", action="store_true",
                    help="also measure the video witness on the corpus (needs <id>.markers.csv)")
    ap.add_argument("--json", action="store_true", help="print the summaries as JSON")
    ap.add_argument("-v", "--verbose", action="store_true", help="one line per utterance")
    args = ap.parse_args(argv)
    opt = AlignOptions(refine=RefineOptions(enabled=not args.no_refine))
    if args.frame_rate:
        opt = dataclasses.replace(opt, frame_rate=args.frame_rate)
    runs: list[tuple[str, list[Item]]] = []
    if args.corpus and (Path(args.corpus) / "corpus.json").is_file():
        runs.append((Path(args.corpus).name, corpus_items(Path(args.corpus), args.n)))
    rd = Path(args.realdata) if args.realdata else None
    if rd and (rd / "emuR_ae_demo").is_dir():
        runs.append(("emuR ae (hand labels)", emur_items(rd / "emuR_ae_demo")))
    if rd and (rd / "mocha_timit_fsew0_001" / "fsew0_001.lab").is_file():
        runs.append(("MOCHA fsew0_001 (.lab)", mocha_items(rd / "mocha_timit_fsew0_001")))
    if rd and (rd / "haskins_ieee_examples").is_dir():
        runs.append(("Haskins IEEE (2 speakers)", haskins_items(rd / "haskins_ieee_examples")))
    if rd and (rd / "xrmb_jw11_tp005" / "jw11_tp005.lab").is_file():
        runs.append(("XRMB jw11_tp005 (sa sa ..)", xrmb_items(rd / "xrmb_jw11_tp005")))
    results = {}
    rows = {}
    for name, items in runs:
        res = evaluate(items, opt, args.verbose, keep_features=args.fit_confidence)
        results[name] = summary(res)
        if not args.json:
            _print(name, results[name])
        if args.fit_confidence:
            rows[name] = boundary_rows(res)
        if args.landmarks:
            results[name]["landmarks"] = landmark_offsets(items)
            if not args.json:
                for k, v in results[name]["landmarks"].items():
                    print(f"    landmark {k:40s} n {v['n']:4d}  at {v['landmark_ms']:+d} ms")
    if args.fit_confidence and rows:
        results["confidence_fit"] = fit_confidence(rows, runs[0][0], args.write_model)
        if len(rows) > 1:   # and the other way round: fitted on the second, applied to the rest
            results["confidence_fit_reverse"] = fit_confidence(rows, runs[1][0])
    if args.witness and args.corpus:
        results["witness"] = witness(Path(args.corpus), args.n, opt)
        if not args.json:
            print("video witness:", json.dumps(results["witness"]))
    if args.json:
        print(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
