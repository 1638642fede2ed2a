"""A small project with two trained models and held-out utterances, for the A/B test tests."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

TRAIN = ["demo_0000", "demo_0001", "demo_0002"]
"""Training utterances of both models; demo_0003..0005 are held out."""


def fake_renderer(calls: list | None = None):
    """A stand-in for core.render.render_channels_video: writes the track as JSON, remembers calls."""
    def render(track, out_path, *, fps=25.0, audio=None, size=(640, 480), title=None, job=None):
        out = Path(out_path)
        out.write_text(json.dumps({"times": track.times.tolist(), "values": track.values.tolist(),
                                   "channels": list(track.channels), "fps": fps,
                                   "audio": str(audio), "size": list(size), "title": title}))
        if calls is not None:
            calls.append({"path": out, "track": track, "audio": audio, "title": title})
        return out
    return render


def build_project(demo_corpus: Path, folder: Path, repeat_of: dict[str, str] | None = None
                  ) -> tuple[Path, list[Path]]:
    """A project from the demo corpus (wav written if the TTS was missing) and md/km models
    trained on TRAIN; returns (project path, [md.json, km.json])."""
    from core.project_ops import import_corpus
    from core.store import Project
    from core.trees import TreeParams, train
    from core.visemes import build_database
    corpus = folder / "corpus"
    corpus.mkdir(parents=True)
    for p in demo_corpus.iterdir():
        if p.suffix in (".TextGrid", ".csv", ".wav") or p.name == "corpus.json":
            shutil.copy(p, corpus / p.name)
    meta = json.loads((corpus / "corpus.json").read_text())
    for u in meta["utterances"]:
        wav = corpus / f"{u['id']}.wav"
        if not wav.exists():                               # no espeak-ng: a tone will do
            import soundfile
            t = np.arange(int(16000 * u["duration_s"])) / 16000
            soundfile.write(wav, 0.1 * np.sin(2 * np.pi * 220 * t), 16000)
        if repeat_of and u["id"] in repeat_of:
            u["repeat_of"] = repeat_of[u["id"]]
    (corpus / "corpus.json").write_text(json.dumps(meta))
    path = folder / "p.vlab"
    with Project.create(path) as p:
        import_corpus(p, corpus)
        utts = [u for u in p.utterances() if u.recording.id in TRAIN]
    db, _ = build_database(utts)
    models = []
    for algo, name in (("md-cart", "md"), ("km-cart", "km")):
        m = train(db, algo, TreeParams(min_occupancy=3))
        out = folder / f"{name}.json"
        m.save(out)
        models.append(out)
    return path, models
