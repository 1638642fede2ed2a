"""CLI: `export` (feature track → shape-key animation: CSV, keyframe JSON or Blender script) and
`export-map` (fit a shape-key map to a corpus). Imports only core; every file is written atomically.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from app.cli.progress import cli_job
from core.errors import BadInput


def register(sub) -> None:
    """Add export and export-map."""
    p = sub.add_parser(
        "export", help="export shape-key animation (CSV, keyframe JSON or Blender .py script)",
        description="Map feature channels to shape-key values (thesis table 5.1) and write them per "
                    "animation frame. The track is synthesised from MODEL.json + PHONES.TextGrid, "
                    "or read from a measured --features CSV. The output format follows the "
                    "suffix of -o: .csv (frame,time,<keys>), .json (keyframes) or .py (a script "
                    "to run inside Blender).")
    p.add_argument("inputs", nargs="*", metavar="MODEL.json PHONES.TextGrid",
                   help="a trained model and the phone TextGrid to synthesise")
    p.add_argument("--features", default=None, metavar="FEATURES.csv",
                   help="export a measured feature track instead of synthesising")
    p.add_argument("-o", "--output", required=True, metavar="OUT.{csv,json,py}",
                   help="output file; its suffix picks the format")
    _map_args(p)
    p.add_argument("--fit-from", default=None, metavar="CORPUS_DIR|P.vlab",
                   help="fit the map's scales and offsets to this corpus's measured features "
                        "first (overridden values are kept)")
    p.add_argument("--fps", type=float, default=25.0, help="animation frame rate (default 25)")
    p.add_argument("--frame-start", type=int, default=1, metavar="N",
                   help="Blender frame of time 0 (default 1)")
    from core.synthesis import DEFAULT_BETA, MAX_BETA
    p.add_argument("--blend-ramp", type=float, default=DEFAULT_BETA, metavar="B",
                   help=f"synthesis blend ramp β in (0, {MAX_BETA:g}] (default {DEFAULT_BETA:g})")
    p.add_argument("--tier", default="phones", help="phone tier name (default: phones)")
    p.add_argument("--alphabet", default="xsampa", choices=("xsampa", "arpabet", "ipa", "sampa"),
                   help="label alphabet of the phone tier (default: xsampa)")
    p.add_argument("--object", default=None, metavar="NAME",
                   help=".py only: the Blender object to key (default: the active object)")
    p.add_argument("--audio", default=None, metavar="AUDIO.wav",
                   help=".py only: add this audio to Blender's sequencer at the first frame")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser(
        "export-map", help="fit a shape-key map to a corpus and write it as JSON",
        description="Set each shape key's scale and offset so that the rest pose (median over the "
                    "silences) maps to 0 and the --high percentile of its driver maps to 1. "
                    "Values set with --set (or marked as overrides in --map) are kept.")
    p.add_argument("--fit-from", required=True, metavar="CORPUS_DIR|P.vlab",
                   help="the corpus or project whose measured features the map is fitted to")
    p.add_argument("-o", "--output", required=True, metavar="MAP.json",
                   help="where to write the fitted shape-key map")
    _map_args(p)
    p.add_argument("--clear-overrides", action="store_true",
                   help="forget the overrides of --map and fit every scale and offset")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=cmd_export_map)


def _map_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--map", default=None, metavar="MAP.json",
                   help="shape-key map (default: resources/shapekeys/default.json)")
    p.add_argument("--set", action="append", default=[], metavar="KEY.scale=V",
                   help="override a key's scale or offset (repeatable), e.g. jaw.scale=0.08")
    p.add_argument("--high", type=float, default=98.0, metavar="PCT",
                   help="percentile of the driver that maps to 1 when fitting (default 98)")


# ---------------------------------------------------------------------------------------------

def _overrides(skmap, items: list[str]):
    """Apply `KEY.scale=V` / `KEY.offset=V` overrides (marked as such in the map)."""
    for item in items:
        lhs, eq, rhs = item.partition("=")
        name, dot, param = lhs.strip().rpartition(".")
        if not eq or not dot or param not in ("scale", "offset"):
            raise BadInput(f"--set {item!r}: expected KEY.scale=VALUE or KEY.offset=VALUE")
        try:
            value = float(rhs)
        except ValueError:
            raise BadInput(f"--set {item!r}: {rhs!r} is not a number") from None
        if not math.isfinite(value):
            raise BadInput(f"--set {item!r}: the value must be finite")
        try:
            skmap = skmap.with_override(name, **{param: value})
        except BadInput as exc:
            raise BadInput(f"--set {item!r}: {exc.message}", hint=exc.hint) from None
    return skmap


def _map(args, channels=None):
    """The map of --map (or the default), with --set overrides, fitted to --fit-from if given."""
    from core.export import ShapeKeyMap, fit_from_utterances
    skmap = ShapeKeyMap.load(args.map, known_channels=None) if args.map else ShapeKeyMap.default()
    if getattr(args, "clear_overrides", False):
        skmap = skmap.without_overrides()
    skmap = _overrides(skmap, args.set)
    map_file = args.map or "the default shape-key map"
    if channels is not None:
        skmap.check_channels(channels, file=map_file, what="the track to export")
    if not args.fit_from:
        return skmap, None
    from core.sources import load_utterances
    utts = load_utterances(args.fit_from, job=cli_job("loading ", quiet=args.quiet))
    if not utts:
        raise BadInput("no utterances found", file=args.fit_from)
    for u in utts:
        if u.features is not None:
            skmap.check_channels(u.features.channels, file=map_file,
                                 what=f"the measured features of {u.recording.id}")
    skmap, fits = fit_from_utterances(skmap, utts, high=args.high,
                                      source=Path(args.fit_from).name, job=None)
    return skmap, fits


def _print_fits(fits) -> None:
    print(f"{'key':<18}{'rest':>10}{'high':>10}{'scale':>10}{'offset':>10}  fitted        rest from")
    for f in fits:
        print(f"{f.name:<18}{f.rest:10.3f}{f.high:10.3f}{f.scale:10.4f}{f.offset:10.4f}  "
              f"{'+'.join(f.fitted) or '-':<13} {f.rest_from}")


def _track(args):
    """The feature track to export: measured (--features) or synthesised (model + TextGrid)."""
    if args.features and args.inputs:
        raise BadInput("give either MODEL.json PHONES.TextGrid or --features FEATURES.csv, "
                       "not both")
    if args.features:
        from core.importers.csvio import read_features_csv
        return read_features_csv(args.features), f"features {Path(args.features).name}", None
    if len(args.inputs) != 2:
        raise BadInput("give MODEL.json PHONES.TextGrid (two files) or --features FEATURES.csv",
                       hint=f"got {len(args.inputs)} positional argument(s)")
    from app.cli.models import read_phones
    from core.models import load_model
    from core.synthesis import check_beta, synthesise
    model_path, tg = args.inputs
    beta = check_beta(args.blend_ramp, "--blend-ramp")
    model = load_model(model_path)                  # any family (synthesise takes each)
    al = read_phones(tg, args.tier, args.alphabet)
    track = synthesise(model, al.phones, rate=args.fps, beta=beta)
    return track, f"{model.algorithm} model {Path(model_path).name} on {Path(tg).name}", model


def cmd_export(args) -> int:
    import numpy as np

    from core.export import FORMATS, animate, check_fps, write_animation
    out = Path(args.output)
    kind = FORMATS.get(out.suffix.lower())
    if kind is None:
        raise BadInput(f"unknown output format {out.suffix or '(no suffix)'!r}", file=out,
                       hint="use .csv (values per frame), .json (keyframes) or .py (Blender script)")
    if kind != "blender" and (args.object or args.audio):
        raise BadInput("--object and --audio only apply to a Blender script (-o OUT.py)")
    if args.audio and not Path(args.audio).is_file():
        raise BadInput("audio file not found" if not Path(args.audio).exists() else
                       "is a folder, not an audio file", file=args.audio, where="--audio")
    from app.cli.paths import output_file
    output_file(out)
    try:
        fps = check_fps(args.fps)
    except BadInput:
        raise BadInput(f"--fps must be in (0, 1000], got {args.fps}") from None
    track, source, model = _track(args)
    skmap, fits = _map(args, channels=track.channels)
    if fits is not None and not args.quiet:
        _print_fits(fits)
    elif fits is None and not args.map and model is not None:
        from core.export.autofit import default_map_for
        skmap = default_map_for(model, skmap=skmap)
        if not args.quiet:
            print(f"note: the default map was fitted to the {skmap.fitted_from}", file=sys.stderr)
    elif fits is None and not args.map:
        print(f"note: the default map was fitted to {skmap.fitted_from or 'no corpus'}; fit it "
              f"to your speaker with --fit-from CORPUS_DIR", file=sys.stderr)
    from core.export.autofit import clipping_warnings
    for w in clipping_warnings(track, skmap):
        print(f"warning: {w}", file=sys.stderr)
    anim = animate(track, skmap, fps=fps, frame_start=args.frame_start)
    audio = str(Path(args.audio).resolve()) if args.audio else None
    write_animation(anim, out, object_name=args.object, audio=audio, source=source)
    n_missing = int(np.isnan(anim.values).any(axis=1).sum())
    print(f"wrote {out}: {len(anim.frames)} frames at {fps:g} fps (frames "
          f"{int(anim.frames[0])}-{int(anim.frames[-1])}), {len(anim.names)} shape keys: "
          f"{', '.join(anim.names)}")
    if n_missing:
        print(f"warning: {n_missing} frame(s) have no measured value for some key and get no "
              f"keyframe there", file=sys.stderr)
    return 0


def cmd_export_map(args) -> int:
    from app.cli.paths import output_file
    output_file(args.output)
    skmap, fits = _map(args)
    skmap.save(args.output)
    if not args.quiet:
        _print_fits(fits)
    print(f"wrote {args.output}: {len(skmap.keys)} shape keys fitted to {args.fit_from}")
    return 0
