"""`visemelab demo` and `visemelab demo-run`: refusal of foreign folders, the headless report."""
from __future__ import annotations

import json

import pytest

from app.cli import run
from app.cli.demo import gui_available, parse_size
from core.errors import BadInput

SMALL = ["--size", "320x240", "--no-audio"]


def test_demo_writes_a_corpus_and_may_rewrite_its_own(tmp_path, capsys):
    out = tmp_path / "corpus"
    assert run(["demo", "--out", str(out), "--n", "2", "--quiet", *SMALL]) == 0
    meta = json.loads((out / "corpus.json").read_text())
    assert [u["id"] for u in meta["utterances"]] == ["demo_0000", "demo_0001"]
    assert meta["frame_size"] == [320, 240] and meta["args"]["with_audio"] is False
    assert (out / "demo_0001.avi").exists() and (out / "demo_0001.TextGrid").exists()
    assert "wrote 2 utterances" in capsys.readouterr().out
    # a previous demo output may be written again, with other settings
    assert run(["demo", "--out", str(out), "--n", "1", "--codec", "mp4v", "--quiet", *SMALL]) == 0
    assert (out / "demo_0000.mp4").exists() and not list(out.glob("demo_0001.*"))


def test_demo_refuses_a_folder_with_other_files(tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.txt").write_text("precious")
    assert run(["demo", "--out", str(out), "--n", "1", "--quiet", *SMALL]) == 2
    err = capsys.readouterr().err
    assert "not empty" in err and "thesis.txt" in err and "--force" in err
    assert sorted(p.name for p in out.iterdir()) == ["thesis.txt"]
    assert (out / "thesis.txt").read_text() == "precious"
    assert run(["demo", "--out", str(out), "--n", "1", "--force", "--quiet", *SMALL]) == 0
    assert (out / "thesis.txt").read_text() == "precious"
    assert (out / "corpus.json").exists()


def test_demo_bad_arguments_exit_2(tmp_path, capsys):
    assert run(["demo", "--out", str(tmp_path / "a"), "--size", "big"]) == 2
    assert "--size" in capsys.readouterr().err
    assert run(["demo", "--out", str(tmp_path / "a"), "--n", "0", "--no-audio"]) == 2
    assert run(["demo", "--out", str(tmp_path / "a"), "--codec", "H264"]) == 2
    f = tmp_path / "file"
    f.write_text("x")
    assert run(["demo", "--out", str(f), "--n", "1"]) == 2
    assert not (tmp_path / "a").exists()


def test_parse_size():
    assert parse_size("1280x720") == (1280, 720)
    assert parse_size(" 640 X 480 ") == (640, 480)
    with pytest.raises(BadInput):
        parse_size("640")


def test_no_display_means_no_gui(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert gui_available() is False


def test_demo_run_headless_writes_the_report(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    out = tmp_path / "run"
    rc = run(["demo-run", "--out", str(out), "--n", "3", "--quiet", *SMALL])
    text = capsys.readouterr().out
    report = json.loads((out / "report.json").read_text())
    stages = {s["name"]: s for s in report["stages"]}
    assert rc == (0 if report["ok"] else 1)
    assert [s["name"] for s in report["stages"]] == ["corpus", "import", "database", "trees",
                                                     "tracking"]
    for name in ("corpus", "import", "database"):
        assert stages[name]["status"] == "ok"
    assert stages["import"]["data"]["utterances"] == 3
    db = stages["database"]["data"]
    phones = stages["corpus"]["data"]["phones"]
    assert db["trivisemes"] == phones and db["utterances"] == 3 and len(db["channels"]) == 7
    for name in ("trees", "tracking"):   # each optional stage ran, or says why not
        assert stages[name]["status"] in ("ok", "skipped", "failed")
        assert stages[name]["status"] == "ok" or stages[name]["note"]
    if stages["trees"]["status"] == "ok":
        models = stages["trees"]["data"]["models"]
        assert set(models) == {"best", "md-cart", "km-cart", "ss-cart", "dtr", "static"}
        assert all(m["mean_rmse"] is not None and m["mean_rmse"] > 0 for m in models.values())
        assert models["dtr"]["x_dtr"] == 1.0 and models["dtr"]["baseline"]
        assert models["static"]["baseline"] and not models["best"]["baseline"]
        assert "(thesis)" in models["md-cart"]["label"]
    md = (out / "report.md").read_text()
    assert md.startswith("# VisemeLab demo run") and f"{db['trivisemes']} trivisemes" in md
    if stages["trees"]["status"] == "ok":            # the baselines are in the table, marked
        assert "| DecisionTreeRegressor (baseline) |" in md and "× DTR" in md
        assert "| static viseme (baseline) |" in md
        assert md.count("(baseline)") == md.count("(baseline) |")      # said once per row
    assert str(out / "report.md") in text and (out / "demo.vlab").exists()

    # a second run reuses the corpus and the project, and reports the same database
    rc2 = run(["demo-run", "--out", str(out), "--n", "3", "--quiet", *SMALL])
    again = json.loads((out / "report.json").read_text())
    st2 = {s["name"]: s for s in again["stages"]}
    assert rc2 == rc and "reused" in st2["corpus"]["note"] and "reused" in st2["import"]["note"]
    assert st2["database"]["data"]["trivisemes"] == db["trivisemes"]


def test_demo_run_refuses_a_foreign_folder(tmp_path, capsys):
    out = tmp_path / "work"
    out.mkdir()
    (out / "data.csv").write_text("1,2\n")
    assert run(["demo-run", "--out", str(out), "--headless", "--n", "1", "--quiet", *SMALL]) == 2
    assert "not a demo run" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["data.csv"]


def test_demo_run_with_a_display_opens_the_workstation_on_the_project(tmp_path, monkeypatch):
    import app.cli.demo as demo_cli
    import app.main
    calls = []
    monkeypatch.setattr(demo_cli, "gui_available", lambda: True)
    monkeypatch.setattr(app.main, "main", lambda argv: calls.append(list(argv)) or 0)
    out = tmp_path / "gui"
    assert run(["demo-run", "--out", str(out), "--n", "2", "--quiet", *SMALL]) == 0
    assert calls == [["gui", str(out / "demo.vlab")]]
    assert (out / "demo.vlab").exists() and not (out / "report.md").exists()
    from core.store import Project
    with Project.open(out / "demo.vlab") as p:
        assert len(p.recordings()) == 2 and len(p.load_viseme_db()) > 0
