"""What `info` and `evaluate` print: readable coverage, metric legend, the R² hint; the phone
count agrees with the Models workspace."""
from __future__ import annotations

import json
import re

import pytest

from app.cli import run
from app.cli.models import evaluation_notes
from core.project_ops import build_database
from core.store import Project


@pytest.fixture
def db_project(project_path):
    with Project.open(project_path) as p:
        build_database(p)
    return project_path


def test_info_prints_a_coverage_table_with_headings(db_project, capsys):
    assert run(["info", "--project", str(db_project)]) == 0
    out = capsys.readouterr().out
    assert "tokens per phone (X-SAMPA):" in out
    assert "::" not in out                                  # no "A::47": label and count apart
    assert re.search(r"phones never seen \(\d+\):", out)
    assert "rarest phones: tokens" in out
    after = out.split("tokens per phone (X-SAMPA):\n")[1].splitlines()
    table = " ".join(ln for ln in after[:next(k for k, ln in enumerate(after)
                                               if not ln.startswith("    "))])
    cells = re.findall(r"(\S+)\s+(\d+)", table)
    with Project.open(db_project) as p:
        counts = {}
        for t in p.load_viseme_db().items:
            counts[t.centre] = counts.get(t.centre, 0) + 1
    assert dict((k, int(v)) for k, v in cells) == {k: v for k, v in counts.items() if k != "sil"}


def test_info_and_the_models_workspace_count_the_same_phones(db_project, make_window, capsys):
    assert run(["info", "--project", str(db_project), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert run(["info", "--project", str(db_project)]) == 0
    text = capsys.readouterr().out
    seen, inv = info["n_distinct_phones"], info["n_inventory_phones"]
    assert f"coverage     {seen} of {inv} phones seen (and silence" in text
    assert "sil" in info["coverage"]["phone_counts"]         # silence is there, counted apart
    w = make_window(db_project)
    ws = w.set_workspace("models")
    ws.settle()
    html = ws.db_panel.summary.text()
    assert f"phones seen</td><td>{seen} of {inv}</td>" in html


def test_evaluate_explains_its_columns_and_a_very_negative_r2():
    lines = evaluation_notes(rmse=2.0, rmse_offset=1.5, r2=0.6)
    names = [ln.split()[0] for ln in lines]
    assert names == ["rmse", "rmse_offset", "r2", "r", "uai"]
    assert "px" in lines[0] and "mean offset removed" in lines[1] and "std synthesised" in lines[4]
    hint = " ".join(evaluation_notes(rmse=6.0, rmse_offset=1.2, r2=-7.5))
    assert "R² is very negative (mean -7.50)" in hint and "per-utterance offsets" in hint
    assert "from 6 to 1.2" in hint
    other = " ".join(evaluation_notes(rmse=6.0, rmse_offset=5.9, r2=-3.0))
    assert "offsets" not in other and "very negative" in other
