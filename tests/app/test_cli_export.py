"""CLI export / export-map: the files written agree with the core, overrides stick, bad input → 2."""
from __future__ import annotations

import ast
import csv
import json
from pathlib import Path

import numpy as np
import pytest

from app.cli import run


@pytest.fixture(scope="module")
def model(demo_corpus, tmp_path_factory) -> Path:
    """An MD-CART model trained on the demo corpus."""
    from core.sources import load_utterances
    from core.trees import TreeParams, train
    from core.visemes import build_database
    db, _ = build_database(load_utterances(demo_corpus))
    out = tmp_path_factory.mktemp("export-model") / "md.json"
    train(db, "md-cart", TreeParams(min_occupancy=3)).save(out)
    return out


def read_keys_csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], {name: [[int(r[0]), float(r[2 + j])] for r in rows[1:] if r[2 + j]]
                     for j, name in enumerate(rows[0][2:])}


def embedded(script_path):
    for node in ast.parse(Path(script_path).read_text()).body:
        if isinstance(node, ast.Assign) and node.targets[0].id == "DATA_JSON":
            return json.loads(ast.literal_eval(node.value))
    raise AssertionError("no DATA_JSON")


def test_export_map_fits_and_keeps_overrides(demo_corpus, tmp_path, capsys):
    from core.export import ShapeKeyMap
    out = tmp_path / "map.json"
    assert run(["export-map", "--fit-from", str(demo_corpus), "-o", str(out),
                "--set", "jaw.scale=0.25", "--quiet"]) == 0
    m = ShapeKeyMap.load(out)
    jaw = m.key("jaw")
    assert jaw.scale == 0.25 and jaw.override == ("scale",)
    assert jaw.scale * jaw.fit["rest"] + jaw.offset == pytest.approx(0.0)
    purse = m.key("pursing")
    assert purse.override == () and purse.scale * purse.fit["high"] + purse.offset \
        == pytest.approx(1.0)
    assert m.fitted_from == demo_corpus.name
    # refitting the written map keeps the override; --clear-overrides drops it
    out2 = tmp_path / "map2.json"
    assert run(["export-map", "--fit-from", str(demo_corpus), "--map", str(out), "-o",
                str(out2), "--quiet"]) == 0
    assert ShapeKeyMap.load(out2).key("jaw").scale == 0.25
    assert run(["export-map", "--fit-from", str(demo_corpus), "--map", str(out), "-o",
                str(out2), "--quiet", "--clear-overrides"]) == 0
    assert ShapeKeyMap.load(out2).key("jaw").override == ()
    assert "wrote" in capsys.readouterr().out


def test_export_measured_features_equals_core(demo_corpus, tmp_path):
    from core.export import ShapeKeyMap, animate
    from core.importers.csvio import read_features_csv
    feats = demo_corpus / "demo_0001.features.csv"
    out = tmp_path / "keys.csv"
    assert run(["export", "--features", str(feats), "-o", str(out)]) == 0
    header, keys = read_keys_csv(out)
    anim = animate(read_features_csv(feats), ShapeKeyMap.default(), fps=25)
    assert header == ["frame", "time", *ShapeKeyMap.default().names]
    assert keys == anim.keyframes()
    assert max(v for pts in keys.values() for _, v in pts) <= 1.0
    assert min(v for pts in keys.values() for _, v in pts) >= 0.0


def test_export_synthesised_csv_json_py_agree(model, demo_corpus, tmp_path, capsys):
    tg = demo_corpus / "demo_0002.TextGrid"
    common = [str(model), str(tg), "--fit-from", str(demo_corpus), "--quiet", "--fps", "30"]
    for suffix in ("csv", "json", "py"):
        assert run(["export", *common, "-o", str(tmp_path / f"a.{suffix}")]) == 0
    header, from_csv = read_keys_csv(tmp_path / "a.csv")
    doc = json.loads((tmp_path / "a.json").read_text())
    assert doc["fps"] == 30 and doc["frame_start"] == 1
    assert doc["keys"] == from_csv and embedded(tmp_path / "a.py") == doc
    compile((tmp_path / "a.py").read_text(), "a.py", "exec")
    # the synthesised jaw moves: it opens during speech and rests near 0 at the edges
    jaw = np.array([v for _, v in from_csv["jaw"]])
    assert jaw.max() > 0.3 and jaw[0] < 0.2
    # 30 fps over the TextGrid's span
    from core.textgrid_io import read_alignment
    end = read_alignment(tg).phones[-1].end
    assert len(jaw) == int(np.floor(end * 30 + 1e-6)) + 1
    assert "wrote" in capsys.readouterr().out


def test_export_script_options(model, demo_corpus, tmp_path):
    out = tmp_path / "s.py"
    wav = demo_corpus / "demo_0000.wav"
    args = ["export", str(model), str(demo_corpus / "demo_0000.TextGrid"), "-o", str(out),
            "--object", "Human", "--frame-start", "101", "--quiet"]
    if wav.exists():
        args += ["--audio", str(wav)]
    assert run(args) == 0
    text = out.read_text()
    assert "OBJECT_NAME = 'Human'" in text
    assert embedded(out)["frame_start"] == 101
    assert embedded(out)["keys"]["jaw"][0][0] == 101


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


@pytest.mark.parametrize("case", ["suffix", "both", "one_positional", "fps", "set", "set_key",
                                  "object_csv", "map_channel", "missing_features", "ramp",
                                  "missing_model"])
def test_export_bad_input_exits_2(case, model, demo_corpus, tmp_path, capsys):
    feats = str(demo_corpus / "demo_0000.features.csv")
    tg = str(demo_corpus / "demo_0000.TextGrid")
    out = str(tmp_path / "o.csv")
    bad_map = json.loads(Path(__file__).resolve().parents[2].joinpath(
        "resources", "shapekeys", "default.json").read_text())
    bad_map["keys"][2]["weights"] = {"lower_lip_y": 1.0}
    mp = write(tmp_path / "bad.json", json.dumps(bad_map))
    argv, words = {
        "suffix": (["export", "--features", feats, "-o", str(tmp_path / "o.fbx")], ["format"]),
        "both": (["export", str(model), tg, "--features", feats, "-o", out], ["not both"]),
        "one_positional": (["export", str(model), "-o", out], ["two files"]),
        "fps": (["export", "--features", feats, "-o", out, "--fps", "0"], ["--fps"]),
        "set": (["export", "--features", feats, "-o", out, "--set", "jaw.gain=2"], ["jaw.gain"]),
        "set_key": (["export", "--features", feats, "-o", out, "--set", "nose.scale=2"],
                    ["'nose'"]),
        "object_csv": (["export", "--features", feats, "-o", out, "--object", "X"], ["--object"]),
        "map_channel": (["export", "--features", feats, "-o", out, "--map", str(mp)],
                        ["lower_lip_y", "mid_lower_lip", "bad.json"]),
        "missing_features": (["export", "--features", str(tmp_path / "nope.csv"), "-o", out],
                             ["nope.csv", "not found"]),
        "ramp": (["export", str(model), tg, "-o", out, "--blend-ramp", "0.9"], ["--blend-ramp"]),
        "missing_model": (["export", str(tmp_path / "none.json"), tg, "-o", out], ["none.json"]),
    }[case]
    assert run(argv) == 2
    err = capsys.readouterr().err
    for w in words:
        assert w in err
    assert not Path(out).exists()


def test_export_map_bad_source_exits_2(tmp_path, capsys):
    assert run(["export-map", "--fit-from", str(tmp_path / "nowhere"), "-o",
                str(tmp_path / "m.json")]) == 2
    assert "nowhere" in capsys.readouterr().err
    assert not (tmp_path / "m.json").exists()
