"""CLI: `plot-ensemble` (ensemble figure, difference curves, tidy CSV) and `analyse` (per-phone
errors, bilabial closure hit rate, lag report) — core.analysis from the shell.

Figures are drawn by matplotlib (Agg) in the format the suffix of -o names (.png, .pdf, .svg).
"""
from __future__ import annotations

import json
import math

from app.cli.progress import cli_job
from core.errors import BadInput

MIN_SIZE, MAX_SIZE = 200, 8000


def _source_args(p) -> None:
    p.add_argument("corpus_dir", nargs="?", default=None, metavar="CORPUS_DIR",
                   help="a corpus folder (<id>.TextGrid + <id>.features.csv / markers.csv)")
    p.add_argument("--project", default=None, metavar="P.vlab", help="a VisemeLab project")
    p.add_argument("--model", action="append", default=[], metavar="M.json",
                   help="a model file to synthesise with, or the name of a model stored in "
                        "--project (repeat for several; files are labelled by their names)")
    from core.synthesis import DEFAULT_BETA, MAX_BETA
    p.add_argument("--blend-ramp", type=float, default=DEFAULT_BETA, metavar="B",
                   help=f"blend ramp width β in (0, {MAX_BETA:g}] (default {DEFAULT_BETA:g})")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")


def register(sub) -> None:
    """Add plot-ensemble and analyse."""
    p = sub.add_parser(
        "plot-ensemble", help="time-normalised ensemble of a phone, context or class (mean, 95 % CI)",
        description="Every token of a phone (--phone), triphone context (--context L-P+R, * = "
                    "any neighbour) or attribute class (--class, e.g. bilabial), each token's "
                    "time normalised to its phone (0 = start, 1 = end), with --margin of context "
                    "either side. Draws the measured mean and each model's synthesised mean "
                    "with t-based 95 %% confidence bands; --difference adds paired difference "
                    "curves; --csv writes every sample in long format for R.")
    _source_args(p)
    p.add_argument("--channel", required=True, metavar="C",
                   help="the channel to plot, e.g. bottom_y")
    p.add_argument("--phone", default=None, metavar="P", help="X-SAMPA label of the centre phone")
    p.add_argument("--context", default=None, metavar="L-P+R", help="triphone context")
    p.add_argument("--class", dest="attribute", default=None, metavar="ATTR",
                   help="attribute class of the centre phone (bilabial, vowel, rounded, ...)")
    p.add_argument("--margin", type=float, default=0.25, metavar="F",
                   help="context either side, as a fraction of each phone (default 0.25)")
    p.add_argument("--points", type=int, default=41, metavar="N", help="samples per token")
    p.add_argument("--velocity", action="store_true",
                   help="plot the velocity (units per second) instead of the value")
    p.add_argument("--difference", nargs="?", const="auto", default=None, metavar="A,B",
                   help="add a difference panel: A − B (source names; 'measured' is one), "
                        "or each model − measured when no names are given")
    p.add_argument("--no-tokens", action="store_true", help="do not draw single tokens")
    p.add_argument("-o", "--output", required=True, metavar="FIG.png",
                   help="the figure: .png, .pdf or .svg")
    p.add_argument("--csv", default=None, metavar="OUT.csv", help="tidy long-format CSV for R")
    p.add_argument("--size", default="1000x560", metavar="WxH", help="pixels per panel")
    p.add_argument("--json", action="store_true", help="print the means and bands as JSON")
    p.set_defaults(func=cmd_plot_ensemble)

    p = sub.add_parser(
        "analyse", help="per-phone errors, bilabial closure hit rate, lag report",
        description="errors: RMSE per phone and model on one channel, worst first. closure: "
                    "does the synthesised lip opening reach closure during p/b/m where the "
                    "measured one does (closed = minimum opening in the phone at most lo + "
                    "F·(hi − lo), lo/hi the 5th/95th percentiles of the utterance's measured "
                    "opening). lag: the cross-correlation lag between synthesised and measured "
                    "per channel (ms; > 0 = synthesised late). all: the three.")
    p.add_argument("kind", choices=("errors", "closure", "lag", "all"),
                   help="errors: per-phone RMSE; closure: bilabial closure hit rate; "
                        "lag: synthesised-vs-measured lag per channel; all: every one")
    _source_args(p)
    p.add_argument("--channel", default=None, metavar="C[,C...]",
                   help="errors: the channel (required); lag: channels (default: all)")
    p.add_argument("--opening", default=None, metavar="A-B",
                   help="closure: lip opening as channel A minus channel B "
                        "(default bottom_y-top_y, or UL_y-LL_y for EMA)")
    p.add_argument("--closure-fraction", type=float, default=0.2, metavar="F",
                   help="closure: threshold as a fraction of the measured range (default 0.2)")
    p.add_argument("--max-lag", type=float, default=200.0, metavar="MS",
                   help="lag: largest lag looked for either way (default 200 ms)")
    p.add_argument("--with-silence", action="store_true", help="errors: include sil")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=cmd_analyse)


def _beta(b: float) -> float:
    from core.synthesis import check_beta
    return check_beta(b, "--blend-ramp")


def _models(args) -> list[tuple[str, object]]:
    """Each --model: a model file, or else the name of a model stored in --project."""
    from pathlib import Path

    from core.analysis import load_model_file, model_labels
    from core.analysis.models import model_from_json
    files = [m for m in args.model if Path(m).is_file()]
    labels = dict(zip(files, model_labels(files)))
    out = []
    for m in args.model:
        if m in labels:
            out.append((labels[m], load_model_file(m)))
            continue
        if args.project and Path(args.project).is_file():
            from core.store import Project
            with Project.open(args.project, readonly=True) as p:
                names = [x["name"] for x in p.models()]
                if m in names:
                    out.append((m, model_from_json(p.load_model(m), m)))
                    continue
            raise BadInput(f"no model file {m!r}, nor a model of that name in the project",
                           file=args.project,
                           hint=f"stored models: {', '.join(names)}" if names else
                           "the project has no stored models")
        raise BadInput("no such model file", file=m)
    return out


def _inputs(args):
    """(utterances, [(label, model)]) of the one source given."""
    from core.sources import load_utterances
    if bool(args.corpus_dir) == bool(args.project):
        raise BadInput("give either a corpus folder or --project P.vlab (exactly one)")
    models = _models(args)
    src = args.project or args.corpus_dir
    utts = load_utterances(src, job=cli_job("loading ", quiet=args.quiet))
    if not utts:
        raise BadInput("no utterances found", file=src)
    return utts, models


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError as exc:
        raise BadInput(f"--size must be WxH in pixels, got {text!r}") from exc
    if not (MIN_SIZE <= w <= MAX_SIZE and MIN_SIZE <= h <= MAX_SIZE):
        raise BadInput(f"--size {w}x{h} is out of range",
                       hint=f"each side between {MIN_SIZE} and {MAX_SIZE} pixels")
    return w, h


def _clean(v):
    """JSON-safe: NaN → None, numpy → lists."""
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if hasattr(v, "tolist"):
        return _clean(v.tolist())
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def _differences(ens, spec: str | None):
    from core.analysis import MEASURED, difference
    if spec is None:
        return []
    if spec == "auto":
        pairs = [(s, MEASURED) for s in ens.sources if s != MEASURED]
        if not pairs:
            raise BadInput("--difference without names needs at least one --model")
    else:
        parts = [s.strip() for s in spec.split(",")]
        if len(parts) != 2 or not all(parts):
            raise BadInput(f"--difference takes two source names A,B, not {spec!r}",
                           hint=f"sources: {', '.join(ens.sources)}")
        pairs = [tuple(parts)]
    return [difference(ens, a, b) for a, b in pairs]


def cmd_plot_ensemble(args) -> int:
    from core.analysis import (difference_plot, ensemble, ensemble_plot, make_selection,
                               mean_band, write_tidy_csv)
    from core.fileio import check_output_file
    from core.plots import figure_format, render_figure
    check_output_file(args.output)
    figure_format(args.output)
    if args.csv:
        check_output_file(args.csv)
    size = _size(args.size)
    selection = make_selection(args.phone, args.context, args.attribute)
    utts, models = _inputs(args)
    ens = ensemble(utts, args.channel, selection, models, context=args.margin,
                   n_points=args.points, quantity="velocity" if args.velocity else "value",
                   beta=_beta(args.blend_ramp), job=cli_job("ensemble ", quiet=args.quiet))
    diffs = _differences(ens, args.difference)
    panels = [ensemble_plot(ens, tokens=not args.no_tokens)]
    if diffs:
        panels.append(difference_plot(ens, diffs))
    render_figure(panels, args.output, size)
    if args.csv:
        write_tidy_csv(ens, args.csv, extra=diffs)
    if args.json:
        out = {"channel": ens.channel, "selection": selection.label, "quantity": ens.quantity,
               "n_tokens": len(ens.tokens), "tau": ens.tau,
               "tokens": [t.key for t in ens.tokens],
               "sources": {b.source: {"mean": b.mean, "lo": b.lo, "hi": b.hi, "n": b.count}
                           for b in ens.bands() + [mean_band(d.values, d.source) for d in diffs]}}
        print(json.dumps(_clean(out)))
    else:
        print(f"{selection.label}: {len(ens.tokens)} tokens of {ens.channel} from "
              f"{len({t.utterance for t in ens.tokens})} utterances; sources: "
              f"{', '.join(ens.sources)}")
        print(f"wrote {args.output}")
        if args.csv:
            print(f"wrote {args.csv}")
    return 0


def _print_errors(rows, labels) -> None:
    print(f"{'phone':<8}{'tokens':>7}{'samples':>9}" + "".join(f"{lab[:12]:>13}" for lab in labels))
    for r in rows:
        print(f"{r.phone:<8}{r.n_tokens:>7}{r.n_samples:>9}"
              + "".join(f"{r.rmse[lab]:13.4f}" for lab in labels))


def _print_closure(rep) -> None:
    print(f"bilabial closure ({rep.opening[0]} − {rep.opening[1]}, threshold lo + "
          f"{rep.fraction:g}·(hi − lo) per utterance)")
    for r in rep.rates:
        print(f"  {r.model}: {r.n_hits}/{r.n_measured_closed} measured closures reached "
              f"({100 * r.hit_rate:.1f} %), {r.n_false} closures where the measured lips stay "
              f"open, {r.n_tokens} tokens")


def _print_lag(rows) -> None:
    print(f"{'model':<14}{'channel':<12}{'lag ms':>8}{'r peak':>8}{'r at 0':>8}"
          f"{'median ms':>10}{'utts':>6}")
    for r in rows:
        print(f"{r.model[:13]:<14}{r.channel:<12}{r.lag_ms:8.1f}{r.r_peak:8.3f}{r.r_zero:8.3f}"
              f"{r.median_lag_ms:10.1f}{r.n_utterances:6d}")


def cmd_analyse(args) -> int:
    from core.analysis import closure_report, lag_report, phone_error_table
    beta = _beta(args.blend_ramp)
    if args.kind in ("errors", "all") and not args.channel:
        raise BadInput("the per-phone error table needs --channel C")
    if not args.model:
        raise BadInput(f"analyse {args.kind} compares models with the measurements: "
                       "give at least one --model M.json")
    if not 0 < args.max_lag <= 2000:
        raise BadInput(f"--max-lag must be in (0, 2000] ms, got {args.max_lag}")
    utts, models = _inputs(args)
    labels = [lab for lab, _ in models]
    chans = [c.strip() for c in (args.channel or "").split(",") if c.strip()]
    out: dict = {}
    cache: dict = {}                     # each utterance synthesised once per model
    if args.kind in ("errors", "all"):
        if len(chans) != 1:
            raise BadInput("the per-phone error table takes one --channel")
        rows = phone_error_table(utts, models, chans[0], beta=beta,
                                 include_silence=args.with_silence,
                                 job=cli_job("errors ", quiet=args.quiet), cache=cache)
        out["errors"] = {"channel": chans[0], "rows": [r.as_dict() for r in rows]}
        if not args.json:
            print(f"RMSE per phone on {chans[0]}, worst first (by {labels[0]})")
            _print_errors(rows, labels)
    if args.kind in ("closure", "all"):
        rep = closure_report(utts, models, opening=args.opening, fraction=args.closure_fraction,
                             beta=beta, job=cli_job("closure ", quiet=args.quiet), cache=cache)
        out["closure"] = rep.as_dict()
        if not args.json:
            _print_closure(rep)
    if args.kind in ("lag", "all"):
        rows = lag_report(utts, models, channels=chans or None, max_lag=args.max_lag / 1000.0,
                          beta=beta, job=cli_job("lag ", quiet=args.quiet), cache=cache)
        out["lag"] = [r.as_dict() for r in rows]
        if not args.json:
            _print_lag(rows)
    if args.json:
        print(json.dumps(_clean(out)))
    return 0
