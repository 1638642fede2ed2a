"""CLI train / synth / evaluate / experiment / plot-fit: outputs and exit codes on bad input."""
from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from app.cli import run
from tests.conftest import shared_path

IDS = [f"A_s1_{i:04d}" for i in range(20)]


@pytest.fixture(scope="module")
def corpus(tmp_path_factory) -> Path:
    src = shared_path("corpus", "vtl-speaker-a")
    out = tmp_path_factory.mktemp("vtl20cli")
    for uid in IDS:
        for ext in (".TextGrid", ".features.csv"):
            shutil.copy(src / f"{uid}{ext}", out / f"{uid}{ext}")
    return out


@pytest.fixture(scope="module")
def model(corpus, tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("model")
    ids = d / "train.txt"
    ids.write_text("\n".join(IDS[:16]) + "\n")
    out = d / "md.json"
    assert run(["train", str(corpus), "--algorithm", "md-cart", "--min-occupancy", "3",
                "--ids", str(ids), "-o", str(out), "--quiet"]) == 0
    return out


def test_train_writes_a_loadable_model(model):
    from core.trees import Model
    m = Model.load(model)
    assert m.algorithm == "md-cart" and m.channels[0] == "top_y" and len(m.channels) == 7
    assert m.params.min_occupancy == 3
    assert sorted(m.training["utterances"]) == IDS[:16]
    assert all(len(t.leaves) > 3 for t in m.trees)


def test_train_bad_ids(corpus, tmp_path, capsys):
    ids = tmp_path / "ids.txt"
    ids.write_text("A_s1_0000\nnot_an_id\n")
    assert run(["train", str(corpus), "--algorithm", "km-cart", "--ids", str(ids),
                "-o", str(tmp_path / "m.json"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "not_an_id" in err and "line 2" in err
    ids.write_text("\n")
    assert run(["train", str(corpus), "--algorithm", "km-cart", "--ids", str(ids),
                "-o", str(tmp_path / "m.json"), "--quiet"]) == 2
    assert "empty" in capsys.readouterr().err
    assert not (tmp_path / "m.json").exists()


def test_train_no_split_possible_warns_and_writes_single_leaf(corpus, tmp_path, capsys):
    out = tmp_path / "one.json"
    assert run(["train", str(corpus), "--algorithm", "ss-cart", "--min-occupancy", "100000",
                "-o", str(out), "--quiet"]) == 0
    assert "warning" in capsys.readouterr().err
    from core.trees import Model
    assert all(len(t.nodes) == 1 for t in Model.load(out).trees)


def test_synth_csv_header_and_rate(model, corpus, tmp_path):
    out = tmp_path / "s.csv"
    tg = corpus / "A_s1_0017.TextGrid"
    assert run(["synth", str(model), str(tg), "-o", str(out)]) == 0
    rows = list(csv.reader(out.open()))
    header = (corpus / "A_s1_0017.features.csv").read_text().splitlines()[0]
    assert ",".join(rows[0]) == header
    t = np.array([float(r[0]) for r in rows[1:]])
    assert np.allclose(np.diff(t), 0.04, atol=1e-4)
    vals = np.array([[float(x) for x in r[1:]] for r in rows[1:]])
    assert np.isfinite(vals).all() and vals.shape[1] == 7
    out100 = tmp_path / "s100.csv"
    assert run(["synth", str(model), str(tg), "-o", str(out100), "--rate", "100",
                "--blend-ramp", "0.25"]) == 0
    assert len(out100.read_text().splitlines()) - 1 == pytest.approx(4 * (len(rows) - 1), abs=4)


def test_synth_unknown_phone_names_label_file_and_time(model, corpus, tmp_path, capsys):
    text = (corpus / "A_s1_0000.TextGrid").read_text()
    bad = tmp_path / "bad.TextGrid"
    bad.write_text(text.replace('text = "D"', 'text = "QQ"', 1))
    assert run(["synth", str(model), str(bad), "-o", str(tmp_path / "x.csv")]) == 2
    err = capsys.readouterr().err
    assert "QQ" in err and "bad.TextGrid" in err and "0.385" in err
    assert not (tmp_path / "x.csv").exists()


def test_bad_model_files(model, corpus, tmp_path, capsys):
    tg = str(corpus / "A_s1_0000.TextGrid")
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"schema": "something-else", "version": 1}))
    assert run(["synth", str(other), tg, "-o", str(tmp_path / "o.csv")]) == 2
    assert "schema" in capsys.readouterr().err
    data = json.loads(model.read_text())
    data["trees"][0]["nodes"][0]["yes"] = 10 ** 6          # edited into nonsense
    broken = tmp_path / "broken.json"
    broken.write_text(json.dumps(data))
    ids = tmp_path / "ids.txt"
    ids.write_text("A_s1_0000\n")
    assert run(["evaluate", str(broken), str(corpus), "--ids", str(ids)]) == 2
    assert "trees[0].nodes[0]" in capsys.readouterr().err


def test_evaluate_json(model, corpus, tmp_path, capsys):
    ids = tmp_path / "test.txt"
    ids.write_text("\n".join(IDS[16:]) + "\n")
    assert run(["evaluate", str(model), str(corpus), "--ids", str(ids), "--json",
                "--quiet"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["n_utterances"] == 4 and res["channels"][0] == "top_y"
    s = res["summary"]
    assert 0 < s["rmse"] < 20 and s["rmse_offset"] <= s["rmse"] and -1 <= s["r"] <= 1
    assert 0 < s["uai"] < 2
    assert run(["evaluate", str(model), str(corpus), "--ids", str(ids), "--quiet"]) == 0
    assert "rmse" in capsys.readouterr().out


def test_plot_fit_png(model, corpus, tmp_path, capsys):
    import cv2
    out = tmp_path / "fit.png"
    assert run(["plot-fit", str(model), str(corpus), "--utterance", "A_s1_0017",
                "--channel", "bottom_y", "-o", str(out)]) == 0
    img = cv2.imread(str(out))
    assert img.shape == (620, 1400, 3) and img.std() > 10
    assert run(["plot-fit", str(model), str(corpus), "--utterance", "A_s1_0017",
                "--channel", "nope", "-o", str(tmp_path / "n.png")]) == 2
    assert "nope" in capsys.readouterr().err
    assert run(["plot-fit", str(model), str(corpus), "--utterance", "zzz",
                "--channel", "bottom_y", "-o", str(tmp_path / "n.png")]) == 2


def test_experiment_cli(corpus, tmp_path, capsys):
    out = tmp_path / "exp"
    assert run(["experiment", "sweep-occupancy", str(corpus), "--out", str(out), "--subsets",
                "3", "--occupancy-values", "2,8", "--folds", "1", "--algorithms",
                "md-cart,dtr", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "best md-cart min_occupancy=" in text
    rows = [r for r in csv.reader((out / "sweep-occupancy.csv").open()) if not r[0].startswith("#")]
    assert rows[0][0] == "algorithm"
    rec = json.loads((out / "sweep-occupancy.json").read_text())
    for alg in ("md-cart", "dtr"):
        grid = rec["occupancy_grids"][alg]
        assert {2, 8} <= set(grid)
        assert len([r for r in rows[1:] if r[0] == alg]) == len(grid)
        best = rec["best"][alg]["min_occupancy"]
        if best in (min(grid), max(grid)):          # still at an edge: said so
            assert "edge" in rec["best"][alg] and rec["edges"][alg]["edge"]
        if len(grid) > 2:                            # widened because 2 or 8 was at an edge
            assert set(rec["edges"][alg]["widened"]) == set(grid) - {2, 8}
            assert "widened" in rec["best"][alg]["edge"]
    assert (out / "sweep-occupancy.png").exists()
    assert run(["experiment", "final", str(corpus), "--out", str(out), "--subsets", "0"]) == 2
