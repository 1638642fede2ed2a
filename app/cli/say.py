"""CLI: `say` — text (or a recording with its transcript) → a talking face (.mp4), its phones
(.TextGrid), trajectories (.csv) or a Blender script (.py), chosen by the suffix of -o."""
from __future__ import annotations

import sys
from pathlib import Path

from app.cli.progress import cli_job
from core.errors import BadInput


def register(sub) -> None:
    """Add say."""
    p = sub.add_parser(
        "say", help="say a sentence: face video with audio, TextGrid, trajectories or Blender",
        description="Speak TEXT with espeak-ng (an MBROLA voice when installed), synthesise the "
                    "face's channels with a model over its timed phones, and write -o by its "
                    "suffix: .mp4 (rendered face with the audio), .TextGrid (phones and words), "
                    ".csv (trajectories at --fps) or .py (Blender script with the audio strip). "
                    "With --audio WAV, TEXT is the recording's transcript and its phones come "
                    "from the aligner (lip-sync mode).")
    p.add_argument("text", metavar="TEXT", help="the sentence to say (or the transcript of --audio)")
    p.add_argument("-o", "--output", required=True, metavar="OUT.{mp4,TextGrid,csv,py}",
                   help="what to write, chosen by the suffix")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--model", default=None, metavar="M.json", help="a trained model file")
    src.add_argument("--project", default=None, metavar="P.vlab",
                     help="use this project's recommended (best) model, else its latest")
    p.add_argument("--model-name", default=None, metavar="NAME",
                   help="with --project: the stored model to use instead of the best")
    p.add_argument("--audio", default=None, metavar="WAV",
                   help="animate this recording instead of speaking (phones from the aligner)")
    p.add_argument("--fps", type=float, default=25.0, help="video/animation frame rate (default 25)")
    p.add_argument("--size", default="640x480", metavar="WxH", help=".mp4 frame size (default 640x480)")
    p.add_argument("--voice", default=None, help="espeak-ng voice (default en-us)")
    p.add_argument("--wpm", type=int, default=160, help="speaking rate, words per minute (default 160)")
    p.add_argument("--blend-ramp", type=float, default=0.5, metavar="B",
                   help="synthesis blend ramp β in (0, 0.5] (default 0.5)")
    p.add_argument("--map", default=None, metavar="MAP.json",
                   help=".py only: shape-key map (default: the shipped map fitted to the model's "
                        "training data)")
    p.add_argument("--object", default=None, metavar="NAME", help=".py only: the Blender object")
    p.add_argument("--title", default=None, help=".mp4 only: a caption drawn on the video")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=cmd_say)

    p = sub.add_parser(
        "side-by-side", help="video: the recording | its measured face | each model's face",
        description="Render one utterance side by side: the recorded video (when there is one), "
                    "the face driven by its measured channels, and the face driven by each "
                    "model's synthesis over its phones, with the phone labels scrolling under "
                    "them and the recording's audio. H.264 MP4.")
    p.add_argument("source", metavar="P.vlab|CORPUS_DIR", help="a project or a corpus folder")
    p.add_argument("--utterance", required=True, metavar="ID", help="the utterance to show")
    p.add_argument("--model", action="append", default=[], metavar="M.json",
                   help="a model file (repeatable)")
    p.add_argument("--stored", action="append", default=[], metavar="NAME",
                   help="a model stored in the project (repeatable)")
    p.add_argument("-o", "--output", required=True, metavar="OUT.mp4", help="the video to write")
    p.add_argument("--fps", type=float, default=25.0, help="video frame rate (default 25)")
    p.add_argument("--panel", default="480x360", metavar="WxH", help="size of each panel")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=cmd_side_by_side)


def _size(text: str) -> tuple[int, int]:
    w, x, h = text.lower().partition("x")
    try:
        return int(w), int(h)
    except ValueError:
        raise BadInput(f"--size {text!r} is not WIDTHxHEIGHT, e.g. 640x480") from None


def cmd_say(args) -> int:
    from core.render.say import load_predictor, output_kind, project_predictor, say
    from core.synthesis import check_beta
    kind = output_kind(args.output)
    if args.model_name and not args.project:
        raise BadInput("--model-name needs --project P.vlab")
    if args.wpm < 80 or args.wpm > 450:
        raise BadInput(f"--wpm must be between 80 and 450, got {args.wpm}")
    try:
        beta = check_beta(args.blend_ramp)
    except BadInput:
        raise BadInput(f"--blend-ramp must be in (0, 0.5], got {args.blend_ramp}") from None
    if args.audio is not None and not Path(args.audio).is_file():
        raise BadInput("audio file not found" if not Path(args.audio).exists() else
                       "is a folder, not an audio file", file=args.audio, where="--audio")
    predictor, label, utts = None, "", None
    if args.model:
        predictor, label = load_predictor(args.model)
    elif args.project:
        predictor, label = project_predictor(args.project, args.model_name)
    elif kind != "textgrid":
        raise BadInput("say needs a model to animate the face",
                       hint="give --model M.json, or --project P.vlab to use its best model")
    skmap = None
    if kind == "blender":
        skmap = _blender_map(args, predictor)
    res = say(args.text, args.output, predictor, label, audio=args.audio, fps=args.fps,
              size=_size(args.size), beta=beta, voice=args.voice, wpm=args.wpm, skmap=skmap,
              fit_stats=utts, object_name=args.object, title=args.title,
              job=cli_job("rendering ", quiet=args.quiet) if kind == "mp4" else None)
    n_ph = sum(1 for p in res.spoken.phones if p.label != "sil")
    print(f"wrote {res.path}: {res.kind}, {res.spoken.duration:.2f} s, {n_ph} phones from "
          f"{res.spoken.source}" + (f", model {label}" if label else ""))
    for w in res.warnings:
        print(f"warning: {w}", file=sys.stderr)
    return 0


def _blender_map(args, predictor):
    """--map as given, else the default map fitted to the model's training data."""
    from core.export import ShapeKeyMap
    from core.export.autofit import default_map_for
    if args.map:
        return ShapeKeyMap.load(args.map, known_channels=None)
    utts = None
    if args.project:
        from core.sources import load_utterances
        utts = load_utterances(args.project, job=cli_job("loading ", quiet=args.quiet))
    return default_map_for(predictor, utts)


def _utterance(source: str, rec_id: str):
    """(utterance, video path or None, audio path or None) from a project or a corpus folder."""
    src = Path(source)
    if src.is_dir():
        from core.importers.corpus import read_corpus
        utts = {u.recording.id: u for u in read_corpus(src, strict=False).utterances}
        if rec_id not in utts:
            raise BadInput(f"no utterance {rec_id!r} in the corpus", file=src)
        u = utts[rec_id]
        video = src / u.recording.video if u.recording.video else None
        audio = src / u.recording.audio if u.recording.audio else None
        return u, video, audio
    from core.store import Project
    with Project.open(src, readonly=True) as p:
        if rec_id not in [r.id for r in p.recordings()]:
            raise BadInput(f"no recording {rec_id!r} in the project", file=src)
        return p.utterance(rec_id), p.media_path(rec_id, "video"), p.media_path(rec_id, "audio")


def cmd_side_by_side(args) -> int:
    from core.evaluation import synthesise_any
    from core.fileio import check_output_file
    from core.render import render_side_by_side
    from core.render.say import load_predictor, project_predictor
    if Path(args.output).suffix.lower() != ".mp4":
        raise BadInput("the output must be an .mp4 file", file=args.output)
    check_output_file(args.output)
    if args.stored and Path(args.source).is_dir():
        raise BadInput("--stored needs a project (P.vlab), not a corpus folder")
    u, video, audio = _utterance(args.source, args.utterance)
    if u.alignment is None:
        raise BadInput(f"utterance {args.utterance} has no phones", hint="align it first")
    models = [(load_predictor(m)[0], Path(m).stem) for m in args.model]
    models += [(project_predictor(args.source, name)[0], name) for name in args.stored]
    synth = [(name, synthesise_any(m, u.alignment.phones, rate=100.0)) for m, name in models]
    video = video if video is not None and video.exists() else None
    audio = audio if audio is not None and audio.exists() else None
    out = render_side_by_side(args.output, phones=u.alignment.phones, measured=u.features,
                              synthesised=synth, video=video, markers=u.markers, audio=audio,
                              fps=args.fps, panel_size=_size(args.panel),
                              job=cli_job("rendering ", quiet=args.quiet))
    panels = (["recording"] if video else []) + (["measured"] if u.features is not None else []) \
        + [n for n, _ in synth]
    print(f"wrote {out}: {' | '.join(panels)}" + ("" if audio else " (no audio)"))
    return 0
