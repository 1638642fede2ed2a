"""`abtest make`: choose held-out sentences, render every condition's face, write the design.

Fairness: all stimuli of a sentence share one time grid (0 to the end of its audio, at the
video rate) and one rest geometry (from the measured track of that utterance when there is one),
so they differ only in how the mouth moves; names are hashes. The test folder is built in a
temporary folder beside the target and moved into place only when complete.
"""
from __future__ import annotations

import contextlib
import datetime as _dt
import inspect
import json
import os
import random
import re
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..errors import BadInput
from ..jobs import Job
from ..model import CHANNELS, FeatureTrack, Utterance
from .design import ORIGINAL, check_condition_name, make_design, trials_csv_text
from .testdir import (MANIFEST, RATERS, RESPONSES, SCHEMA, STIMULI, TRIALS, VERSION,
                      is_test_folder, read_manifest, sha256_file, stimulus_name)

Renderer = Callable[..., Path]
"""core.render.render_channels_video(track, out_path, *, fps, audio, size, title, job) -> Path."""


def load_predictor(path: str | Path):
    """The one place a condition's model file is loaded (any model family the project has)."""
    try:
        from ..models import load_model         # every model family, once core.models exists
    except ImportError:
        from ..trees import Model
        return Model.load(path)
    return load_model(path)


@dataclass
class Condition:
    """One condition of the test: a model file, or the measured channels (`original`)."""

    name: str
    predictor: object | None = None        # None for the original
    file: Path | None = None
    sha256: str | None = None
    training: frozenset[str] = frozenset()

    def manifest(self) -> dict:
        p = self.predictor
        return {"name": self.name, "kind": "original" if p is None else "model",
                "file": None if self.file is None else str(self.file),
                "sha256": self.sha256,
                "algorithm": getattr(p, "algorithm", None) if p is not None else "measured",
                "n_training_utterances": len(self.training)}


@dataclass
class MakeReport:
    """What `make_test` did."""

    folder: Path
    conditions: list[str]
    sentences: list[str]
    n_trials: int
    excluded: dict[str, int] = field(default_factory=dict)   # reason -> utterances


def condition_names(model_paths: Sequence[str | Path]) -> list[str]:
    """A condition name per model file: its stem (spaces and odd characters as '-'), prefixed
    with its folder's name where two files share a stem (runs/md/model.json → md-model)."""
    def clean(text: str) -> str:
        return re.sub(r"[^A-Za-z0-9._+\-]+", "-", text).strip("-._+")[:64] or "model"
    paths = [Path(p) for p in model_paths]
    stems = [clean(p.stem[:-6] if p.stem.endswith(".model") else p.stem) for p in paths]
    out = []
    for p, stem in zip(paths, stems):
        if stems.count(stem) > 1:
            parent = clean(p.resolve().parent.name)
            stem = f"{parent}-{stem}"[:64]
        out.append(stem)
    return out


def load_conditions(model_paths: Sequence[str | Path], original: bool) -> list[Condition]:
    """The test's conditions; BadInput for fewer than two, unknown or repeated model files."""
    n = len(model_paths) + (1 if original else 0)
    if n < 2:
        raise BadInput(f"an A/B test compares at least two conditions; got {len(model_paths)} "
                       f"model(s){' and --original' if original else ''}",
                       hint="give two or more models (--models A.json B.json), or one model "
                            "and --original")
    names = condition_names(model_paths)
    out: list[Condition] = []
    by_path: dict[Path, str] = {}
    by_hash: dict[str, str] = {}
    for raw in model_paths:
        p = Path(raw)
        if not p.exists():
            raise BadInput("model file not found", file=str(p), where="--models")
        rp = p.resolve()
        if rp in by_path:
            raise BadInput("this model file is given twice", file=str(p), where="--models")
        name = names[len(out)]
        try:
            check_condition_name(name)
        except BadInput as exc:
            raise BadInput(exc.message, file=str(p), where="--models",
                           hint="the condition is named after the file: rename it") from None
        if name == ORIGINAL:
            raise BadInput(f"a model may not be named {ORIGINAL!r}: that is the measured "
                           f"condition", file=str(p), hint="rename the file")
        if name in {c.name for c in out}:
            raise BadInput(f"two model files are named {name!r}", file=str(p), where="--models",
                           hint="conditions are named after their files: rename one")
        predictor = load_predictor(p)
        digest = sha256_file(p)
        if digest in by_hash:
            raise BadInput(f"this model is the same file as {by_hash[digest]!r} (identical "
                           f"bytes)", file=str(p), where="--models")
        missing = [c for c in CHANNELS if c not in tuple(predictor.channels)]
        if missing:
            raise BadInput(f"the model does not predict {', '.join(missing)}", file=str(p),
                           hint=f"the face is driven by the seven channels {', '.join(CHANNELS)}")
        training = (getattr(predictor, "training", None) or {}).get("utterances")
        if not training:
            raise BadInput("the model does not record the utterances it was trained on, so "
                           "held-out sentences cannot be chosen", file=str(p),
                           hint="use a model written by `visemelab train`")
        by_path[rp] = name
        by_hash[digest] = name
        out.append(Condition(name, predictor, rp, digest, frozenset(map(str, training))))
    if original:
        out.append(Condition(ORIGINAL))
    return out


# ---- held-out sentences ----------------------------------------------------------------------

def _sentence_key(u: Utterance) -> str:
    """What makes two utterances the same sentence: the normalised transcript (or words)."""
    text = u.recording.transcript or ""
    if not text.strip() and u.alignment is not None:
        text = " ".join(w.label for w in u.alignment.words if w.label.strip())
    return re.sub(r"\s+", " ", re.sub(r"[^\w\s']", " ", text.lower())).strip()


def _repeat_roots(folders: set[Path]) -> dict[str, str]:
    """{utterance id: id of the utterance it repeats} from corpus.json `repeat_of` fields."""
    roots: dict[str, str] = {}
    for folder in folders:
        meta = folder / "corpus.json"
        if not meta.is_file():
            continue
        try:
            data = json.loads(meta.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        for u in data.get("utterances", []) if isinstance(data, dict) else []:
            if isinstance(u, dict) and isinstance(u.get("id"), str) and u.get("repeat_of"):
                roots[u["id"]] = str(u["repeat_of"])
    return roots


def held_out(utterances: list[Utterance], audio: dict[str, Path], trained: set[str],
             need_features: bool) -> tuple[list[Utterance], dict[str, int]]:
    """The utterances usable as test sentences, one per sentence, and why the others are not."""
    folders = {p.parent for p in audio.values()}
    roots = _repeat_roots(folders)

    def groups(u: Utterance) -> set[str]:
        g = {"id:" + roots.get(u.recording.id, u.recording.id)}
        key = _sentence_key(u)
        if key:
            g.add("text:" + key)
        return g
    by_id = {u.recording.id: u for u in utterances}
    trained_groups: set[str] = set()
    for uid in trained:
        trained_groups |= groups(by_id[uid]) if uid in by_id else {"id:" + roots.get(uid, uid)}
    excluded: dict[str, int] = {}

    def skip(reason: str) -> None:
        excluded[reason] = excluded.get(reason, 0) + 1
    chosen: list[Utterance] = []
    taken: set[str] = set()
    for u in sorted(utterances, key=lambda u: u.recording.id):
        uid = u.recording.id
        g = groups(u)
        if uid in trained:
            skip("in a model's training set")
        elif g & trained_groups:
            skip("repeats a training sentence")
        elif u.alignment is None or not u.alignment.phones:
            skip("no phone alignment")
        elif uid not in audio:
            skip("no audio file")
        elif need_features and not _has_channels(u.features):
            skip("no measured channels (needed by --original)")
        elif g & taken:
            skip("repeats another test sentence")
        else:
            chosen.append(u)
            taken |= g
    return chosen, excluded


def _has_channels(track: FeatureTrack | None) -> bool:
    if track is None or not len(track.times):
        return False
    return all(c in track.channels and np.isfinite(track.channel(c)).any() for c in CHANNELS)


# ---- tracks ----------------------------------------------------------------------------------

def _audio_duration(path: Path, fallback: float) -> float:
    try:
        import soundfile
        return float(soundfile.info(str(path)).duration)
    except Exception:                       # not a file soundfile reads: the renderer decides
        return fallback


def sentence_grid(u: Utterance, audio: Path, fps: float) -> np.ndarray:
    """Frame times k / fps from 0 to the end of the audio (or of the phones, if later)."""
    end = max(_audio_duration(audio, u.recording.duration), u.alignment.phones[-1].end)
    n = max(1, int(np.floor(end * fps + 1e-6)) + 1)
    return np.arange(n) / float(fps)


def measured_on(track: FeatureTrack, times: np.ndarray) -> FeatureTrack:
    """The measured seven channels on `times` (gaps interpolated, held flat beyond the ends)."""
    t = np.asarray(track.times, dtype=np.float64)
    cols = []
    for c in CHANNELS:
        x = np.asarray(track.channel(c), dtype=np.float64)
        ok = np.isfinite(x)
        cols.append(np.interp(times, t[ok], x[ok]))
    return FeatureTrack(CHANNELS, times.copy(), np.stack(cols, axis=1))


def condition_track(cond: Condition, u: Utterance, times: np.ndarray, fps: float,
                    beta: float) -> FeatureTrack:
    """The seven channels a condition drives the face with, for one utterance, on `times`."""
    if cond.predictor is None:
        return measured_on(u.features, times)
    from ..evaluation import synthesise_any
    synth = synthesise_any(cond.predictor, u.alignment.phones, rate=fps, beta=beta, times=times)
    idx = [synth.channels.index(c) for c in CHANNELS]
    return FeatureTrack(CHANNELS, times.copy(), np.asarray(synth.values)[:, idx])


def _rest(u: Utterance, fallback: FeatureTrack):
    """One rest geometry for every stimulus of a sentence (None if the renderer has none)."""
    try:
        from ..render import RestGeometry
    except ImportError:
        return None
    if u.markers is not None:
        with contextlib.suppress(BadInput):
            return RestGeometry.from_markers(u.markers, u.features)
    if _has_channels(u.features):
        with contextlib.suppress(BadInput):
            return RestGeometry.from_channels(u.features)
    return RestGeometry.from_channels(fallback)


def _default_renderer() -> Renderer:
    from ..render import render_channels_video
    return render_channels_video


# ---- the test folder -------------------------------------------------------------------------

def check_target(folder: Path, force: bool) -> None:
    """BadInput unless `folder` may be written: new or empty, or --force on a test without
    answers. A test with answers is never replaced."""
    if folder.exists() and not folder.is_dir():
        raise BadInput("the test folder is a file", file=str(folder))
    if not folder.exists() or not any(folder.iterdir()):
        return
    if is_test_folder(folder) and _has_answers(folder / RESPONSES):
        raise BadInput("this test already has answers in responses.csv; it is never "
                       "overwritten", file=str(folder),
                       hint="make the new test in another folder")
    if not force:
        raise BadInput("the test folder exists and is not empty", file=str(folder),
                       hint="give another folder, or --force to replace the test in it")


def _has_answers(path: Path) -> bool:
    if not path.exists():
        return False
    try:
        lines = [ln for ln in path.read_bytes().splitlines() if ln.strip()]
    except OSError:
        return True
    return len(lines) > 1


def _install(tmp: Path, folder: Path) -> None:
    """Move the finished test from `tmp` into `folder`, removing an old test's own files."""
    if not folder.exists():
        tmp.rename(folder)
        return
    if is_test_folder(folder):
        old = []
        with contextlib.suppress(BadInput):
            old = [s["file"] for s in read_manifest(folder / MANIFEST).get("stimuli", [])]
        for rel in old:
            p = (folder / rel).resolve()
            if p.parent == (folder / STIMULI).resolve():
                p.unlink(missing_ok=True)
        for name in (MANIFEST, TRIALS, RATERS, RESPONSES):
            (folder / name).unlink(missing_ok=True)
    (folder / STIMULI).mkdir(exist_ok=True)
    for p in sorted((tmp / STIMULI).iterdir()):
        p.replace(folder / STIMULI / p.name)
    for name in (TRIALS, MANIFEST):                 # the manifest last: then it is a test
        (tmp / name).replace(folder / name)
    shutil.rmtree(tmp, ignore_errors=True)


def make_test(project, model_paths: Sequence[str | Path], out_dir: str | Path, *,
              original: bool = False, n_sentences: int = 12, seed: int = 0, force: bool = False,
              fps: float = 25.0, size: tuple[int, int] = (640, 480), beta: float = 0.5,
              renderer: Renderer | None = None, job: Job | None = None) -> MakeReport:
    """Render the stimuli of `n_sentences` held-out sentences and write the test folder."""
    folder = Path(out_dir)
    check_target(folder, force)
    if n_sentences < 1:
        raise BadInput(f"--sentences must be at least 1, got {n_sentences}")
    conds = load_conditions(model_paths, original)
    trained: set[str] = set().union(*(c.training for c in conds))
    utts = list(project.utterances())
    audio = {}
    for u in utts:
        p = project.media_path(u.recording.id, "audio") if u.recording.audio else None
        if p is not None and p.is_file():
            audio[u.recording.id] = p
    usable, excluded = held_out(utts, audio, trained, need_features=original)
    if len(usable) < n_sentences:
        why = ", ".join(f"{n} {r}" for r, n in excluded.items()) or "none left out"
        raise BadInput(f"only {len(usable)} held-out sentence(s) can be used, "
                       f"{n_sentences} asked for", file=str(project.path),
                       hint=f"of {len(utts)} utterances: {why}")
    chosen = sorted(random.Random(seed).sample(usable, n_sentences), key=lambda u: u.recording.id)
    names = [c.name for c in conds]
    design = make_design(names, [u.recording.id for u in chosen], seed=seed)
    render = renderer or _default_renderer()
    accepts_rest = "rest" in inspect.signature(render).parameters
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", suffix=".part", dir=folder.parent))
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)               # mkdtemp makes 0700; a test folder is shared
    try:
        (tmp / STIMULI).mkdir()
        stimuli, total, k = [], len(chosen) * len(conds), 0
        inner = Job(cancel_event=job.cancel_event) if job is not None else None
        for u in chosen:
            times = sentence_grid(u, audio[u.recording.id], fps)
            tracks = [condition_track(c, u, times, fps, beta) for c in conds]
            rest = _rest(u, tracks[0]) if accepts_rest else None
            for c, track in zip(conds, tracks):
                if job is not None:
                    job.step(k, total, f"sentence {u.recording.id}: stimulus {k + 1}/{total}")
                name = stimulus_name(seed, c.name, u.recording.id)
                kw = {"rest": rest} if accepts_rest else {}
                render(track, tmp / STIMULI / name, fps=fps, audio=audio[u.recording.id],
                       size=size, title=None, job=inner, **kw)
                stimuli.append({"condition": c.name, "sentence": u.recording.id,
                                "file": f"{STIMULI}/{name}",
                                "sha256": sha256_file(tmp / STIMULI / name)})
                k += 1
        (tmp / TRIALS).write_text(trials_csv_text(design), encoding="utf-8")
        manifest = {
            "schema": SCHEMA, "version": VERSION, "seed": int(seed),
            "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "project": str(Path(project.path).resolve()),
            "conditions": [c.manifest() for c in conds],
            "sentences": [{"id": u.recording.id, "text": u.recording.transcript,
                           "audio": str(audio[u.recording.id]),
                           "duration": float(sentence_grid(u, audio[u.recording.id], fps)[-1])}
                          for u in chosen],
            "stimuli": stimuli, "render": {"fps": float(fps), "size": [int(size[0]), int(size[1])],
                                           "blend_ramp": float(beta)},
            "design": {"n_trials": len(design.trials), "half_length": design.half_length,
                       "rater_slots": design.n_slots},
            "excluded": excluded}
        (tmp / MANIFEST).write_text(json.dumps(manifest, indent=1, sort_keys=True,
                                               ensure_ascii=False) + "\n", encoding="utf-8")
        if job is not None:
            job.step(total, total, "stimuli rendered")
        check_target(folder, force)                 # nobody answered meanwhile
        _install(tmp, folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return MakeReport(folder, names, [u.recording.id for u in chosen], len(design.trials),
                      excluded)
