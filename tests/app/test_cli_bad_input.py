"""A demanding user's bad input, command by command: exit 2 with one `error: ...` line naming the
file and what is wrong, no traceback, nothing half-written, nothing of the user's changed.

Each row of CASES is: id, a setup that makes the bad input in `tmp` (returns nothing), the
command line (placeholders filled from the Env), the exit code, substrings of stderr, files that
must not exist afterwards and files that must be unchanged.
"""
from __future__ import annotations

import hashlib
import shutil
import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from app.cli import run

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """A 3-utterance demo corpus (320×240, no audio), a model trained on it, a project of it."""
    from core.demo import generate_corpus
    from core.project_ops import import_corpus
    from core.store import Project
    root = tmp_path_factory.mktemp("bad-input-base")
    corpus = root / "corpus"
    generate_corpus(corpus, n_utterances=3, seed=1, size=(320, 240), with_audio=False)
    model = root / "model.json"
    assert run(["train", str(corpus), "--algorithm", "md-cart", "-o", str(model), "--quiet"]) == 0
    project = root / "p.vlab"
    with Project.create(project) as p:
        import_corpus(p, corpus)
    return root


@dataclass
class Env:
    tmp: Path
    corpus: Path            # a private copy: a setup may break it
    model: Path
    project: Path           # a private copy
    tg: Path                # a good phone TextGrid
    video: Path             # a good video

    def fill(self, arg: str) -> str:
        return arg.format(tmp=self.tmp, corpus=self.corpus, model=self.model,
                          project=self.project, tg=self.tg, video=self.video)


@pytest.fixture
def env(base, tmp_path):
    corpus = tmp_path / "corpus"
    shutil.copytree(base / "corpus", corpus)
    shutil.copy(base / "p.vlab", tmp_path / "p.vlab")
    (tmp_path / "notes.txt").write_text("the user's own notes\n")
    return Env(tmp_path, corpus, base / "model.json", tmp_path / "p.vlab",
               corpus / "demo_0000.TextGrid", corpus / "demo_0000.avi")


# ---- setups: each breaks one thing in env -------------------------------------------------------

def _edit_tg(e: Env, old: str, new: str, name: str) -> None:
    text = e.tg.read_text()
    assert old in text
    (e.tmp / name).write_text(text.replace(old, new, 1))


def overlap(e):      # interval 3 starts before interval 2 ends
    text = e.tg.read_text()
    start3 = text.split("intervals [3]:")[1].split("xmin = ")[1].split()[0]
    end2 = text.split("intervals [2]:")[1].split("xmax = ")[1].split()[0]
    _edit_tg(e, f"xmin = {start3} ", f"xmin = {float(end2) - 0.02:.3f} ", "overlap.TextGrid")


def zero_length(e):  # interval 2 ends where it starts
    text = e.tg.read_text()
    block = text.split("intervals [2]:")[1]
    start, end = block.split("xmin = ")[1].split()[0], block.split("xmax = ")[1].split()[0]
    (e.tmp / "zero.TextGrid").write_text(text.replace(
        f"intervals [2]:\n            xmin = {start} \n            xmax = {end} ",
        f"intervals [2]:\n            xmin = {start} \n            xmax = {start} ", 1))
    assert (e.tmp / "zero.TextGrid").read_text() != text


def ipa_labels(e):
    _edit_tg(e, 'text = "D"', 'text = "ð"', "ipa.TextGrid")


def phone_tier_renamed(e):
    _edit_tg(e, 'name = "phones"', 'name = "phone"', "tier.TextGrid")


def truncated_project(e):
    (e.tmp / "cut.vlab").write_bytes(e.project.read_bytes()[:3000])


def text_project(e):
    (e.tmp / "notes.vlab").write_text("my notes, not a project\n")


def folder_out(e):
    (e.tmp / "out").mkdir()


def empty_wav(e):
    (e.tmp / "empty.wav").write_bytes(b"")


def corpus_video_empty(e):
    (e.corpus / "demo_0001.avi").write_bytes(b"")


def corpus_video_junk(e):
    (e.corpus / "demo_0001.avi").write_bytes(bytes(range(256)) * 40)


def corpus_audio_empty(e):
    (e.corpus / "demo_0001.wav").write_bytes(b"")


def corpus_audio_short(e):
    import soundfile as sf
    sf.write(str(e.corpus / "demo_0001.wav"), np.full(1600, 0.1), 16000)     # 0.1 s


def corpus_frames_backwards(e):
    p = e.corpus / "demo_0001.markers.csv"
    lines = p.read_text().splitlines(keepends=True)
    lines[5] = "40" + lines[5][lines[5].index(","):]
    p.write_text("".join(lines))
    (e.corpus / "demo_0001.features.csv").unlink()


def corpus_semicolons(e):
    p = e.corpus / "demo_0001.features.csv"
    p.write_text(p.read_text().replace(",", ";"))


def corpus_nan_column(e):
    p = e.corpus / "demo_0001.features.csv"
    lines = p.read_text().splitlines()
    out = [lines[0]] + [",".join(c if j != 1 else "nan" for j, c in enumerate(l.split(",")))
                        for l in lines[1:]]
    p.write_text("\n".join(out) + "\n")


def old_demo_run(e):
    from core.store import Project
    (e.tmp / "run").mkdir()
    Project.create(e.tmp / "run" / "demo.vlab").close()    # the user's, from another run


def tg_as_model(e):
    shutil.copy(e.tg, e.tmp / "tg.json")


def empty_model(e):
    (e.tmp / "empty.json").write_text("")


# ---- the table ----------------------------------------------------------------------------------

MODEL_TG = ["{model}", "{tg}"]
CASES = [
    # output paths: a folder where a file is expected, a file where a folder is expected
    ("synth-o-folder", folder_out, ["synth", *MODEL_TG, "-o", "{tmp}/out"], 2,
     ["out: the output is a folder, not a file"], [], []),
    ("synth-o-under-file", None, ["synth", *MODEL_TG, "-o", "{tmp}/notes.txt/x.csv"], 2,
     ["notes.txt: the folder of the output file is a file"], [], ["notes.txt"]),
    ("train-o-folder", folder_out,
     ["train", "{corpus}", "--algorithm", "md-cart", "-o", "{tmp}/out", "--quiet"], 2,
     ["out: the output is a folder"], [], []),
    ("train-o-under-file", None,
     ["train", "{corpus}", "--algorithm", "md-cart", "-o", "{tmp}/notes.txt/m.json", "--quiet"],
     2, ["is a file, not a folder"], [], ["notes.txt"]),
    ("plot-fit-o-folder", folder_out,
     ["plot-fit", "{model}", "--corpus", "{corpus}", "--utterance", "demo_0000", "--channel",
      "width", "-o", "{tmp}/out"], 2, ["the output is a folder"], [], []),
    ("track-o-under-file", None, ["track", "{video}", "-o", "{tmp}/notes.txt/m.csv", "--quiet"],
     2, ["is a file, not a folder"], [], ["notes.txt"]),
    ("align-o-under-file", empty_wav,
     ["align", "{tmp}/empty.wav", "--text", "the", "-o", "{tmp}/notes.txt/a.TextGrid"], 2,
     ["is a file, not a folder"], [], ["notes.txt"]),
    ("export-map-o-folder", folder_out,
     ["export-map", "--fit-from", "{corpus}", "-o", "{tmp}/out", "--quiet"], 2,
     ["the output is a folder"], [], []),
    ("experiment-out-is-a-file", None,
     ["experiment", "final", "{corpus}", "--out", "{tmp}/notes.txt", "--quiet"], 2,
     ["notes.txt: the output folder is a file"], [], ["notes.txt"]),
    ("demo-out-under-file", None, ["demo", "--out", "{tmp}/notes.txt/c", "--n", "1", "--quiet"],
     2, ["cannot make the output folder: ", "notes.txt is a file"], [], ["notes.txt"]),
    ("demo-run-out-under-file", None,
     ["demo-run", "--out", "{tmp}/notes.txt/r", "--headless", "--quiet"], 2,
     ["notes.txt is a file"], [], ["notes.txt"]),
    ("gui-screenshot-under-file", None,
     ["gui", "{project}", "--screenshot", "{tmp}/notes.txt/s.png"], 2, ["is a file"], [],
     ["notes.txt", "p.vlab"]),
    # arguments out of range
    ("synth-rate-huge", None, ["synth", *MODEL_TG, "-o", "{tmp}/o.csv", "--rate", "1e9"], 2,
     ["--rate must be positive and at most 100000 Hz"], ["o.csv"], []),
    ("plot-fit-size-zero", None,
     ["plot-fit", "{model}", "--corpus", "{corpus}", "--utterance", "demo_0000", "--channel",
      "width", "-o", "{tmp}/f.png", "--size", "0x0"], 2, ["--size 0x0 is out of range"],
     ["f.png"], []),
    ("gui-size-junk", None, ["gui", "{project}", "--screenshot", "{tmp}/s.png", "--size", "abc"],
     2, ["bad --size 'abc'"], ["s.png"], ["p.vlab"]),
    ("gui-marker-9", None, ["gui", "{project}", "--screenshot", "{tmp}/s.png", "--marker", "9"],
     2, ["markers are numbered 1 to 6"], ["s.png"], ["p.vlab"]),
    ("validate-track-end-negative", None, ["validate", "{tg}", "--track-end", "-1"], 2,
     ["--track-end must be a positive number"], [], []),
    # broken TextGrids where a phone alignment is read: the file is named
    ("synth-overlap", overlap, ["synth", "{model}", "{tmp}/overlap.TextGrid", "-o", "{tmp}/o.csv"],
     2, ["overlap.TextGrid: tier phones at", "before"], ["o.csv"], []),
    ("synth-zero-length", zero_length,
     ["synth", "{model}", "{tmp}/zero.TextGrid", "-o", "{tmp}/o.csv"], 2,
     ["zero.TextGrid: tier phones", "zero length"], ["o.csv"], []),
    ("export-overlap", overlap, ["export", "{model}", "{tmp}/overlap.TextGrid", "-o",
                                 "{tmp}/o.csv", "--quiet"], 2, ["overlap.TextGrid: tier phones"],
     ["o.csv"], []),
    ("track-textgrid-overlap", overlap,
     ["track", "{video}", "-o", "{tmp}/m.csv", "--textgrid", "{tmp}/overlap.TextGrid",
      "--quiet"], 2, ["overlap.TextGrid: tier phones"], ["m.csv"], []),
    ("validate-ipa-labels", ipa_labels, ["validate", "{tmp}/ipa.TextGrid"], 2,
     ["ipa.TextGrid: tier phones", "unknown X-SAMPA phone label 'ð'", "--alphabet ipa"], [], []),
    ("synth-tier-hint", phone_tier_renamed,
     ["synth", "{model}", "{tmp}/tier.TextGrid", "-o", "{tmp}/o.csv"], 2,
     ["tier.TextGrid: tier phones: no tier named 'phones'", "(--tier phone on the command"],
     ["o.csv"], []),
    ("export-audio-missing", None,
     ["export", *MODEL_TG, "-o", "{tmp}/o.py", "--audio", "{tmp}/none.wav", "--quiet"], 2,
     ["none.wav: --audio: audio file not found"], ["o.py"], []),
    # a file of the wrong kind given as a model
    ("synth-textgrid-as-model", tg_as_model, ["synth", "{tmp}/tg.json", "{tg}", "-o",
                                              "{tmp}/o.csv"], 2,
     ["tg.json: this is a Praat TextGrid, not a model file"], ["o.csv"], []),
    ("synth-project-as-model", None, ["synth", "{project}", "{tg}", "-o", "{tmp}/o.csv"], 2,
     ["p.vlab: this is an SQLite file"], ["o.csv"], ["p.vlab"]),
    ("synth-folder-as-model", None, ["synth", "{corpus}", "{tg}", "-o", "{tmp}/o.csv"], 2,
     ["corpus: is a folder, not a model file"], ["o.csv"], []),
    ("synth-empty-model", empty_model, ["synth", "{tmp}/empty.json", "{tg}", "-o", "{tmp}/o.csv"],
     2, ["empty.json: this is an empty file"], ["o.csv"], []),
    ("synth-missing-model", None, ["synth", "{tmp}/none.json", "{tg}", "-o", "{tmp}/o.csv"], 2,
     ["none.json: model file not found"], ["o.csv"], []),
    # audio
    ("align-folder", None, ["align", "{corpus}", "--text", "the", "-o", "{tmp}/a.TextGrid"], 2,
     ["corpus: is a folder, not an audio file"], ["a.TextGrid"], []),
    ("align-empty-wav", empty_wav, ["align", "{tmp}/empty.wav", "--text", "the", "-o",
                                    "{tmp}/a.TextGrid"], 2,
     ["empty.wav: audio file is empty (0 bytes)"], ["a.TextGrid"], []),
    # corpus import: media and CSVs are checked before the project is written
    ("import-empty-video", corpus_video_empty, ["import", "{corpus}", "--project", "{project}",
                                                "--replace", "--quiet"], 2,
     ["demo_0001.avi: video file is empty (0 bytes)"], [], ["p.vlab"]),
    ("import-junk-video", corpus_video_junk, ["import", "{corpus}", "--project", "{tmp}/new.vlab",
                                              "--quiet"], 2,
     ["demo_0001.avi: cannot open as a video"], ["new.vlab"], []),
    ("import-empty-audio", corpus_audio_empty, ["import", "{corpus}", "--project", "{project}",
                                                "--replace", "--quiet"], 2,
     ["demo_0001.wav: audio file is empty"], [], ["p.vlab"]),
    ("import-short-audio", corpus_audio_short, ["import", "{corpus}", "--project", "{project}",
                                                "--replace", "--quiet"], 2,
     ["demo_0001.wav: the audio is 0.10 s but the track is"], [], ["p.vlab"]),
    ("import-frames-backwards", corpus_frames_backwards,
     ["import", "{corpus}", "--project", "{project}", "--replace", "--quiet"], 2,
     ["demo_0001.markers.csv: row 7, column frame: frame numbers do not increase (40 then 5)"],
     [], ["p.vlab"]),
    ("import-semicolon-csv", corpus_semicolons,
     ["import", "{corpus}", "--project", "{tmp}/new.vlab", "--quiet"], 2,
     ["demo_0001.features.csv: header (row 1): missing column(s)", "separated by ';'"],
     ["new.vlab"], []),
    ("import-nan-column-warns", corpus_nan_column,
     ["import", "{corpus}", "--project", "{tmp}/new.vlab", "--quiet"], 0,
     ["warning: ", "demo_0001.features.csv: channel(s) top_y have no values"], [], []),
    # unusable projects: said so, never touched
    ("info-truncated-project", truncated_project, ["info", "--project", "{tmp}/cut.vlab"], 2,
     ["cut.vlab: the project file is corrupt: truncated"], [], ["cut.vlab"]),
    ("import-into-a-text-file", text_project,
     ["import", "{corpus}", "--project", "{tmp}/notes.vlab", "--quiet"], 2,
     ["notes.vlab: the project file is corrupt: it is not an SQLite database"], [],
     ["notes.vlab"]),
    ("train-on-truncated-project", truncated_project,
     ["train", "--project", "{tmp}/cut.vlab", "--algorithm", "md-cart", "-o", "{tmp}/m.json",
      "--quiet"], 2, ["cut.vlab: the project file is corrupt"], ["m.json"], ["cut.vlab"]),
    ("import-recordings-already-there", None,
     ["import", "{corpus}", "--project", "{project}", "--quiet"], 2,
     ["p.vlab: 3 recording(s) already in the project", "--replace"], [], ["p.vlab"]),
    # a project the user made is never replaced without --force
    ("demo-run-other-project", old_demo_run,
     ["demo-run", "--out", "{tmp}/run", "--headless", "--n", "1", "--quiet"], 2,
     ["demo.vlab: the folder holds a project from an earlier run", "--force"],
     ["run/corpus"], ["run/demo.vlab"]),
]


def _digest(p: Path) -> str | None:
    return hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else None


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_bad_input(case, env, capsys, monkeypatch):
    name, setup, argv, code, messages, absent, unchanged = case
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    if setup is not None:
        setup(env)
    before = {u: _digest(env.tmp / u) for u in unchanged}
    capsys.readouterr()
    rc = run([env.fill(a) for a in argv])
    out, err = capsys.readouterr()
    assert rc == code, err
    assert "Traceback" not in err
    if code == 2 and argv[0] != "validate":      # validate reports every problem on stdout
        lines = [ln for ln in err.splitlines() if ln.startswith("error: ")]
        assert len(lines) == 1, err
    for m in messages:
        assert m in out + err, out + err
    for a in absent:
        assert not (env.tmp / a).exists(), a
    assert not list(env.tmp.rglob("*.part")) and not list(env.tmp.rglob(".*.tmp"))
    if code == 2:                                  # no project sidecar or backup left behind
        assert not [p for p in env.tmp.rglob("*.vlab*") if not p.name.endswith(".vlab")]
    assert {u: _digest(env.tmp / u) for u in unchanged} == before


def test_evaluate_warns_about_a_channel_without_measured_samples(env, capsys):
    corpus_nan_column(env)
    ids = env.tmp / "ids.txt"
    ids.write_text("demo_0001\n")
    assert run(["evaluate", str(env.model), str(env.corpus), "--ids", str(ids), "--quiet"]) == 2
    assert "--allow-overlap" in capsys.readouterr().err       # demo_0001 was training data
    assert run(["evaluate", str(env.model), str(env.corpus), "--ids", str(ids), "--quiet",
                "--allow-overlap"]) == 0
    err = capsys.readouterr().err
    assert ("warning: no measured samples, so no scores, for 1 utterance(s): demo_0001 (top_y)"
            in err)


# ---- Ctrl-C: exit 130, nothing half-written, the project unchanged ------------------------------

def _interrupt_at(monkeypatch, message_part: str, after: int = 0):
    """Make the `after`-th job step whose message contains `message_part` raise Ctrl-C."""
    import core.jobs
    real = core.jobs.Job.step
    seen = []

    def step(self, done, total, message=""):
        if message_part in str(message):
            seen.append(message)
            if len(seen) > after:
                raise KeyboardInterrupt
        return real(self, done, total, message)
    monkeypatch.setattr(core.jobs.Job, "step", step)
    return seen


def _rows(path):
    import sqlite3
    con = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    try:
        return [(t, sorted(map(repr, con.execute(f"SELECT * FROM '{t}'"))))
                for (t,) in con.execute("SELECT name FROM sqlite_master WHERE type='table' "
                                        "ORDER BY name")]
    finally:
        con.close()


def test_ctrl_c_while_import_writes_leaves_the_project_unchanged(env, capsys, monkeypatch):
    other = env.tmp / "other"
    other.mkdir()
    for f in env.corpus.glob("demo_0001.*"):
        shutil.copy(f, other / f.name.replace("demo_0001", "more_01"))
    for f in env.corpus.glob("demo_0002.*"):
        shutil.copy(f, other / f.name.replace("demo_0002", "more_02"))
    before = _rows(env.project)
    seen = _interrupt_at(monkeypatch, "writing", after=1)   # after the first recording is written
    assert run(["import", str(other), "--project", str(env.project), "--quiet"]) == 130
    assert len(seen) == 2
    assert "interrupted; nothing half-written was left behind" in capsys.readouterr().err
    assert _rows(env.project) == before
    # and into a new project: no file at all
    assert run(["import", str(other), "--project", str(env.tmp / "new.vlab"), "--quiet"]) == 130
    assert not list(env.tmp.glob("new.vlab*"))


def test_ctrl_c_in_experiment_and_track_leaves_no_output(env, capsys, monkeypatch):
    _interrupt_at(monkeypatch, "", after=3)
    out = env.tmp / "exp"
    assert run(["experiment", "training-size", str(env.corpus), "--out", str(out), "--subsets",
                "2", "--test-fraction", "0.34", "--quiet"]) == 130
    assert not out.exists() or not [p for p in out.rglob("*") if p.is_file()]
    _interrupt_at(monkeypatch, "tracking", after=5)
    assert run(["track", str(env.video), "-o", str(env.tmp / "m.csv"), "--quiet"]) == 130
    assert sorted(p.name for p in env.tmp.iterdir() if p.is_file()) == ["notes.txt", "p.vlab"]


def test_real_sigint_during_track_exits_130(env):
    """The real thing: SIGINT to the process (sent by itself at a job step, so it is mid-run)."""
    code = ("import os, signal, sys; import core.jobs as J; real = J.Job.step; sent = []\n"
            "def step(self, d, t, m=''):\n"
            "    if d >= 10 and 'tracking' in m and not sent:\n"
            "        sent.append(1); os.kill(os.getpid(), signal.SIGINT)\n"
            "    return real(self, d, t, m)\n"
            "J.Job.step = step\n"
            "from app.cli import run; sys.exit(run(sys.argv[1:]))\n")
    out = env.tmp / "m.csv"
    proc = subprocess.run([sys.executable, "-c", code, "track", str(env.video), "-o", str(out)],
                          capture_output=True, text=True, timeout=60, cwd=REPO,
                          preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    assert proc.returncode == 130, proc.stderr
    assert "interrupted; nothing half-written was left behind" in proc.stderr
    assert not out.exists() and not list(env.tmp.glob(".m.csv*"))


# ---- core functions behind the CLI ------------------------------------------------------------

def test_binary_ids_file_is_bad_input(env, capsys):
    ids = env.tmp / "ids.txt"
    ids.write_bytes(b"\xff\xfe\x00\xe8binary" * 50)
    assert run(["train", str(env.corpus), "--algorithm", "md-cart", "--ids", str(ids), "-o",
                str(env.tmp / "m.json"), "--quiet"]) == 2
    assert "ids.txt" in capsys.readouterr().err


def test_write_output_into_a_file_is_bad_input(tmp_path):
    from core.errors import BadInput
    from core.experiments.output import write_output
    from core.experiments.suites import ExperimentOutput
    f = tmp_path / "notes.txt"
    f.write_text("mine")
    with pytest.raises(BadInput):
        write_output(f, ExperimentOutput("final", [], [], {}))
    assert f.read_text() == "mine"
