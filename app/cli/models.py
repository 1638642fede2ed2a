"""CLI: `train`, `synth`, `evaluate`, `experiment` and `plot-fit` — trees in, tracks and scores out.

Imports only core. Every output is written to a temporary file beside it and renamed, so
Ctrl-C leaves nothing half-written.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

from app.cli.progress import cli_job
from core.errors import BadInput

ALGOS = ("md-cart", "km-cart", "ss-cart")
MIN_PANEL, MAX_PANEL = 100, 8000
"""Pixels per side of a plot-fit panel."""


# ---------------------------------------------------------------------------------------------
# parsers

def _source_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("corpus_dir", nargs="?", default=None, metavar="CORPUS_DIR",
                   help="a corpus folder (<id>.TextGrid + <id>.features.csv / markers.csv)")
    p.add_argument("--project", default=None, metavar="P.vlab", help="a VisemeLab project")


def _ramp_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--blend-ramp", type=float, default=0.5, metavar="B",
                   help="blend ramp width β in (0, 0.5] as a fraction of the phone (default 0.5)")


def register(sub) -> None:
    """Add train, synth, evaluate, experiment and plot-fit."""
    p = sub.add_parser("train", help="train a decision-tree model (one tree per channel)",
                       description="Build the dynamic-viseme database of the training "
                                   "utterances and train MD-, KM- or SS-CART on it.")
    _source_args(p)
    p.add_argument("--algorithm", required=True, choices=ALGOS)
    p.add_argument("--min-occupancy", type=int, default=5, metavar="N")
    p.add_argument("--min-improvement", type=float, default=0.005, metavar="F",
                   help="relative to the root's deviation (default 0.005 = 0.5 %%)")
    p.add_argument("--eps-rel", type=float, default=0.1, metavar="F",
                   help="SS-CART regulariser, relative to the root variance (default 0.1)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--ids", default=None, metavar="TRAIN_IDS.txt",
                   help="train on these utterances only (one id a line)")
    p.add_argument("--channels", default=None, metavar="a,b,c",
                   help="comma-separated channels (default: all of the feature tracks)")
    p.add_argument("-o", "--output", required=True, metavar="MODEL.json")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("synth", help="synthesise feature tracks from a phone TextGrid")
    p.add_argument("model", metavar="MODEL.json")
    p.add_argument("textgrid", metavar="PHONES.TextGrid")
    p.add_argument("-o", "--output", required=True, metavar="OUT.csv")
    p.add_argument("--rate", type=float, default=25.0, metavar="HZ",
                   help="output sample rate (default 25 Hz, the video rate)")
    _ramp_arg(p)
    p.add_argument("--tier", default="phones", help="phone tier name (default: phones)")
    p.add_argument("--alphabet", default="xsampa", choices=("xsampa", "arpabet", "ipa", "sampa"))
    p.set_defaults(func=cmd_synth)

    p = sub.add_parser("evaluate", help="score a model on test utterances (RMSE, R², r, UAI)")
    p.add_argument("model", metavar="MODEL.json")
    _source_args(p)
    p.add_argument("--ids", required=True, metavar="TEST_IDS.txt")
    _ramp_arg(p)
    p.add_argument("--json", action="store_true", help="print the full result as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=cmd_evaluate)

    from core.experiments import IMPROVEMENT_VALUES, KINDS, OCCUPANCY_VALUES
    p = sub.add_parser("experiment", help="the thesis experiments (METHOD §6): CSV + JSON + PNG",
                       description="training-size (Fig. 7.1), sweep-occupancy (Fig. 7.2), "
                                   "sweep-improvement (Fig. 7.3), sweep-eps (SS-CART's "
                                   "regulariser), final (Tables 7.1/7.2), or all of them in "
                                   "order (sweep-eps only with --with-eps-sweep). Later steps "
                                   "reuse earlier results in --out made with the same split "
                                   "and settings.")
    p.add_argument("kind", choices=KINDS)
    _source_args(p)
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--jobs", type=int, default=1, metavar="N", help="parallel workers")
    p.add_argument("--test-fraction", type=float, default=0.1)
    p.add_argument("--subsets", type=int, default=12)
    p.add_argument("--seed", type=int, default=0)
    _ramp_arg(p)
    p.add_argument("--occupancy-values", default=",".join(str(v) for v in OCCUPANCY_VALUES),
                   metavar="1,2,...")
    p.add_argument("--improvement-values",
                   default=",".join(f"{v:g}" for v in IMPROVEMENT_VALUES), metavar="0,0.001,...")
    p.add_argument("--eps-rel", type=float, default=0.1, metavar="F",
                   help="SS-CART regulariser for the default settings (default 0.1)")
    p.add_argument("--eps-values", default="0.01,0.03,0.1,0.3,1", metavar="0.01,...",
                   help="ε_rel values of sweep-eps (SS-CART, at its tuned occupancy/threshold)")
    p.add_argument("--with-eps-sweep", action="store_true",
                   help="all: also run sweep-eps before the final table")
    p.add_argument("--algorithms", default="md-cart,km-cart,ss-cart,static,dtr",
                   metavar="a,b", help="trees and baselines (static, dtr) to run")
    p.add_argument("--folds", type=int, default=None, metavar="K",
                   help="use only the first K leave-one-subset-out folds (default: all)")
    p.add_argument("--no-normalised", action="store_true",
                   help="final: skip the per-utterance normalised protocol")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=cmd_experiment)

    p = sub.add_parser("plot-fit", help="PNG of measured vs synthesised track (Fig. 7.6)")
    p.add_argument("models", nargs="+", metavar="MODEL.json",
                   help="one model, or several to stack their panels (e.g. MD, KM, SS)")
    p.add_argument("--project", default=None, metavar="P.vlab")
    p.add_argument("--corpus", default=None, metavar="CORPUS_DIR",
                   help="a corpus folder (or give it as the last positional argument)")
    p.add_argument("--utterance", required=True, metavar="ID")
    p.add_argument("--channel", required=True, metavar="NAME")
    p.add_argument("-o", "--output", required=True, metavar="FIG.png")
    p.add_argument("--size", default="1400x620", metavar="WxH", help="pixels per panel")
    _ramp_arg(p)
    p.set_defaults(func=cmd_plot_fit)


# ---------------------------------------------------------------------------------------------
# helpers

def _load(corpus_dir: str | None, project: str | None, quiet: bool = False):
    """Utterances of the one source given (a corpus folder or a project)."""
    from core.sources import load_utterances
    if bool(corpus_dir) == bool(project):
        raise BadInput("give either a corpus folder or --project P.vlab (exactly one)")
    src = project or corpus_dir
    utts = load_utterances(src, job=cli_job("loading ", quiet=quiet))
    if not utts:
        raise BadInput("no utterances found", file=src)
    return utts


def _pick(utts, ids_file: str | None):
    """The utterances named in ids_file (all if None); unknown ids are an error."""
    from core.experiments import read_ids
    if ids_file is None:
        return utts
    by_id = {u.recording.id: u for u in utts}
    ids = read_ids(ids_file, known=by_id)
    return [by_id[i] for i in ids]


def _load_model(path: str):
    from core.trees import Model
    return Model.load(path)


def read_phones(path: str, tier: str, alphabet: str):
    """The alignment of a phone TextGrid, validated (overlaps, zero lengths, unknown labels are
    a BadInput naming file, tier and time); warnings go to stderr."""
    from core.importers.corpus import read_alignment_checked
    al, warnings_ = read_alignment_checked(Path(path), phone_tier=tier, alphabet=alphabet)
    for w in warnings_:
        print(f"warning: {w}", file=sys.stderr)
    if not al.phones:
        raise BadInput("the phone tier is empty", file=path, where=f"tier {tier}")
    return al


def _beta(b: float) -> float:
    if not 0.0 < b <= 0.5:
        raise BadInput(f"--blend-ramp must be in (0, 0.5], got {b}")
    return b


def _floats(text: str, what: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(t) for t in text.split(",") if t.strip())
    except ValueError as exc:
        raise BadInput(f"{what}: not a comma-separated list of numbers: {text!r}") from exc
    if not vals:
        raise BadInput(f"{what}: empty list")
    return vals


# ---------------------------------------------------------------------------------------------
# commands

def cmd_train(args) -> int:
    from core.fileio import check_output_file
    from core.trees import TreeParams, TreeWarning, train
    from core.visemes import build_database
    check_output_file(args.output)
    utts = _pick(_load(args.corpus_dir, args.project, args.quiet), args.ids)
    chans = tuple(c.strip() for c in args.channels.split(",") if c.strip()) if args.channels \
        else None
    db, report = build_database(utts, chans, job=cli_job("database ", quiet=args.quiet))
    if len(db) == 0:
        raise BadInput("the training list gives no trivisemes (no utterance with phones and "
                       "features)", file=args.ids or args.project or args.corpus_dir,
                       hint="check the ids and that the utterances have feature tracks")
    params = TreeParams(args.min_occupancy, args.min_improvement, args.eps_rel, args.seed)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", TreeWarning)
        t0 = time.perf_counter()
        model = train(db, args.algorithm, params, job=cli_job("training ", quiet=args.quiet))
        dt = time.perf_counter() - t0
    for w in caught:
        if issubclass(w.category, TreeWarning):
            print(f"warning: {w.message}", file=sys.stderr)
    model.save(args.output)
    leaves = ", ".join(f"{t.channel} {len(t.leaves)}" for t in model.trees)
    print(f"{args.algorithm}: {len(db)} trivisemes of {report.n_utterances} utterances, "
          f"trained in {dt:.2f} s; leaves: {leaves}")
    print(f"wrote {args.output}")
    return 0


def cmd_synth(args) -> int:
    from core.evaluation import synthesise_any
    from core.fileio import atomic_write_text, check_output_file
    from core.phonetics import Inventory
    from core.synthesis import MAX_RATE
    if not 0 < args.rate <= MAX_RATE:
        raise BadInput(f"--rate must be positive and at most {MAX_RATE:g} Hz, got {args.rate}")
    check_output_file(args.output)
    model = _load_model(args.model)
    al = read_phones(args.textgrid, args.tier, args.alphabet)
    inv = Inventory.default()
    for p in al.phones:
        if not inv.is_known(p.label):
            near = inv.nearest(p.label)
            raise BadInput(f"phone {p.label!r} is not in the inventory", file=args.textgrid,
                           where=f"tier {args.tier}, {p.start:.3f}-{p.end:.3f} s",
                           hint=f"did you mean {near!r}?" if near else "fix the label")
    track = synthesise_any(model, al.phones, rate=args.rate, beta=_beta(args.blend_ramp))
    lines = ["time," + ",".join(track.channels)]
    for t, row in zip(track.times, track.values):
        lines.append(f"{t:.4f}," + ",".join(f"{v:.4f}" for v in row))
    atomic_write_text(args.output, "\n".join(lines) + "\n")
    print(f"wrote {args.output}: {len(track.times)} samples at {args.rate:g} Hz, "
          f"{len(track.channels)} channels")
    return 0


def cmd_evaluate(args) -> int:
    from core.evaluation import METRICS, evaluate
    model = _load_model(args.model)
    utts = _pick(_load(args.corpus_dir, args.project, args.quiet), args.ids)
    res = evaluate(model, utts, beta=_beta(args.blend_ramp),
                   label=model.algorithm, job=cli_job("evaluating ", quiet=args.quiet))
    if not res.utterances:
        raise BadInput("none of the listed utterances has phones and features", file=args.ids)
    unscored = [f"{uid} ({', '.join(ch for c, ch in enumerate(res.channels) if n[c] == 0)})"
                for uid, n in zip(res.utterances, res.scores["n"]) if (n == 0).any()]
    if unscored:
        print(f"warning: no measured samples, so no scores, for {len(unscored)} utterance(s): "
              f"{'; '.join(unscored[:5])}{' ...' if len(unscored) > 5 else ''}", file=sys.stderr)
    if args.json:
        print(json.dumps(res.as_dict(), indent=1))
        return 0
    print(f"{model.algorithm} on {len(res.utterances)} utterances (β = {res.beta:g}, "
          f"{res.step * 1000:.1f} ms grid)")
    print(f"{'channel':<12}" + "".join(f"{m:>13}" for m in METRICS))
    for c, ch in enumerate(res.channels):
        print(f"{ch:<12}" + "".join(f"{res.channel_mean(m)[c]:13.4f}" for m in METRICS))
    print(f"{'mean':<12}" + "".join(f"{res.mean(m):13.4f}" for m in METRICS))
    print(f"{'sd (utts)':<12}" + "".join(f"{res.std(m):13.4f}" for m in METRICS))
    if res.skipped:
        print(f"skipped (no phones or features): {', '.join(res.skipped)}", file=sys.stderr)
    return 0


def cmd_experiment(args) -> int:
    from core.experiments import ALGORITHMS, ExperimentConfig, run_experiment
    algs = tuple(a.strip() for a in args.algorithms.split(",") if a.strip())
    bad = [a for a in algs if a not in ALGORITHMS]
    if bad or not algs:
        raise BadInput(f"unknown algorithm(s) {bad or '(none)'}",
                       hint=f"choose from {', '.join(ALGORITHMS)}")
    occ = _floats(args.occupancy_values, "--occupancy-values")
    if any(v < 1 or v != int(v) for v in occ):
        raise BadInput("--occupancy-values must be integers >= 1")
    imp = _floats(args.improvement_values, "--improvement-values")
    if any(v < 0 for v in imp):
        raise BadInput("--improvement-values must be >= 0")
    eps = _floats(args.eps_values, "--eps-values")
    if any(v < 0 for v in eps):
        raise BadInput("--eps-values must be >= 0")
    if args.jobs < 1:
        raise BadInput(f"--jobs must be at least 1, got {args.jobs}")
    from core.fileio import check_output_folder
    check_output_folder(args.out)
    if args.folds is not None and args.folds < 1:
        raise BadInput(f"--folds must be at least 1, got {args.folds}")
    cfg = ExperimentConfig(test_fraction=args.test_fraction, n_subsets=args.subsets,
                           seed=args.seed, jobs=args.jobs, beta=_beta(args.blend_ramp),
                           algorithms=algs, occupancy_values=tuple(int(v) for v in occ),
                           improvement_values=imp, eps_rel=args.eps_rel, max_folds=args.folds,
                           normalised=not args.no_normalised, eps_values=eps,
                           sweep_eps=args.with_eps_sweep)
    utts = _load(args.corpus_dir, args.project, args.quiet)
    t0 = time.perf_counter()
    outs = run_experiment(args.kind, utts, args.out, cfg, job=cli_job("", quiet=args.quiet))
    dt = time.perf_counter() - t0
    for o in outs:
        if o.best:
            best = "; ".join(f"{a} " + ", ".join(f"{k}={v:g}" for k, v in b.items()
                                                 if k != "cv_rmse")
                             for a, b in o.best.items())
            print(f"{o.kind}: best {best}")
        for f in o.files:
            print(f"wrote {f}")
    final = [o for o in outs if o.kind == "final"]
    if final:
        md = [f for f in final[0].files if f.suffix == ".md"]
        if md:
            print(md[0].read_text(encoding="utf-8"))
    print(f"{args.kind} finished in {dt:.1f} s with {args.jobs} job(s)")
    return 0


def cmd_plot_fit(args) -> int:
    from core.plots import fit_plot_data, render_image, stack_images, write_png
    models = list(args.models)
    corpus = args.corpus
    if corpus is None and args.project is None and len(models) > 1 and Path(models[-1]).is_dir():
        corpus = models.pop()
    if not models:
        raise BadInput("give at least one MODEL.json")
    from core.fileio import check_output_file
    try:
        w, h = (int(v) for v in args.size.lower().split("x"))
    except ValueError as exc:
        raise BadInput(f"--size must be WxH in pixels, got {args.size!r}") from exc
    if not (MIN_PANEL <= w <= MAX_PANEL and MIN_PANEL <= h <= MAX_PANEL):
        raise BadInput(f"--size {w}x{h} is out of range",
                       hint=f"each side between {MIN_PANEL} and {MAX_PANEL} pixels")
    check_output_file(args.output)
    loaded = [_load_model(m) for m in models]
    utts = _load(corpus, args.project, quiet=True)
    by_id = {u.recording.id: u for u in utts}
    if args.utterance not in by_id:
        raise BadInput(f"unknown utterance id {args.utterance!r}",
                       file=args.project or corpus)
    for path, m in zip(models, loaded):
        if args.channel not in m.channels:
            raise BadInput(f"the model has no channel {args.channel!r}", file=path,
                           hint=f"channels: {', '.join(m.channels)}")
    panels = [render_image(fit_plot_data(m, by_id[args.utterance], args.channel,
                                         beta=_beta(args.blend_ramp),
                                         model_label=m.algorithm.upper()).to_plot(), (w, h))
              for m in loaded]
    write_png(stack_images(panels), args.output)
    print(f"wrote {args.output}")
    return 0
