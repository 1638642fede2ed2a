"""Read a corpus folder: per utterance `<id>.TextGrid` + features/markers CSV, video, wav (or EMA files).

Everything is read and validated; nothing is written. Of a video only the first frame is decoded
(import must be fast), and of audio only the header, so that an empty or corrupt media file is
reported here; the frame size comes from `corpus.json` when that file gives one.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..checks import rate_problem
from ..errors import BadInput
from ..features import features_from_markers
from ..jobs import Job
from ..model import SILENCE, Alignment, FeatureTrack, MarkerTrack, Recording, Utterance
from ..textgrid_io import read_alignment, validate_textgrid
from .csvio import frame_rate, read_features_csv, read_markers_csv
from .media import probe_audio, probe_video

VIDEO_EXTS: tuple[str, ...] = (".avi", ".mp4", ".mpg", ".mov")
TRACK_TOLERANCE_FRAMES = 1.5
"""Non-silence phones may end this many frames after the last sample before it is an error."""


@dataclass
class CorpusRead:
    """The utterances read from a corpus folder, the problems (warnings) met, and the folder.

    Media paths in each Recording are relative to `folder`.
    """

    utterances: list[Utterance]
    problems: list[str] = field(default_factory=list)
    folder: Path | None = None


def _index(folder: Path) -> dict[str, dict[str, str]]:
    """{id: {kind: file name}} for the files of the folder format (suffixes matched without case)."""
    kinds = {".textgrid": "textgrid", ".features.csv": "features", ".markers.csv": "markers",
             ".wav": "audio", ".ema": "ema", ".mat": "mat", ".txy": "txy", ".lab": "lab"}
    kinds.update({e: "video" for e in VIDEO_EXTS})
    out: dict[str, dict[str, str]] = {}
    with os.scandir(folder) as it:
        names = sorted(e.name for e in it if e.is_file())
    for name in names:
        low = name.lower()
        for suf in sorted(kinds, key=len, reverse=True):
            if low.endswith(suf) and len(name) > len(suf):
                uid, kind = name[:-len(suf)], kinds[suf]
                slot = out.setdefault(uid, {})
                if kind == "video" and "video" in slot:
                    slot.setdefault("extra_video", name)
                else:
                    slot.setdefault(kind, name)
                break
    return out


def _metadata(folder: Path, problems: list[str]) -> dict:
    p = folder / "corpus.json"
    if not p.exists():
        return {}
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        problems.append(f"{p}: not readable JSON ({exc}); ignored")
        return {}
    return data if isinstance(data, dict) else {}


def _frame_size(meta: dict) -> tuple[int, int] | None:
    fs = meta.get("frame_size")
    try:
        if isinstance(fs, dict):
            return int(fs["width"]), int(fs["height"])
        if isinstance(fs, (list, tuple)) and len(fs) == 2:
            return int(fs[0]), int(fs[1])
    except (KeyError, TypeError, ValueError):
        pass
    return None


def _meta_fps(meta: dict, folder: Path) -> float:
    """corpus.json's frame rate (25 when it gives none); BadInput when it gives nonsense."""
    value = meta.get("fps", 25.0) or 25.0
    try:
        fps = float(value)
    except (TypeError, ValueError):
        fps = float("nan")
    if isinstance(value, bool) or rate_problem(fps) is not None:
        raise BadInput(f"fps {value!r} is not a frame rate", file=folder / "corpus.json",
                       where="fps")
    return fps


def _texts(meta: dict) -> dict[str, str]:
    utts = meta.get("utterances")
    if isinstance(utts, list):
        return {str(u["id"]): str(u.get("text", "")) for u in utts
                if isinstance(u, dict) and "id" in u}
    return {}


def _brief(p) -> str:
    """A validation problem without its file name (the BadInput already names the file)."""
    return (f"{p.time:.3f} s: " if p.time is not None else "") + p.message


def read_alignment_checked(path: Path, phone_tier: str = "phones", alphabet: str = "xsampa"
                           ) -> tuple[Alignment, list[str]]:
    """Validate a TextGrid (every problem), then read it; errors raise one BadInput listing them."""
    found = validate_textgrid(path, phone_tier=phone_tier, alphabet=alphabet)
    errors = [p for p in found if p.severity == "error"]
    warnings = [str(p) for p in found if p.severity != "error"]
    if errors:
        first = errors[0]
        more = "" if len(errors) == 1 else \
            f" (and {len(errors) - 1} more: " + "; ".join(_brief(p) for p in errors[1:6]) + \
            (" ..." if len(errors) > 6 else "") + ")"
        where = " ".join(x for x in (f"tier {first.tier}" if first.tier else "",
                                     f"at {first.time:.3f} s" if first.time is not None else "")
                         if x)
        raise BadInput(f"{first.message}{more}", file=path, where=where or None)
    return read_alignment(path, phone_tier=phone_tier, alphabet=alphabet), warnings


def check_track_covers(alignment: Alignment, track_end: float, fps: float, csv_name: str,
                       tg_name: str) -> list[str]:
    """BadInput if non-silence runs > 1.5 frames past the track's end; a warning for silence."""
    tol = TRACK_TOLERANCE_FRAMES / fps
    speech_end = max((p.end for p in alignment.phones if p.label != SILENCE), default=0.0)
    if speech_end > track_end + tol:
        last = next(p for p in reversed(alignment.phones) if p.label != SILENCE)
        raise BadInput(f"the feature track ends at {track_end:.3f} s but the TextGrid has speech "
                       f"up to {speech_end:.3f} s ({last.label!r} {last.start:.3f}-{last.end:.3f} s)",
                       file=csv_name, where=f"vs {tg_name}",
                       hint="the track is shorter than its TextGrid: truncated CSV or wrong TextGrid?")
    if alignment.phones and alignment.phones[-1].end > track_end + tol:
        p = alignment.phones[-1]
        return [f"{tg_name}: trailing silence runs to {p.end:.3f} s, past the end of the track "
                f"({track_end:.3f} s); segments past the end are left out of the database"]
    return []


def _read_one(folder: Path, uid: str, files: dict[str, str], phone_tier: str, alphabet: str,
              meta: dict, texts: dict[str, str]) -> tuple[Utterance, list[str]]:
    problems: list[str] = []
    tg = folder / files["textgrid"]
    features: FeatureTrack | None = None
    markers: MarkerTrack | None = None
    if "features" in files:
        features = read_features_csv(folder / files["features"])
    if "markers" in files:
        markers = read_markers_csv(folder / files["markers"])
    video = files.get("video")
    vinfo = probe_video(folder / video) if video else None
    audio_s = probe_audio(folder / files["audio"]) if "audio" in files else None
    if features is None and markers is None and video is None:
        raise BadInput(f"utterance {uid!r} has a TextGrid but no {uid}.features.csv, "
                       f"{uid}.markers.csv or video ({', '.join(VIDEO_EXTS)})", file=tg)
    if "extra_video" in files:
        problems.append(f"{uid}: several videos; using {video}, ignoring {files['extra_video']}")
    if features is None and markers is not None:
        features = features_from_markers(markers)
    if features is not None:
        src = files.get("features", files.get("markers", ""))
        empty = [c for c, col in zip(features.channels, features.values.T)
                 if not np.isfinite(col).any()]
        if empty:
            problems.append(f"{folder / src}: channel(s) {', '.join(empty)} have no values (every "
                            f"cell empty or NaN); their segments are left out of the database")
    if markers is not None and features is not None and len(markers.times) != len(features.times):
        problems.append(f"{uid}: markers.csv has {len(markers.times)} frames, features.csv "
                        f"{len(features.times)}")
    alignment, warn = read_alignment_checked(tg, phone_tier, alphabet)
    problems.extend(warn)
    track = features if features is not None else None
    meta_fps = _meta_fps(meta, folder)
    src = folder / files.get("features", files.get("markers", ""))
    fps = frame_rate(track.times, meta_fps, file=src) if track is not None else meta_fps
    if track is not None:
        csv_name = str(folder / files.get("features", files.get("markers", "")))
        problems.extend(check_track_covers(alignment, track.end, fps, csv_name, tg.name))
    n_frames = len(markers.times) if markers is not None else (len(track.times) if track else 0)
    if not n_frames and vinfo is not None and vinfo.n_frames:   # video only: as it says
        n_frames, fps = vinfo.n_frames, vinfo.fps or fps
    duration = n_frames / fps if n_frames else float(alignment.xmax)
    if audio_s is not None and n_frames and audio_s < 0.8 * duration - 0.1:
        what = "video" if track is None else "track"
        raise BadInput(f"the audio is {audio_s:.2f} s but the {what} is {duration:.2f} s",
                       file=folder / files["audio"],
                       hint="the audio file is truncated or belongs to another recording")
    size = (_frame_size(meta) or (vinfo.size if vinfo else None)) if video else None
    rec = Recording(id=uid, video=video, audio=files.get("audio"), fps=float(fps),
                    n_frames=int(n_frames), duration=float(duration), transcript=texts.get(uid, ""),
                    source="corpus", frame_size=size)
    return Utterance(recording=rec, alignment=alignment, markers=markers, features=features), problems


def _read_ema(folder: Path, uid: str, files: dict[str, str]):
    if "mat" in files:
        from .haskins import read_haskins
        return read_haskins(folder / files["mat"])
    if "ema" in files and "lab" in files:
        from .mocha import read_mocha
        return read_mocha(folder / files["ema"], folder / files["lab"])
    if "txy" in files and "lab" in files:
        from .xrmb import read_xrmb
        return read_xrmb(folder / files["txy"], folder / files["lab"])
    return None


def read_corpus(folder: str | Path, phone_tier: str = "phones", strict: bool = True,
                job: Job | None = None, alphabet: str = "xsampa") -> CorpusRead:
    """Read and validate every utterance of a corpus folder; with strict=True any error raises
    BadInput naming file and place (after all files were checked, listing how many failed).

    `alphabet` is that of the TextGrids' phone tier (xsampa, arpabet, ipa, sampa, mocha).
    """
    folder = Path(folder)
    if not folder.exists():
        raise BadInput("corpus folder not found", file=folder)
    if not folder.is_dir():
        raise BadInput("not a folder (a corpus is a folder of <id>.TextGrid + CSV/video files)",
                       file=folder)
    job = job or Job()
    problems: list[str] = []
    meta = _metadata(folder, problems)
    texts = _texts(meta)
    index = _index(folder)
    ids = [u for u, f in index.items()
           if "textgrid" in f or "mat" in f or ({"ema", "lab"} <= f.keys())
           or ({"txy", "lab"} <= f.keys())]
    for u, f in index.items():
        if u not in ids and ({"features", "markers", "video"} & f.keys()):
            problems.append(f"{u}: no {u}.TextGrid; its files were skipped")
    if not ids:
        raise BadInput("no utterances found: the folder has no <id>.TextGrid (or EMA .ema/.mat/.txy "
                       "with .lab) files", file=folder)
    utts: list[Utterance] = []
    errors: list[BadInput] = []
    for k, uid in enumerate(ids):
        job.step(k, len(ids), f"reading {uid}")
        try:
            if "textgrid" in index[uid]:
                utt, probs = _read_one(folder, uid, index[uid], phone_tier, alphabet, meta, texts)
            else:
                utt, probs = _read_ema(folder, uid, index[uid])
        except BadInput as exc:
            errors.append(exc)
            if not strict:
                problems.append(f"error: {exc}; utterance {uid!r} skipped")
            continue
        utts.append(utt)
        problems.extend(probs)
    job.step(len(ids), len(ids), f"read {len(utts)} utterances")
    if errors and strict:
        first = errors[0]
        if len(errors) > 1:
            rest = "; ".join(str(e) for e in errors[1:4]) + (" ..." if len(errors) > 4 else "")
            msg = f"{first.message} [{len(errors)} of {len(ids)} utterances have errors; also: {rest}]"
        else:
            msg = first.message
        raise BadInput(msg, file=first.file, where=first.where, hint=first.hint)
    if not utts:
        raise BadInput(f"none of the {len(ids)} utterances could be read", file=folder)
    return CorpusRead(utts, problems, folder)
