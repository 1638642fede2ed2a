"""CLI with every family: best by default, bad names and settings refused before data is read,
npz models through synth, evaluate (overlap refused), plot-fit and export."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from app.cli import run
from tests.core.synth_corpus import write_synthetic_utterance

FAST = ["--n-estimators", "4", "--train-rate", "0"]


@pytest.fixture(scope="module")
def corpus(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("families")
    for k in range(5):
        write_synthetic_utterance(d, f"S_{k:04d}", seed=k)
    return d


@pytest.fixture(scope="module")
def window(corpus, tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("window-model")
    ids = d / "train.txt"
    ids.write_text("S_0000\nS_0001\nS_0002\nS_0003\n")
    out = d / "best.npz"
    assert run(["train", str(corpus), "--ids", str(ids), "-o", str(out), "--quiet", *FAST]) == 0
    return out


def test_best_is_the_default_and_records_its_family(window, capsys):
    from core.models import BEST, load_model, model_metadata
    m = load_model(window)
    md = model_metadata(m)
    assert m.algorithm == BEST and md["training_ids"] == ["S_0000", "S_0001", "S_0002", "S_0003"]
    assert set(md["channel_stats"]) == set(m.channels)


@pytest.mark.parametrize("argv, says", [
    (["--algorithm", "forest"], "choose one of best, md-cart"),
    (["--min-occupancy", "0"], "min_occupancy must be an integer"),
    (["--algorithm", "window", "--max-features", "2"], "max_features must be a number"),
    (["--algorithm", "ss-cart", "--eps-rel", "-1"], "eps_rel must be"),
])
def test_bad_settings_refused_before_reading_data(argv, says, tmp_path, capsys):
    missing = tmp_path / "no-such-corpus"                 # never read: the settings fail first
    assert run(["train", str(missing), *argv, "-o", str(tmp_path / "m.npz"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert says in err and err.count("error:") == 1 and "no-such-corpus" not in err


def test_format_follows_the_family(corpus, tmp_path, capsys):
    assert run(["train", str(corpus), "--algorithm", "window", "-o", str(tmp_path / "w.json"),
                "--quiet", *FAST]) == 2
    assert "MODEL.npz" in capsys.readouterr().err
    assert run(["train", str(corpus), "--algorithm", "md-cart", "-o", str(tmp_path / "t.npz"),
                "--quiet"]) == 2
    assert not list(tmp_path.iterdir())


def test_synth_evaluate_plot_export_take_a_window_model(window, corpus, tmp_path, capsys):
    tg = corpus / "S_0004.TextGrid"
    out = tmp_path / "s.csv"
    assert run(["synth", str(window), str(tg), "-o", str(out)]) == 0
    assert out.read_text().splitlines()[0].startswith("time,top_y")
    ids = tmp_path / "ids.txt"
    ids.write_text("S_0003\nS_0004\n")
    assert run(["evaluate", str(window), str(corpus), "--ids", str(ids), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "S_0003" in err and "--allow-overlap" in err
    assert run(["evaluate", str(window), str(corpus), "--ids", str(ids), "--quiet",
                "--allow-overlap", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["seen_in_training"] == ["S_0003"] and "flatter" in res["warning"]
    ids.write_text("S_0004\n")
    assert run(["evaluate", str(window), str(corpus), "--ids", str(ids), "--quiet"]) == 0
    text = capsys.readouterr().out
    from core.models import BEST, FAMILIES
    assert FAMILIES[BEST].label in text and "seen in training" not in text
    assert run(["plot-fit", str(window), str(corpus), "--utterance", "S_0004", "--channel",
                "bottom_y", "-o", str(tmp_path / "fit.png"), "--size", "400x200"]) == 0
    assert (tmp_path / "fit.png").stat().st_size > 1000


def test_synth_says_which_phones_the_model_never_saw(window, tmp_path, capsys):
    from tests.core.synth_corpus import textgrid_text
    tg = tmp_path / "new.TextGrid"
    tg.write_text(textgrid_text([(0.0, 0.2, "sil"), (0.2, 0.35, "p"), (0.35, 0.6, "u:"),
                                 (0.6, 0.8, "sil")], 0.8))
    assert run(["synth", str(window), str(tg), "-o", str(tmp_path / "o.csv")]) == 0
    err = capsys.readouterr().err
    assert "never saw phone(s) p, u:" in err and "attributes" in err
