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
    from core.synthesis import DEFAULT_BETA, MAX_BETA
    p.add_argument("--blend-ramp", type=float, default=DEFAULT_BETA, metavar="B",
                   help=f"blend ramp width β in (0, {MAX_BETA:g}] as a fraction of the phone "
                        f"(default {DEFAULT_BETA:g})")


def register(sub) -> None:
    """Add train, synth, evaluate, experiment and plot-fit."""
    from core.models import BEST, NAMES
    from core.models.params import ARTICULATION, NORMALISE, EnsembleParams
    from core.trees import TreeParams
    tp, ep = TreeParams(), EnsembleParams()
    p = sub.add_parser("train", help="train a model (default: best = the suite's choice)",
                       description="Train a model on the training utterances: the thesis's "
                                   "md-cart, km-cart, ss-cart (one tree per channel), the "
                                   "context-window or triviseme forests, their blend, or the "
                                   f"baselines (dtr, static). `best` is {BEST} (docs/models.md). "
                                   "Settings a family does not have are ignored; unset "
                                   "ones take the family's default.")
    _source_args(p)
    p.add_argument("--algorithm", default="best", metavar="NAME",
                   help=f"one of {', '.join(NAMES)} (default: best = {BEST})")
    p.add_argument("--min-occupancy", type=int, default=None, metavar="N",
                   help=f"smallest leaf, every family (trees' default {tp.min_occupancy})")
    p.add_argument("--min-improvement", type=float, default=None, metavar="F",
                   help=f"trees: relative to the root's deviation (default "
                        f"{tp.min_improvement:g})")
    p.add_argument("--eps-rel", type=float, default=None, metavar="F",
                   help=f"SS-CART regulariser, relative to the root variance (default "
                        f"{tp.eps_rel:g})")
    p.add_argument("--n-estimators", type=int, default=None, metavar="N",
                   help="forests: number of trees (blend: of each component; 0 = their defaults)")
    p.add_argument("--max-features", type=float, default=None, metavar="F",
                   help="forests: fraction of the features tried per split")
    p.add_argument("--train-rate", type=float, default=None, metavar="HZ",
                   help="window: training instants per second (0 = the measured frames)")
    p.add_argument("--normalise", default=None, choices=NORMALISE,
                   help="forests: per-utterance normalisation inside training (training "
                        "utterances only; defaults: window utterance-residual, trivi-forest "
                        "utterance-mean)")
    p.add_argument("--articulation", default=None, choices=ARTICULATION,
                   help=f"forests: articulation gain measured on held-out halves of the "
                        f"training data (default {ep.articulation}; blend: the mix's own, "
                        f"default none)")
    p.add_argument("--seed", type=int, default=None,
                   help="seed recorded with the model and used by the forests (default 0; the "
                        "same data, settings and seed give the same model)")
    p.add_argument("--ids", default=None, metavar="TRAIN_IDS.txt",
                   help="train on these utterances only (one id a line)")
    p.add_argument("--channels", default=None, metavar="a,b,c",
                   help="comma-separated channels (default: all of the feature tracks)")
    p.add_argument("-o", "--output", required=True, metavar="MODEL",
                   help="where to write the model: MODEL.json for the thesis's trees, "
                        "MODEL.npz (checked arrays, never pickle) for the others")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("synth", help="synthesise feature tracks from a phone TextGrid",
                       description="Predict the feature tracks of timed phones with a model of "
                                   "any family (trees and the triviseme forest blend their "
                                   "visemes, METHOD §5; the window model predicts every "
                                   "instant) and write one column per channel, like "
                                   "<id>.features.csv.")
    p.add_argument("model", metavar="MODEL", help="a model written by `visemelab train`")
    p.add_argument("textgrid", metavar="PHONES.TextGrid",
                   help="the timed phones to animate (a TextGrid with a phone tier)")
    p.add_argument("-o", "--output", required=True, metavar="OUT.csv",
                   help="output CSV: time, then one column per channel")
    p.add_argument("--rate", type=float, default=25.0, metavar="HZ",
                   help="output sample rate (default 25 Hz, the video rate)")
    _ramp_arg(p)
    p.add_argument("--tier", default="phones", help="phone tier name (default: phones)")
    p.add_argument("--alphabet", default="xsampa", choices=("xsampa", "arpabet", "ipa", "sampa"),
                   help="label alphabet of the phone tier (default: xsampa)")
    p.set_defaults(func=cmd_synth)

    p = sub.add_parser("evaluate", help="score a model on test utterances (RMSE, R², r, UAI)",
                       description="Synthesise each listed utterance from its phones and compare "
                                   "it with the measured track on a 2.4 ms grid: RMSE (in the "
                                   "channel's units, px for video markers), RMSE with the "
                                   "utterance's mean offset removed, R², Pearson r and the "
                                   "under-articulation index (UAI = std synthesised / std "
                                   "measured; 1 is ideal, below 1 under-articulates). Utterances "
                                   "the model was trained on are refused (exit 2) unless "
                                   "--allow-overlap, and then every figure is marked as seen in "
                                   "training.")
    p.add_argument("model", metavar="MODEL", help="a model written by `visemelab train`")
    _source_args(p)
    p.add_argument("--ids", required=True, metavar="TEST_IDS.txt",
                   help="the utterances to score, one id a line (e.g. an experiment's test.txt)")
    p.add_argument("--allow-overlap", action="store_true",
                   help="score utterances the model was trained on too (marked as such)")
    _ramp_arg(p)
    p.add_argument("--json", action="store_true", help="print the full result as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=cmd_evaluate)

    from core.experiments import IMPROVEMENT_VALUES, KINDS, OCCUPANCY_VALUES, ExperimentConfig
    cfg = ExperimentConfig()
    p = sub.add_parser("experiment", help="the thesis experiments (METHOD §6): CSV + JSON + PNG",
                       description="training-size (Fig. 7.1), sweep-occupancy (Fig. 7.2), "
                                   "sweep-improvement (Fig. 7.3), sweep-eps (SS-CART's "
                                   "regulariser), final (Tables 7.1/7.2), or all of them in "
                                   "order (sweep-eps only with --with-eps-sweep). Later steps "
                                   "reuse earlier results in --out made with the same split "
                                   "and settings.")
    p.add_argument("kind", choices=KINDS, help="which experiment to run (see above)")
    _source_args(p)
    p.add_argument("--out", required=True, metavar="DIR",
                   help="folder for the results (CSV, JSON records, PNG figures); reused by "
                        "later steps")
    p.add_argument("--jobs", type=int, default=cfg.jobs, metavar="N",
                   help=f"parallel worker processes (default {cfg.jobs}; at most the number of "
                        "cores helps)")
    p.add_argument("--test-fraction", type=float, default=cfg.test_fraction, metavar="F",
                   help="fraction of the utterances held out as the fixed test list "
                        f"(default {cfg.test_fraction:g}); repeated sentences stay on one side")
    p.add_argument("--subsets", type=int, default=cfg.n_subsets, metavar="N",
                   help="equal subsets the training utterances are cut into; training sizes "
                        f"and folds count in subsets (default {cfg.n_subsets})")
    p.add_argument("--seed", type=int, default=cfg.seed,
                   help="seed of the held-out test list and the subsets, and of the "
                        f"randomised models (default {cfg.seed})")
    _ramp_arg(p)
    p.add_argument("--occupancy-values", default=",".join(str(v) for v in OCCUPANCY_VALUES),
                   metavar="1,2,...", help="minimum leaf occupancies sweep-occupancy tries")
    p.add_argument("--improvement-values",
                   default=",".join(f"{v:g}" for v in IMPROVEMENT_VALUES), metavar="0,0.001,...",
                   help="relative improvement thresholds sweep-improvement tries")
    p.add_argument("--eps-rel", type=float, default=cfg.eps_rel, metavar="F",
                   help=f"SS-CART regulariser for the default settings (default {cfg.eps_rel:g})")
    p.add_argument("--eps-values", default=",".join(f"{v:g}" for v in cfg.eps_values),
                   metavar="0.01,...",
                   help="ε_rel values of sweep-eps (SS-CART, at its tuned occupancy/threshold)")
    p.add_argument("--with-eps-sweep", action="store_true",
                   help="all: also run sweep-eps before the final table")
    from core.models import ALGORITHMS
    p.add_argument("--algorithms", default=",".join(ALGORITHMS),
                   metavar="a,b", help=f"families to run (default all: {', '.join(ALGORITHMS)})")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the tasks on a Dask distributed cluster (e.g. tcp://host:8786)")
    p.add_argument("--folds", type=int, default=None, metavar="K",
                   help="use only the first K leave-one-subset-out folds (default: all)")
    p.add_argument("--no-normalised", action="store_true",
                   help="final: skip the rest-pose protocol (each utterance minus its own "
                        "leading-silence rest pose)")
    p.add_argument("--widen", type=int, default=cfg.widen, metavar="N",
                   help=f"times a sweep's grid is widened when the best value is at its edge "
                        f"(default {cfg.widen})")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=cmd_experiment)

    p = sub.add_parser("plot-fit", help="figure (.png, .pdf, .svg) of measured vs synthesised "
                                   "track (Fig. 7.6)",
                       description="Draw one utterance's measured channel against the track "
                                   "each model synthesises from its phones (thesis Fig. 7.6), "
                                   "with the phone boundaries, as PNG, PDF or SVG by the suffix "
                                   "of -o. Models of every family can be stacked.")
    p.add_argument("models", nargs="+", metavar="MODEL",
                   help="one model, or several to stack their panels (any families)")
    p.add_argument("--project", default=None, metavar="P.vlab",
                   help="a VisemeLab project holding the utterance")
    p.add_argument("--corpus", default=None, metavar="CORPUS_DIR",
                   help="a corpus folder (or give it as the last positional argument)")
    p.add_argument("--utterance", required=True, metavar="ID", help="the utterance to plot")
    p.add_argument("--channel", required=True, metavar="NAME",
                   help="the channel to plot, e.g. bottom_y")
    p.add_argument("-o", "--output", required=True, metavar="FIG.png", help="output PNG")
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
    utts = load_utterances(src, job=cli_job("loading ", quiet=quiet),
                           kind="project" if project else "corpus")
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
    """Any model file (core.models.load_model): ModelError, exit 2, if it is not a valid one."""
    from core.models import load_model
    return load_model(path)


def _label(model) -> str:
    from core.models import label
    return label(model.algorithm)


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
    from core.synthesis import check_beta
    return check_beta(b, "--blend-ramp")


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

def train_params(args):
    """The family's params from the command line, checked before any data is read."""
    from core.models import make_params, resolve
    name = resolve(args.algorithm)
    return name, make_params(name, min_occupancy=args.min_occupancy,
                             min_improvement=args.min_improvement, eps_rel=args.eps_rel,
                             seed=args.seed, n_estimators=args.n_estimators,
                             max_features=args.max_features, train_rate=args.train_rate,
                             normalise=args.normalise, articulation=args.articulation)


def cmd_train(args) -> int:
    from app.cli.paths import output_file
    from core.models import THESIS, label, model_metadata, save_model, train_model
    from core.trees import TreeWarning
    from core.visemes import build_database
    name, params = train_params(args)
    output_file(args.output)
    suffix = Path(args.output).suffix.lower()
    want = ".json" if name in THESIS else ".npz"
    if suffix != want:
        raise BadInput(f"{label(name)} models are {want} files, got {args.output!r}",
                       where="-o", hint=f"name the output MODEL{want}")
    utts = _pick(_load(args.corpus_dir, args.project, args.quiet), args.ids)
    chans = tuple(c.strip() for c in args.channels.split(",") if c.strip()) if args.channels \
        else None
    db, report = build_database(utts, chans, job=cli_job("database ", quiet=args.quiet))
    if len(db) == 0:
        raise BadInput("the training list gives no trivisemes (no utterance with phones and "
                       "features)", file=args.ids or args.project or args.corpus_dir,
                       hint="check the ids and that the utterances have feature tracks")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", TreeWarning)
        t0 = time.perf_counter()
        model = train_model(name, utts, params, channels=chans, db=db,
                            job=cli_job("training ", quiet=args.quiet),
                            database_version=_database_version(args.project))
        dt = time.perf_counter() - t0
    for w in caught:
        if issubclass(w.category, TreeWarning):
            print(f"warning: {w.message}", file=sys.stderr)
    save_model(model, args.output)
    md = model_metadata(model)
    alias = f" (best = {name})" if args.algorithm.strip().lower() == "best" else ""
    print(f"{md['label']}{alias}: {len(db)} trivisemes of {report.n_utterances} utterances, "
          f"trained in {dt:.2f} s; {_size_text(model)}")
    print(f"wrote {args.output}")
    return 0


def _size_text(model) -> str:
    """Leaves per channel (trees) or trees and nodes (forests)."""
    trees = getattr(model, "trees", None)
    if trees:
        return "leaves: " + ", ".join(f"{t.channel} {len(t.leaves)}" for t in trees)
    forest = getattr(model, "forest", None)
    if forest is not None:
        return f"{forest.n_trees} trees, {forest.n_nodes} nodes"
    return f"{len(model.channels)} channels"


def _database_version(project: str | None):
    """None: `train` builds its own database from the utterances it read, so no stored
    database version describes it (the Models workspace records the project's)."""
    return None


def cmd_synth(args) -> int:
    from core.evaluation import synthesise_any
    from app.cli.paths import output_file
    from core.fileio import atomic_write_text
    from core.phonetics import Inventory
    from core.synthesis import MAX_RATE
    if not 0 < args.rate <= MAX_RATE:
        raise BadInput(f"--rate must be positive and at most {MAX_RATE:g} Hz, got {args.rate}")
    output_file(args.output)
    model = _load_model(args.model)
    al = read_phones(args.textgrid, args.tier, args.alphabet)
    inv = Inventory.default()
    for p in al.phones:
        if not inv.is_known(p.label):
            near = inv.nearest(p.label)
            raise BadInput(f"phone {p.label!r} is not in the inventory", file=args.textgrid,
                           where=f"tier {args.tier}, {p.start:.3f}-{p.end:.3f} s",
                           hint=f"did you mean {near!r}?" if near else "fix the label")
    unseen = model.unseen(al.phones) if hasattr(model, "unseen") else []
    if unseen:
        print(f"note: {_label(model)} never saw phone(s) {', '.join(unseen)} in training; "
              "they are predicted from their phonetic attributes", file=sys.stderr)
    track = synthesise_any(model, al.phones, rate=args.rate, beta=_beta(args.blend_ramp))
    import csv
    import io
    buf = io.StringIO()
    out = csv.writer(buf, lineterminator="\n")   # quotes a channel name with a comma or newline
    out.writerow(["time", *track.channels])
    out.writerows([f"{t:.4f}", *(f"{v:.4f}" for v in row)]
                  for t, row in zip(track.times, track.values))
    atomic_write_text(args.output, buf.getvalue())
    print(f"wrote {args.output}: {len(track.times)} samples at {args.rate:g} Hz, "
          f"{len(track.channels)} channels")
    return 0


def check_overlap(model, ids: list[str], allow: bool, source: str | None = None) -> list[str]:
    """The ids the model was trained on; BadInput unless `allow` when there are any."""
    trained = set((getattr(model, "training", None) or {}).get("utterances", []))
    seen = [i for i in ids if i in trained]
    if seen and not allow:
        more = f" and {len(seen) - 5} more" if len(seen) > 5 else ""
        raise BadInput(f"{len(seen)} of the {len(ids)} utterances to score were used to train "
                       f"the model ({', '.join(seen[:5])}{more}): their scores would flatter it",
                       file=source, hint="score held-out utterances only, or give "
                                         "--allow-overlap to mark the figures as seen in "
                                         "training")
    return seen


def cmd_evaluate(args) -> int:
    from core.evaluation import METRICS, evaluate
    from core.synthesis import check_beta
    beta = check_beta(args.blend_ramp, "--blend-ramp")
    model = _load_model(args.model)
    utts = _pick(_load(args.corpus_dir, args.project, args.quiet), args.ids)
    seen = check_overlap(model, [u.recording.id for u in utts], args.allow_overlap, args.ids)
    res = evaluate(model, utts, beta=beta, label=model.algorithm,
                   job=cli_job("evaluating ", quiet=args.quiet))
    if not res.utterances:
        raise BadInput("none of the listed utterances has phones and features", file=args.ids)
    unscored = [f"{uid} ({', '.join(ch for c, ch in enumerate(res.channels) if n[c] == 0)})"
                for uid, n in zip(res.utterances, res.scores["n"]) if (n == 0).any()]
    if unscored:
        print(f"warning: no measured samples, so no scores, for {len(unscored)} utterance(s): "
              f"{'; '.join(unscored[:5])}{' ...' if len(unscored) > 5 else ''}", file=sys.stderr)
    mark = f"SEEN IN TRAINING: {len(seen)} of {len(res.utterances)} scored utterances " \
           "were training data; these figures flatter the model" if seen else ""
    if args.json:
        out = res.as_dict()
        out["model"] = {"algorithm": model.algorithm, "label": _label(model)}
        out["protocol"] = "thesis"
        out["seen_in_training"] = sorted(seen)
        if seen:
            out["warning"] = mark
        print(json.dumps(out, indent=1))
        return 0
    tag = " [seen in training]" if seen else ""
    print(f"{_label(model)} on {len(res.utterances)} utterances (thesis protocol, β = "
          f"{res.beta:g}, {res.step * 1000:.1f} ms grid){tag}")
    if mark:
        print(mark)
    print(f"{'channel':<12}" + "".join(f"{m:>13}" for m in METRICS))
    for c, ch in enumerate(res.channels):
        print(f"{ch:<12}" + "".join(f"{res.channel_mean(m)[c]:13.4f}" for m in METRICS) + tag)
    print(f"{'mean':<12}" + "".join(f"{res.mean(m):13.4f}" for m in METRICS) + tag)
    print(f"{'sd (utts)':<12}" + "".join(f"{res.std(m):13.4f}" for m in METRICS) + tag)
    print()
    for line in evaluation_notes(res.mean("rmse"), res.mean("rmse_offset"), res.mean("r2")):
        print(line)
    if res.skipped:
        print(f"skipped (no phones or features): {', '.join(res.skipped)}", file=sys.stderr)
    return 0


METRIC_LEGEND = (
    ("rmse", "root-mean-square error, in the channel's units (px for video markers)"),
    ("rmse_offset", "the same with each utterance's mean offset removed (shape, not level)"),
    ("r2", "R² = 1 - SSE / variance of the measured track (1 perfect; < 0 worse than its mean)"),
    ("r", "Pearson correlation of synthesised and measured (-1..1)"),
    ("uai", "under-articulation index: std synthesised / std measured (1 ideal; < 1 moves "
            "too little)"),
)
"""What each column of `evaluate` means, printed under the table."""

VERY_NEGATIVE_R2 = -1.0
"""Below this mean R², `evaluate` explains what is likely wrong."""


def evaluation_notes(rmse: float, rmse_offset: float, r2: float) -> list[str]:
    """The legend of the metrics, and a hint when R² is very negative because of offsets."""
    lines = [f"{name:<12} {text}" for name, text in METRIC_LEGEND]
    if r2 < VERY_NEGATIVE_R2 and rmse_offset < 0.7 * rmse:
        lines += ["", f"note: R² is very negative (mean {r2:.2f}) mostly because of "
                      f"per-utterance offsets: removing each utterance's mean offset brings the "
                      f"RMSE from {rmse:.3g} to {rmse_offset:.3g}. The shapes fit better than R² "
                      "says; compare rmse_offset, or run `visemelab experiment final`, which "
                      "also scores per-utterance normalised tracks."]
    elif r2 < VERY_NEGATIVE_R2:
        lines += ["", f"note: R² is very negative (mean {r2:.2f}): the synthesised tracks vary "
                      "more than, or against, the measured ones. Check that the model was "
                      "trained on the same speaker and channels."]
    return lines


def experiment_config(args):
    """The ExperimentConfig of the command line, every value checked before data is read."""
    from core.experiments import ALGORITHMS, ExperimentConfig
    from core.parallel import check_jobs, check_scheduler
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
    if not 0.0 < args.test_fraction < 1.0:
        raise BadInput(f"--test-fraction must be between 0 and 1, got {args.test_fraction}")
    if args.subsets < 2:
        raise BadInput(f"--subsets must be at least 2, got {args.subsets}")
    if args.folds is not None and args.folds < 1:
        raise BadInput(f"--folds must be at least 1, got {args.folds}")
    if args.widen < 0:
        raise BadInput(f"--widen must be >= 0, got {args.widen}")
    if not (args.eps_rel >= 0):
        raise BadInput(f"--eps-rel must be >= 0, got {args.eps_rel}")
    try:
        check_jobs(args.jobs)
    except BadInput as exc:
        raise BadInput(exc.message.replace("the job count", "--jobs")) from None
    return ExperimentConfig(test_fraction=args.test_fraction, n_subsets=args.subsets,
                            seed=args.seed, jobs=args.jobs, beta=_beta(args.blend_ramp),
                            algorithms=algs, occupancy_values=tuple(int(v) for v in occ),
                            improvement_values=imp, eps_rel=args.eps_rel,
                            max_folds=args.folds, normalised=not args.no_normalised,
                            eps_values=eps, sweep_eps=args.with_eps_sweep,
                            scheduler=check_scheduler(args.scheduler), widen=args.widen)


def _best_text(b: dict) -> str:
    parts = [f"{k}={v:g}" for k, v in b.items() if k not in ("cv_rmse", "edge")
             and isinstance(v, (int, float))]
    return ", ".join(parts) + (f" [edge: {b['edge']}]" if b.get("edge") else "")


def cmd_experiment(args) -> int:
    from core.experiments import run_experiment
    from app.cli.paths import output_folder
    cfg = experiment_config(args)
    output_folder(args.out)
    utts = _load(args.corpus_dir, args.project, args.quiet)
    t0 = time.perf_counter()
    outs = run_experiment(args.kind, utts, args.out, cfg, job=cli_job("", quiet=args.quiet),
                          notify=lambda text: print(text, file=sys.stderr, flush=True))
    dt = time.perf_counter() - t0
    for o in outs:
        if o.best:
            print(f"{o.kind}: best " + "; ".join(f"{a} {_best_text(b)}"
                                                 for a, b in o.best.items()))
        for f in o.files:
            print(f"wrote {f}")
    final = [o for o in outs if o.kind == "final"]
    if final:
        md = [f for f in final[0].files if f.suffix == ".md"]
        if md:
            print(md[0].read_text(encoding="utf-8"))
    where = f"on {cfg.scheduler}" if cfg.scheduler else f"with {args.jobs} job(s)"
    print(f"{args.kind} finished in {dt:.1f} s {where}")
    return 0


def cmd_plot_fit(args) -> int:
    from core.plots import figure_format, fit_plot_data, render_figure
    models = list(args.models)
    corpus = args.corpus
    if corpus is None and args.project is None and len(models) > 1 and Path(models[-1]).is_dir():
        corpus = models.pop()
    if not models:
        raise BadInput("give at least one MODEL.json")
    from app.cli.paths import output_file
    try:
        w, h = (int(v) for v in args.size.lower().split("x"))
    except ValueError as exc:
        raise BadInput(f"--size must be WxH in pixels, got {args.size!r}") from exc
    if not (MIN_PANEL <= w <= MAX_PANEL and MIN_PANEL <= h <= MAX_PANEL):
        raise BadInput(f"--size {w}x{h} is out of range",
                       hint=f"each side between {MIN_PANEL} and {MAX_PANEL} pixels")
    output_file(args.output)
    figure_format(args.output)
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
    panels = [fit_plot_data(m, by_id[args.utterance], args.channel, beta=_beta(args.blend_ramp),
                            model_label=_label(m)) for m in loaded]
    render_figure(panels, args.output, (w, h))     # format by suffix: .png, .pdf or .svg
    print(f"wrote {args.output}")
    return 0
