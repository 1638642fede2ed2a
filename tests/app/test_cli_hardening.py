"""Issue 12's bad-input kinds, command by command: exit 0 or 2 (never 1, never a signal), no
traceback, the message names the file and the place, and a refused project is byte-identical.

Rows of CASES: id, setup(env) (makes the bad input), argv (placeholders from Env), the exit
code, substrings of the output, and files that must be unchanged afterwards.
"""
from __future__ import annotations

import csv
import hashlib
import json
import shutil
import sqlite3
import subprocess
import sys
import sys as _sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from app.cli import run

REPO = Path(__file__).resolve().parents[2]
_sys.path.insert(0, str(REPO / "tests" / "core"))
from corrupt_rows import CORRUPTIONS, TRIGGER, corrupt, execute, full_project  # noqa: E402


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """A 3-utterance demo corpus, a model trained on it, a project with a row in every table."""
    from core.demo import generate_corpus
    root = tmp_path_factory.mktemp("hardening-base")
    generate_corpus(root / "corpus", n_utterances=3, seed=1, size=(160, 120), with_audio=False)
    assert run(["train", str(root / "corpus"), "--algorithm", "md-cart", "-o",
                str(root / "model.json"), "--quiet"]) == 0
    full_project(root / "p.vlab", root / "corpus")
    return root


@dataclass
class Env:
    tmp: Path
    corpus: Path
    model: Path
    project: Path
    tg: Path

    def fill(self, arg: str) -> str:
        return arg.format(tmp=self.tmp, corpus=self.corpus, model=self.model,
                          project=self.project, tg=self.tg)


@pytest.fixture
def env(base, tmp_path):
    shutil.copytree(base / "corpus", tmp_path / "corpus")
    shutil.copy(base / "p.vlab", tmp_path / "p.vlab")
    return Env(tmp_path, tmp_path / "corpus", base / "model.json", tmp_path / "p.vlab",
               tmp_path / "corpus" / "demo_0000.TextGrid")


# ---- setups -------------------------------------------------------------------------------------

def _tg_edit(field: str, value: str, tier: int = 1, name: str = "bad.TextGrid"):
    """A setup writing a copy of demo_0000.TextGrid with `field` of tier `tier`'s interval 2 set."""
    def setup(e: Env):
        text = e.tg.read_text()
        head, *items = text.split("    item [")
        body = items[tier - 1]
        part = body.split("intervals [2]:")
        lines = part[1].split("\n")
        k = next(i for i, ln in enumerate(lines) if ln.strip().startswith(f"{field} ="))
        lines[k] = lines[k].split("=")[0] + f"= {value} "
        items[tier - 1] = part[0] + "intervals [2]:" + "\n".join(lines)
        (e.tmp / name).write_text("    item [".join([head, *items]))
        shutil.copy(e.tmp / name, e.corpus / "demo_0001.TextGrid")    # and in the corpus
    return setup


def _long_label(n: int):
    def setup(e: Env):
        text = e.tg.read_text().replace('text = "D"', f'text = "{"D" * n}"', 1)
        assert "D" * n in text
        (e.tmp / "bad.TextGrid").write_text(text)
        shutil.copy(e.tmp / "bad.TextGrid", e.corpus / "demo_0001.TextGrid")
    return setup


def _features(edit):
    def setup(e: Env):
        p = e.corpus / "demo_0001.features.csv"
        p.write_bytes(edit(p.read_bytes()))
        (e.corpus / "demo_0001.markers.csv").unlink()
    return setup


def _cell(new: str):
    def edit(raw: bytes) -> bytes:
        lines = raw.decode().splitlines()
        cells = lines[3].split(",")
        cells[2] = new
        lines[3] = ",".join(cells)
        return ("\n".join(lines) + "\n").encode()
    return edit


def _times(t0: str, t1: str):
    def edit(raw: bytes) -> bytes:
        lines = raw.decode().splitlines()[:3]
        rows = [lines[0]] + [t + "," + ln.split(",", 1)[1] for t, ln in zip((t0, t1), lines[1:])]
        return ("\n".join(rows) + "\n").encode()
    return edit


def _corrupt(table, column, value):
    return lambda e: corrupt(e.project, table, column, value)


def _audio_outside(stored: str):
    def setup(e: Env):
        execute(e.project, "DELETE FROM alignments WHERE recording = 'demo_0000'")
        execute(e.project, f"UPDATE recordings SET audio = '{stored}', transcript = 'the' "
                           "WHERE id = 'demo_0000'")
    return setup


def _comma_model(e: Env):
    data = json.loads(e.model.read_text())
    names = {c: f"{c},x\ny" for c in data["channels"][:2]}
    data["channels"] = [names.get(c, c) for c in data["channels"]]
    for t in data["trees"]:
        t["channel"] = names.get(t["channel"], t["channel"])
    (e.tmp / "m.json").write_text(json.dumps(data))


def _nan_wav(e: Env):
    import soundfile as sf
    x = np.sin(np.arange(16000) / 10.0) * 0.3
    x[5000:5010] = np.nan
    sf.write(str(e.tmp / "nan.wav"), x, 16000, subtype="FLOAT")


def _readonly(e: Env):
    import os
    (e.tmp / "ro").mkdir()
    (e.tmp / "ro").chmod(0o555)
    if os.access(e.tmp / "ro", os.W_OK):
        (e.tmp / "ro").chmod(0o755)
        pytest.skip("running as a user who may write anywhere (root)")


TG_BAD = [  # (id, setup, message parts for validate / synth)
    ("nan-xmin", _tg_edit("xmin", "nan"), ["bad.TextGrid", "tier 'phones', interval 2", "NaN"]),
    ("inf-xmax", _tg_edit("xmax", "Infinity"), ["bad.TextGrid", "tier 'phones', interval 2",
                                               "not a plain decimal"]),
    ("absurd-xmax", _tg_edit("xmax", "1e300"), ["bad.TextGrid", "interval 2", "absurd"]),
    ("inf-words", _tg_edit("xmax", "1e309", tier=2), ["bad.TextGrid", "tier 'words', interval 2",
                                                     "infinite"]),
    ("underscore", _tg_edit("xmin", "1_0"), ["bad.TextGrid", "interval 2", "'1_0'"]),
    ("arabic-digits", _tg_edit("xmin", "\u0661\u0662"), ["bad.TextGrid", "interval 2",
                                                        "not a plain decimal"]),
    ("label-100k", _long_label(100_000), ["bad.TextGrid", "100000 characters", "too long"]),
    ("label-2M", _long_label(2_000_000), ["bad.TextGrid", "line", "over 1 MB long"]),
]

CASES = []
for kid, setup, msg in TG_BAD:
    CASES += [
        (f"validate-{kid}", setup, ["validate", "{tmp}/bad.TextGrid"], 2, msg, []),
        (f"synth-{kid}", setup, ["synth", "{model}", "{tmp}/bad.TextGrid", "-o", "{tmp}/o.csv"],
         2, msg, []),
        (f"export-{kid}", setup, ["export", "{model}", "{tmp}/bad.TextGrid", "-o", "{tmp}/o.csv",
                                  "--quiet"], 2, msg[:1], []),
        (f"import-{kid}", setup, ["import", "{corpus}", "--project", "{tmp}/new.vlab",
                                  "--quiet"], 2, ["demo_0001.TextGrid"], []),
    ]
CSV_BAD = [
    ("bom-only", _features(lambda raw: b"\xef\xbb\xbf"), ["demo_0001.features.csv", "empty"]),
    ("rate-zero", _features(_times("0", "900000")), ["demo_0001.features.csv", "column time",
                                                    "frame rate of 1e-06 Hz"]),
    ("time-3e6", _features(_times("0", "3000000")), ["demo_0001.features.csv", "column time",
                                                    "absurd"]),
    ("rate-absurd", _features(_times("0", "0.000000001")), ["features.csv", "frame rate"]),
    ("time-absurd", _features(_times("0", "1e300")), ["features.csv", "row 3, column time"]),
    ("underscore-cell", _features(_cell("1_0")), ["features.csv", "row 4", "'1_0'"]),
    ("arabic-cell", _features(_cell("\u0663")), ["features.csv", "row 4", "non-numeric"]),
]
for kid, setup, msg in CSV_BAD:
    CASES += [
        (f"import-{kid}", setup, ["import", "{corpus}", "--project", "{tmp}/new.vlab",
                                  "--quiet"], 2, msg, []),
        (f"train-{kid}", setup, ["train", "{corpus}", "--algorithm", "md-cart", "-o",
                                 "{tmp}/m.json", "--quiet"], 2, msg, []),
    ]
PROJECT_COMMANDS = [
    ("info", ["info", "--project", "{project}"]),
    ("build-db", ["build-db", "--project", "{project}", "--quiet"]),
    ("train", ["train", "--project", "{project}", "--algorithm", "md-cart", "-o", "{tmp}/m.json",
               "--quiet"]),
    ("evaluate", ["evaluate", "{model}", "--project", "{project}", "--ids", "{tmp}/ids.txt",
                  "--quiet", "--allow-overlap"]),     # the model was trained on demo_0000
    ("gui", ["gui", "{project}", "--workspace", "alignment", "--screenshot", "{tmp}/s.png"]),
]
_seen: set[tuple[str, str]] = set()
for kind, table, column, value in CORRUPTIONS:
    for cid, argv in PROJECT_COMMANDS:
        if cid in ("evaluate", "gui") and (cid, table) in _seen:
            continue                        # one decoder behind all: one kind per table here
        _seen.add((cid, table))
        CASES.append((f"{cid}-{kind}", _corrupt(table, column, value), argv, None,
                      [f"p.vlab: table {table}, row ", f", column {column}: "], ["p.vlab"]))
CASES += [
    ("info-trigger", lambda e: execute(e.project, TRIGGER), ["info", "--project", "{project}"],
     2, ["p.vlab: the project file is corrupt", "trigger 'boom'"], ["p.vlab"]),
    ("import-trigger", lambda e: execute(e.project, TRIGGER),
     ["import", "{corpus}", "--project", "{project}", "--replace", "--quiet"], 2,
     ["trigger 'boom'"], ["p.vlab"]),
    # unwritable places
    ("import-into-proc", None, ["import", "{corpus}", "--project", "/proc/x.vlab", "--quiet"], 2,
     ["/proc/x.vlab: cannot create the project here"], []),
    ("import-readonly-folder", _readonly,
     ["import", "{corpus}", "--project", "{tmp}/ro/x.vlab", "--quiet"], 2, ["ro/x.vlab"], []),
    ("import-no-folder", None, ["import", "{corpus}", "--project", "{tmp}/no/x.vlab", "--quiet"],
     2, ["x.vlab: --project: the folder", "does not exist"], []),
    ("synth-no-folder", None, ["synth", "{model}", "{tg}", "-o", "/nonexistent/x.csv"], 2,
     ["/nonexistent/x.csv: -o: the folder '/nonexistent' of the output does not exist"], []),
    ("train-no-folder", None, ["train", "{corpus}", "--algorithm", "md-cart", "-o",
                               "{tmp}/no/m.json", "--quiet"], 2, ["m.json: -o: the folder"], []),
    ("experiment-no-folder", None, ["experiment", "final", "{corpus}", "--out", "{tmp}/no/sub",
                                    "--quiet"], 2, ["sub: --out: the folder"], []),
    ("demo-no-folder", None, ["demo", "--out", "{tmp}/no/c", "--n", "1", "--quiet"], 2,
     ["c: --out: the folder"], []),
    ("gui-screenshot-no-folder", None, ["gui", "{project}", "--screenshot", "{tmp}/no/s.png"], 2,
     ["s.png: --screenshot: the folder"], ["p.vlab"]),
    # paths out of the project
    ("align-audio-absolute", _audio_outside("/etc/passwd"),
     ["align", "--project", "{project}"], 2, ["'/etc/passwd'", "is an absolute path",
                                              "not follow it"], ["p.vlab"]),
    ("align-audio-dotdot", _audio_outside("../../../../../../../etc/passwd"),
     ["align", "--project", "{project}"], 2, ["leads out of the project folder"], ["p.vlab"]),
    # broken output
    ("synth-comma-channel", _comma_model, ["synth", "{tmp}/m.json", "{tg}", "-o", "{tmp}/o.csv"],
     0, ["wrote"], []),
    ("align-nan-audio", _nan_wav, ["align", "{tmp}/nan.wav", "--text", "the", "-o",
                                   "{tmp}/a.TextGrid"], 2,
     ["nan.wav: audio holds 10 NaN or infinite sample(s), the first at 0.312 s"], []),
    ("train-project-is-folder", None, ["train", "--project", "{corpus}", "--algorithm",
                                       "md-cart", "-o", "{tmp}/m.json", "--quiet"], 2,
     ["corpus: is a folder, not a project file"], []),
    ("evaluate-project-is-folder", None, ["evaluate", "{model}", "--project", "{corpus}", "--ids",
                                          "{tmp}/ids.txt", "--quiet"], 2,
     ["corpus: is a folder, not a project file"], []),
    ("info-project-is-folder", None, ["info", "--project", "{corpus}"], 2,
     ["corpus: is not a file (a project is one .vlab file)"], []),
    ("gui-frame-past-end", None, ["gui", "{project}", "--recording", "demo_0000", "--frame",
                                  "999", "--screenshot", "{tmp}/s.png"], 0,
     ["warning: --frame 999 is outside the recording's frames 0-"], ["p.vlab"]),
]


def _digest(p: Path) -> str | None:
    return hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else None


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_hardening(case, env, capsys, monkeypatch):
    name, setup, argv, code, messages, unchanged = case
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    (env.tmp / "ids.txt").write_text("demo_0000\n")
    if setup is not None:
        setup(env)
    before = {u: _digest(env.tmp / u) for u in unchanged}
    capsys.readouterr()
    t0 = time.perf_counter()
    try:
        rc = run([env.fill(a) for a in argv])
    finally:
        if (env.tmp / "ro").exists():
            (env.tmp / "ro").chmod(0o755)
    seconds = time.perf_counter() - t0
    out, err = capsys.readouterr()
    assert rc in (0, 2), err
    assert "Traceback" not in err
    assert seconds < 60, f"{name} took {seconds:.1f} s (a hang?)"   # timings: benchmarks/fuzz.py
    if code is not None:
        assert rc == code, out + err
    if rc == 2 or code is not None:
        for m in messages:
            assert m in out + err, out + err
    if rc == 2 and argv[0] != "validate":
        assert len([ln for ln in err.splitlines() if ln.startswith("error: ")]) == 1, err
    assert {u: _digest(env.tmp / u) for u in unchanged} == before
    assert not [p for p in env.tmp.rglob("*.vlab*") if not p.name.endswith(".vlab")]
    if name == "synth-comma-channel":
        with open(env.tmp / "o.csv", newline="") as f:
            header = next(csv.reader(f))
        assert header[1] == "top_y,x\ny" and len(header) == 8


def test_a_corrupt_project_is_refused_by_every_command_that_reads_it(env, capsys):
    """Tampered rows must make info, build-db and train refuse (exit 2), not pass unnoticed."""
    corrupt(env.project, "alignment_intervals", "t_end", "1e999")
    for argv in (["info", "--project", str(env.project)],
                 ["build-db", "--project", str(env.project), "--quiet"],
                 ["train", "--project", str(env.project), "--algorithm", "md-cart", "-o",
                  str(env.tmp / "m.json"), "--quiet"]):
        assert run(argv) == 2
        assert "column t_end: a time is infinite" in capsys.readouterr().err


def test_an_infinite_time_in_a_project_is_a_message_not_a_crash_in_the_workstation(env):
    """The segfault class: a real process showing the alignment of a tampered project."""
    corrupt(env.project, "alignment_intervals", "t_end", "1e999")
    before = _digest(env.project)
    env_vars = {"PYTHONPATH": str(REPO), "QT_QPA_PLATFORM": "offscreen", "PATH": "/usr/bin:/bin",
                "HOME": str(env.tmp), "VISEMELAB_SETTINGS": str(env.tmp / "s.ini")}
    proc = subprocess.run([sys.executable, "-m", "app", "gui", str(env.project), "--workspace",
                           "alignment", "--recording", "demo_0000", "--screenshot",
                           str(env.tmp / "s.png")], capture_output=True, text=True, timeout=120,
                          cwd=REPO, env=env_vars)
    assert proc.returncode == 2, proc.stderr
    assert "table alignment_intervals" in proc.stderr and "Traceback" not in proc.stderr
    assert _digest(env.project) == before


def test_a_corrupt_project_opened_in_the_workstation_is_shown_as_a_message(env, make_window,
                                                                            prompts):
    corrupt(env.project, "features", "times", "x'00'")
    before = _digest(env.project)
    w = make_window()
    assert w.open_project(env.project) is False
    assert prompts.errors and "table features" in prompts.errors[0][1]
    assert w.ctx.project is None
    assert _digest(env.project) == before
