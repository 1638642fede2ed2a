"""CLI plot-ensemble and analyse: figures by suffix, tidy CSV, JSON numbers, exit 2 on bad input."""
from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from app.cli import run
from tests.core.synth_corpus import FEATURE_HEADER, textgrid_text

PHONES = [(0.0, 0.3, "sil"), (0.3, 0.42, "p"), (0.42, 0.7, "a"), (0.7, 0.8, "m"),
          (0.8, 1.0, "i"), (1.0, 1.1, "b"), (1.1, 1.3, "a"), (1.3, 1.6, "sil")]


def _write(folder, uid, shift):
    t = np.arange(0, 1.6 + 1e-9, 0.01)
    opening = np.full_like(t, 12.0)
    for s, e, lab in PHONES:
        if lab in "pmb":
            mid, half = (s + e) / 2, (e - s) / 2
            opening = np.minimum(opening, 12 * np.clip((abs(t - mid - shift) - 0.5 * half)
                                                       / (0.5 * half), 0, 1))
    top = 30 + 0.5 * np.sin(5 * t)
    cols = [top, top + opening, 80 + 0.3 * opening, -40 + 0 * t, 40 + 0 * t, 80 - opening / 4,
            40 + 0 * t]
    rows = [FEATURE_HEADER] + [",".join(f"{v:.4f}" for v in (ti, *(c[i] for c in cols)))
                               for i, ti in enumerate(t)]
    (folder / f"{uid}.features.csv").write_text("\n".join(rows) + "\n")
    (folder / f"{uid}.TextGrid").write_text(textgrid_text(PHONES, 1.6))


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    d = tmp_path_factory.mktemp("lips")
    for k in range(4):
        _write(d, f"L_{k}", 0.004 * k)
    return d


@pytest.fixture(scope="module")
def model(corpus, tmp_path_factory):
    from core.sources import load_utterances
    from core.trees import TreeParams, train
    from core.visemes import build_database
    db, _ = build_database(load_utterances(corpus))
    path = tmp_path_factory.mktemp("m") / "md.json"
    train(db, "md-cart", TreeParams(min_occupancy=1)).save(path)
    return path


def test_plot_ensemble_writes_each_format_and_the_tidy_csv(corpus, model, tmp_path, capsys):
    magic = {"png": b"\x89PNG", "pdf": b"%PDF", "svg": b"<?xml"}
    for fmt, head in magic.items():
        out = tmp_path / f"e.{fmt}"
        args = ["plot-ensemble", str(corpus), "--channel", "bottom_y", "--class", "bilabial",
                "--model", str(model), "-o", str(out), "--quiet", "--difference"]
        if fmt == "png":
            args += ["--csv", str(tmp_path / "e.csv"), "--points", "11"]
        assert run(args) == 0, capsys.readouterr().err
        assert out.read_bytes()[:len(head)] == head
    rows = list(csv.DictReader(open(tmp_path / "e.csv", encoding="utf-8")))
    assert len(rows) == 3 * 12 * 11            # measured, md, md − measured × 12 tokens × 11 τ
    assert {r["phone"] for r in rows} == {"p", "m", "b"}
    assert {r["source"] for r in rows} == {"measured", "md", "md − measured"}


def test_plot_ensemble_json_mean_is_the_token_mean(corpus, tmp_path, capsys):
    assert run(["plot-ensemble", str(corpus), "--channel", "top_y", "--phone", "a", "--margin",
                "0", "--points", "3", "-o", str(tmp_path / "a.svg"), "--json", "--quiet"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["n_tokens"] == 8 and out["tau"] == [0.0, 0.5, 1.0]
    # top_y = 30 + 0.5 sin 5t; the a tokens are (0.42, 0.7) and (1.1, 1.3) in each utterance
    mids = [30 + 0.5 * np.sin(5 * 0.56), 30 + 0.5 * np.sin(5 * 1.2)]
    assert out["sources"]["measured"]["mean"][1] == pytest.approx(np.mean(mids), abs=1e-3)


def test_analyse_json_reports_errors_closure_and_lag(corpus, model, capsys):
    assert run(["analyse", "all", str(corpus), "--channel", "bottom_y", "--model", str(model),
                "--json", "--quiet"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["errors"]["channel"] == "bottom_y" and out["errors"]["rows"]
    rm = [r["rmse"]["md"] for r in out["errors"]["rows"]]
    assert rm == sorted(rm, reverse=True)
    rate = out["closure"]["rates"][0]
    assert rate["n_tokens"] == 12 and rate["n_measured_closed"] == 12
    assert 0.0 <= rate["hit_rate"] <= 1.0
    assert {r["channel"] for r in out["lag"]} >= {"bottom_y"}
    assert run(["analyse", "lag", str(corpus), "--model", str(model), "--quiet"]) == 0
    assert "lag ms" in capsys.readouterr().out


@pytest.mark.parametrize("extra, message", [
    (["--channel", "nope", "--phone", "p"], "no utterance has a channel 'nope'"),
    (["--channel", "top_y", "--phone", "pp"], "unknown phone 'pp'"),
    (["--channel", "top_y", "--class", "labial"], "unknown attribute class"),
    (["--channel", "top_y", "--context", "u-p+u"], "no tokens of u-p+u"),
    (["--channel", "top_y"], "say which tokens"),
])
def test_plot_ensemble_bad_input_exits_2(corpus, tmp_path, capsys, extra, message):
    out = tmp_path / "x.png"
    assert run(["plot-ensemble", str(corpus), "-o", str(out), "--quiet", *extra]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_bad_suffix_model_and_missing_model_exit_2(corpus, tmp_path, capsys):
    assert run(["plot-ensemble", str(corpus), "--channel", "top_y", "--phone", "p",
                "-o", str(tmp_path / "x.jpg")]) == 2
    assert ".png, .pdf or .svg" in capsys.readouterr().err
    assert run(["analyse", "closure", str(corpus), "--quiet"]) == 2
    assert "--model" in capsys.readouterr().err
    assert run(["analyse", "errors", str(corpus), "--channel", "top_y", "--model",
                str(tmp_path / "none.json"), "--quiet"]) == 2
    assert "no such model file" in capsys.readouterr().err


def test_models_stored_in_the_project_are_named_by_their_names(corpus, model, tmp_path, capsys):
    from core.project_ops import import_corpus
    from core.store import Project
    path = tmp_path / "p.vlab"
    with Project.create(path) as p:
        import_corpus(p, corpus)
        p.save_model("md stored", model.read_text(), {"algorithm": "md-cart"})
    assert run(["analyse", "closure", "--project", str(path), "--model", "md stored",
                "--model", str(model), "--json", "--quiet"]) == 0
    rates = json.loads(capsys.readouterr().out)["closure"]["rates"]
    assert [r["model"] for r in rates] == ["md stored", "md"]
    assert rates[0]["hit_rate"] == rates[1]["hit_rate"]           # the same model twice
    assert run(["analyse", "closure", "--project", str(path), "--model", "km", "--quiet"]) == 2
    assert "stored models: md stored" in capsys.readouterr().err
