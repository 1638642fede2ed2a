"""Generate the demo corpus: TextGrids, marker/feature CSVs, video, audio, events, corpus.json."""
from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import BadInput
from ..features import features_from_markers
from ..fileio import ensure_folder
from ..jobs import Job
from ..model import CHANNELS, MARKERS, Alignment, MarkerTrack, PointStatus
from .coarticulation import articulate
from .face import FaceGeometry, markers_from_articulation
from .render import EXTENSIONS, render_video
from .speech import SAMPLE_RATE, SpeechPlan, espeak_available, plan_utterance

GENERATOR = "visemelab demo"
GENERATOR_VERSION = "1.0"
MARKER_HEADER = ["frame", "time"] + [f"{m}_{a}" for m in MARKERS for a in "xy"]
FEATURE_HEADER = ["time", *CHANNELS]
EVENT_NOTE = ("frames are 0-based video frame indices; markers.csv keeps the true position of an "
              "occluded marker")
OCCLUSION_PROB = 0.2
FLICKER_PROB = 0.2
HAND_DIRECTION = {"nose": np.pi * 0.8, "top": np.pi * 0.75, "bottom": np.pi * 0.25, "chin": 0.0,
                  "left": -np.pi / 2, "right": np.pi / 2}
"""Where the occluding hand comes from, per marker (radians from straight down, + towards +x)."""


@dataclass
class DemoUtterance:
    """Everything generated for one utterance before it is written."""

    id: str
    plan: SpeechPlan
    times: np.ndarray         # (F,) frame times
    xy: np.ndarray            # (F, 6, 2) marker positions, rounded as written
    events: dict


def _check_args(n_utterances: int, size, fps: float, codec: str) -> tuple[int, int]:
    if not isinstance(n_utterances, (int, np.integer)) or not 1 <= int(n_utterances) <= 10000:
        raise BadInput(f"number of utterances must be 1..10000, not {n_utterances!r}")
    try:
        w, h = int(size[0]), int(size[1])
    except (TypeError, ValueError, IndexError):
        raise BadInput(f"frame size must be (width, height), not {size!r}") from None
    if w < 160 or h < 120 or w > 4096 or h > 4096 or w % 2 or h % 2:
        raise BadInput(f"frame size {w}x{h} is not usable", hint="even sizes from 160x120 to 4096x4096")
    if not (5.0 <= float(fps) <= 240.0):
        raise BadInput(f"frame rate {fps!r} is out of range", hint="5..240 frames per second")
    if codec not in EXTENSIONS:
        raise BadInput(f"unknown codec {codec!r}", hint=f"use one of {', '.join(EXTENSIONS)}")
    return w, h


def _events(rng: np.random.Generator, n_frames: int) -> dict:
    """Occasional brief occlusions of one marker by a finger, and lighting flicker."""
    occ, flick = [], []
    if n_frames > 14 and rng.random() < OCCLUSION_PROB:
        marker = MARKERS[int(rng.integers(len(MARKERS)))]
        length = int(rng.integers(3, 7))
        start = int(rng.integers(3, n_frames - length - 3))
        side = 1.0 if rng.random() < 0.5 else -1.0
        base = HAND_DIRECTION[marker]
        angle = (base * side if marker in ("nose", "top", "bottom", "chin") else base) + \
            float(rng.normal(0.0, 0.15))
        occ.append({"marker": marker, "frames": list(range(start, start + length)),
                    "type": "finger", "angle": round(angle, 4)})
    if n_frames > 8 and rng.random() < FLICKER_PROB:
        start = int(rng.integers(2, n_frames - 3))
        flick.append({"frames": [start, start + 1], "gain": round(float(rng.uniform(0.8, 0.9)), 4)})
    return {"occlusions": occ, "flicker": flick, "note": EVENT_NOTE}


def make_utterance(utt_id: str, seed: int, index: int, geo: FaceGeometry, fps: float,
                   with_audio: bool) -> DemoUtterance:
    """Plan, articulate and place the markers of one utterance (deterministic for seed, index)."""
    rng_speech = np.random.default_rng([seed, index, 0])
    rng_artic = np.random.default_rng([seed, index, 1])
    rng_face = np.random.default_rng([seed, index, 2])
    rng_events = np.random.default_rng([seed, index, 3])
    plan = plan_utterance(rng_speech, with_audio=with_audio, fps=fps)
    n = int(np.floor(plan.duration * fps + 1e-6)) + 1
    times = np.arange(n) / float(fps)
    gains = np.array([rng_artic.normal(1.0, 0.08), rng_artic.normal(1.0, 0.08),
                      rng_artic.normal(1.0, 0.08), 1.0])
    artic = articulate(plan.phones, times, rng_artic, gains)
    xy = markers_from_articulation(artic, times, geo, rng_face)
    w, h = geo.size
    xy[:, :, 0] = np.clip(xy[:, :, 0], 0, w - 1)
    xy[:, :, 1] = np.clip(xy[:, :, 1], 0, h - 1)
    xy = np.round(xy, 3)   # the CSV holds 3 decimals: draw exactly what is written
    return DemoUtterance(utt_id, plan, times, xy, _events(rng_events, n))


def marker_track(times: np.ndarray, xy: np.ndarray) -> MarkerTrack:
    """A MarkerTrack of ground-truth positions (status AUTO, confidence 1)."""
    f, m = xy.shape[:2]
    return MarkerTrack(MARKERS, np.asarray(times, dtype=np.float64), xy.astype(np.float64),
                       np.full((f, m), PointStatus.AUTO, dtype=np.int8),
                       np.ones((f, m), dtype=np.float32))


def _csv(header: list[str], rows: list[str]) -> str:
    return ",".join(header) + "\n" + "\n".join(rows) + "\n"


def markers_csv_text(times: np.ndarray, xy: np.ndarray) -> str:
    """`<id>.markers.csv` text: frame, time (4 decimals), x/y per marker (3 decimals)."""
    flat = xy.reshape(len(times), -1)
    rows = [f"{k},{t:.4f}," + ",".join(f"{v:.3f}" for v in flat[k]) for k, t in enumerate(times)]
    return _csv(MARKER_HEADER, rows)


def features_csv_text(times: np.ndarray, xy: np.ndarray) -> str:
    """`<id>.features.csv` text, computed from the markers with core.features."""
    ft = features_from_markers(marker_track(times, xy))
    rows = [f"{t:.4f}," + ",".join(f"{v:.3f}" for v in ft.values[k]) for k, t in enumerate(times)]
    return _csv(FEATURE_HEADER, rows)


def atomic_write_text(path: Path, text: str) -> None:
    """Write text through a temporary file beside it (ordinary permissions), then rename."""
    tmp = path.with_name(f".{path.name}.part")
    tmp.write_text(text, encoding="utf-8", newline="\n")
    tmp.replace(path)


def _write_wav(path: Path, audio: np.ndarray) -> None:
    import soundfile as sf
    tmp = path.with_name(f".{path.name}.part")
    sf.write(str(tmp), audio, SAMPLE_RATE, subtype="PCM_16", format="WAV")
    tmp.replace(path)


def _previous_files(out: Path) -> list[str]:
    """The files a previous demo run listed in corpus.json (nothing if it was not ours)."""
    p = out / "corpus.json"
    try:
        meta = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return []
    if not isinstance(meta, dict) or meta.get("generator") != GENERATOR:
        return []
    return [f for f in meta.get("files", []) if isinstance(f, str) and "/" not in f]


def is_demo_corpus(folder: str | Path) -> bool:
    """Whether `folder` holds a corpus written by this generator (its corpus.json says so)."""
    p = Path(folder) / "corpus.json"
    try:
        meta = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(meta, dict) and meta.get("generator") == GENERATOR


def generate_corpus(out_dir, n_utterances: int = 8, seed: int = 0, size=(640, 480),
                    fps: float = 25, codec: str = "MJPG", with_audio: bool = True,
                    job: Job | None = None) -> list[str]:
    """Write a demo corpus in the folder format of ../shared/corpus; returns the utterance ids.

    Deterministic for (seed, size, fps, with_audio): utterance k depends only on seed and k.
    Files a previous demo run wrote into the folder and this one does not are removed.
    """
    w, h = _check_args(n_utterances, size, fps, codec)
    job = job or Job()
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise BadInput("output path exists and is not a folder", file=out)
    ensure_folder(out, "corpus folder")
    stale = set(_previous_files(out))
    geo = FaceGeometry.for_size((w, h))
    audio_on = bool(with_audio) and espeak_available()
    t_start = time.perf_counter()
    ids: list[str] = []
    entries: list[dict] = []
    files: list[str] = []
    n = int(n_utterances)
    for k in range(n):
        uid = f"demo_{k:04d}"
        job.step(k, n, f"utterance {uid}")
        u = make_utterance(uid, int(seed), k, geo, float(fps), audio_on)
        entries.append(_write_utterance(out, u, (w, h), float(fps), codec, int(seed) * 100003 + k))
        files.extend(entries[-1]["files"])
        ids.append(uid)
    meta = {
        "generator": GENERATOR, "generator_version": GENERATOR_VERSION,
        "seed": int(seed),
        "args": {"n_utterances": n, "seed": int(seed), "size": [w, h], "fps": float(fps),
                 "codec": codec, "with_audio": bool(with_audio)},
        "audio": _audio_summary(entries, bool(with_audio), audio_on),
        "fps": float(fps), "frame_size": [w, h],
        "pixel_convention": "image pixels, origin top-left, y down, pixel centres at integer "
                            "coordinates (OpenCV); left = image-left lip corner",
        "px_per_mm": round(geo.px_per_mm, 4), "marker_radius_px": round(geo.marker_radius, 3),
        "markers": list(MARKERS), "marker_csv_header": MARKER_HEADER,
        "feature_csv_header": FEATURE_HEADER,
        "xsampa_inventory": sorted({p for e in entries for p in e["phones"].split()}),
        "n_utterances": n,
        "total_duration_s": round(sum(e["duration_s"] for e in entries), 3),
        "wall_seconds": round(time.perf_counter() - t_start, 2),
        "utterances": entries, "files": files,
    }
    for name in sorted(stale - set(files) - {"corpus.json"}):
        try:
            (out / name).unlink()
        except FileNotFoundError:
            pass
    atomic_write_text(out / "corpus.json", json.dumps(meta, indent=1) + "\n")
    job.step(n, n, "demo corpus written")
    return ids


def _audio_summary(entries: list[dict], wanted: bool, available: bool) -> str:
    have = sum(e["audio"] is not None for e in entries)
    if not wanted:
        return "none: not asked for"
    if not available:
        return "none: espeak-ng not available"
    if have == len(entries):
        return "espeak-ng (phone timing from its phoneme events)"
    return f"espeak-ng for {have} of {len(entries)} utterances (see their warnings)"


def _write_utterance(out: Path, u: DemoUtterance, size: tuple[int, int], fps: float, codec: str,
                     render_seed: int) -> dict:
    from ..textgrid_io import write_alignment
    plan = u.plan
    names = [f"{u.id}.TextGrid", f"{u.id}.markers.csv", f"{u.id}.features.csv",
             f"{u.id}.events.json"]
    alignment = Alignment(phones=plan.phones, words=plan.words, xmin=0.0, xmax=plan.duration)
    write_alignment(alignment, out / names[0])
    atomic_write_text(out / names[1], markers_csv_text(u.times, u.xy))
    atomic_write_text(out / names[2], features_csv_text(u.times, u.xy))
    atomic_write_text(out / names[3], json.dumps(u.events, indent=1) + "\n")
    if plan.audio is not None:
        names.insert(0, f"{u.id}.wav")
        _write_wav(out / names[0], plan.audio)
    vname = f"{u.id}{EXTENSIONS[codec]}"
    info = render_video(u.xy, size, fps, out / vname, codec, render_seed, u.events)
    names.append(vname)
    gap = u.xy[:, MARKERS.index("bottom"), 1] - u.xy[:, MARKERS.index("top"), 1]
    return {
        "id": u.id, "text": plan.text, "duration_s": round(plan.duration, 3),
        "n_frames": int(len(u.times)), "phones": " ".join(p.label for p in plan.phones),
        "timing": plan.timing, "audio": f"{u.id}.wav" if plan.audio is not None else None,
        "lip_gap_px": {"min": round(float(gap.min()), 2), "max": round(float(gap.max()), 2)},
        "events": {"occlusions": u.events["occlusions"], "flicker": u.events["flicker"]},
        "video": info, "files": names, "warnings": plan.warnings,
    }
