"""CLI `abtest make | run | analyse`: real stimuli, the report, and exit 2 naming the row/file."""
from __future__ import annotations

import json

import pytest

from app.cli import run
from tests.abtest_helpers import build_project
from tests.core.test_abtest_analysis import RESPONSES, TRIALS


@pytest.fixture(scope="module")
def proj(demo_corpus, tmp_path_factory):
    return build_project(demo_corpus, tmp_path_factory.mktemp("abcli"))


@pytest.fixture(scope="module")
def made(proj, tmp_path_factory):
    """A test made by the CLI with the real renderer (small videos)."""
    path, (md, km) = proj
    out = tmp_path_factory.mktemp("abtests") / "test"
    assert run(["abtest", "make", "--project", str(path), "--models", str(md), str(km),
                "--original", "--sentences", "2", "--size", "160x120", "-o", str(out),
                "--quiet"]) == 0
    return out


def test_make_renders_videos_with_audio(made):
    from core.render import probe
    from core.abtest import AbTest
    test = AbTest.open(made)
    assert test.conditions == ["md", "km", "original"] and len(test.design.trials) == 12
    durations = {}
    for s in test.manifest["stimuli"]:
        info = probe(made / s["file"])
        assert info["streams"] == ["video", "audio"] and info["video_codec"] == "h264"
        assert (info["width"], info["height"]) == (160, 120)
        durations.setdefault(s["sentence"], set()).add(info["frames"])
    # the stimuli of one sentence last exactly as long: duration is no cue
    assert all(len(v) == 1 for v in durations.values())


def known_test(folder, responses=RESPONSES, raters=("r1", "r2", "r3")):
    """The hand-computed case of test_abtest_analysis as a test folder."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "trials.csv").write_text(TRIALS)
    (folder / "responses.csv").write_text(responses)
    (folder / "raters.csv").write_text("rater,slot\n" + "".join(f"{r},{i}\n"
                                                              for i, r in enumerate(raters)))
    man = {"schema": "visemelab.abtest", "version": 1, "seed": 0,
           "conditions": [{"name": c} for c in ("original", "md", "km")], "stimuli": []}
    (folder / "abtest.json").write_text(json.dumps(man))
    return folder


def test_analyse_prints_table_and_writes_json_and_png(tmp_path, capsys):
    folder = known_test(tmp_path / "t")
    assert run(["abtest", "analyse", str(folder), "-o", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert "original vs km" in out and "80.0 [ 37.6,  96.4]" in out
    data = json.loads((tmp_path / "out" / "analysis.json").read_text())
    ok = next(p for p in data["pairs"] if (p["a"], p["b"]) == ("original", "km"))
    assert (ok["wins_a"], ok["wins_b"], ok["none"]) == (4, 1, 1)
    assert ok["sign_test_p"] == pytest.approx(0.375)
    assert data["bradley_terry"]["strength"] == pytest.approx([4 / 7, 2 / 7, 1 / 7], abs=1e-8)
    assert (tmp_path / "out" / "analysis.png").read_bytes()[:4] == b"\x89PNG"
    assert run(["abtest", "analyse", str(folder), "--figure", "svg"]) == 0
    assert (folder / "analysis.svg").is_file() and (folder / "analysis.json").is_file()


@pytest.mark.parametrize("body,match", [
    (RESPONSES + "r1,t7,left\n", "responses.csv: row 21: unknown trial id 't7'"),
    (RESPONSES + "mallory,t1,left\n", "row 21: unknown rater 'mallory'"),
    (RESPONSES.replace("r2,t3,right", "r2,t3,both"), "row 12: choice 'both'"),
    ("rater,trial\nr1,t1\n", "row 1: missing column(s) choice"),
    ("\x89PNG\r\n\x1a\n\x00\x00", "binary"),
])
def test_analyse_damaged_responses_exit_2_naming_the_row(tmp_path, capsys, body, match):
    folder = known_test(tmp_path / "t", responses=body)
    assert run(["abtest", "analyse", str(folder)]) == 2
    err = capsys.readouterr().err
    assert match in err and "Traceback" not in err
    assert not (folder / "analysis.json").exists()


def test_not_a_test_folder(tmp_path, capsys):
    assert run(["abtest", "analyse", str(tmp_path)]) == 2
    assert "not an A/B test folder" in capsys.readouterr().err
    assert run(["abtest", "run", str(tmp_path / "missing"), "--rater", "x"]) == 2
    assert "not found" in capsys.readouterr().err
    (tmp_path / "abtest.json").write_text("{nope")
    assert run(["abtest", "analyse", str(tmp_path)]) == 2
    assert "not valid JSON" in capsys.readouterr().err


def test_make_bad_input(proj, made, tmp_path, capsys):
    path, (md, km) = proj
    base = ["abtest", "make", "--project", str(path), "--sentences", "1", "--quiet"]
    cases = [
        (["--models", str(md)], "at least two conditions"),
        (["--models", str(md), str(md)], "given twice"),
        (["--models", str(md), str(tmp_path / "x.json")], "x.json: --models: model file not found"),
        (["--models", str(md), str(km), "--sentences", "9"], "only 3 held-out sentence(s)"),
    ]
    for extra, match in cases:
        assert run(base + extra + ["-o", str(tmp_path / "t")]) == 2
        assert match in capsys.readouterr().err
    assert not (tmp_path / "t").exists()
    # a test with answers is never replaced, not even with --force
    (made / "responses.csv").write_text("rater,trial,choice\nann,t01,left\n")
    before = sorted(p.name for p in (made / "stimuli").iterdir())
    assert run(base + ["--models", str(md), str(km), "-o", str(made), "--force"]) == 2
    assert "already has answers" in capsys.readouterr().err
    assert sorted(p.name for p in (made / "stimuli").iterdir()) == before
    (made / "responses.csv").unlink()
    assert run(base + ["--models", str(md), str(km), "-o", str(made)]) == 2
    assert "--force" in capsys.readouterr().err


def test_run_on_a_finished_test_says_so(tmp_path, capsys):
    from core.abtest import RaterSession, read_trials
    folder = known_test(tmp_path / "t", responses="rater,trial,choice\n", raters=())
    s = RaterSession(folder, read_trials(folder / "trials.csv"), "zoe")
    for t in s.order:
        s.answer(t.id, "none")
    assert run(["abtest", "run", str(folder), "--rater", "zoe"]) == 0
    assert "finished" in capsys.readouterr().out
    assert run(["abtest", "run", str(folder), "--rater", "a,b"]) == 2


def test_analyse_without_raters_file_takes_any_rater_but_not_no_answers(tmp_path, capsys):
    folder = known_test(tmp_path / "t")
    (folder / "raters.csv").unlink()
    assert run(["abtest", "analyse", str(folder)]) == 0
    capsys.readouterr()
    (folder / "responses.csv").write_text(RESPONSES + 'r"4,t1,left\n')
    assert run(["abtest", "analyse", str(folder)]) == 2
    assert "row 21" in capsys.readouterr().err
    (folder / "responses.csv").write_text("rater,trial,choice\n")
    assert run(["abtest", "analyse", str(folder)]) == 2
    assert "no answers yet" in capsys.readouterr().err


def test_analyse_a_hand_made_folder_of_trials_and_responses(tmp_path, capsys):
    folder = tmp_path / "hand"
    folder.mkdir()
    (folder / "trials.csv").write_text(TRIALS)
    (folder / "responses.csv").write_text(RESPONSES)
    assert run(["abtest", "analyse", str(folder)]) == 0
    out = capsys.readouterr().out
    assert "original vs km" in out and "1. original" in out
    assert run(["abtest", "run", str(folder), "--rater", "x"]) == 2     # no stimuli to show
    assert "no abtest.json" in capsys.readouterr().err


def test_every_abtest_step_and_option_is_described():
    import argparse

    from app.cli import build_parser
    top = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    steps = next(a for a in top.choices["abtest"]._actions
                 if isinstance(a, argparse._SubParsersAction))
    assert set(steps.choices) == {"make", "run", "analyse"}
    for name, p in steps.choices.items():
        assert (p.description or "").strip(), name
        for a in p._actions:
            if not isinstance(a, argparse._HelpAction):
                assert (a.help or "").strip(), f"{name} {a.dest}"
