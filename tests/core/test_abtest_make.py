"""`make_test`: held-out sentences only, one time grid per sentence, hashed names, safe target."""
from __future__ import annotations

import json

import numpy as np
import pytest

from core.abtest import AbTest
from core.abtest.make import make_test
from core.errors import BadInput
from core.store import Project
from tests.abtest_helpers import TRAIN, build_project, fake_renderer


@pytest.fixture(scope="module")
def proj(demo_corpus, tmp_path_factory):
    return build_project(demo_corpus, tmp_path_factory.mktemp("abproj"))


def _make(proj, out, n=2, original=True, calls=None, seed=3, **kw):
    path, models = proj
    with Project.open(path, readonly=True) as p:
        return make_test(p, models, out, original=original, n_sentences=n, seed=seed,
                         renderer=fake_renderer(calls), **kw)


def test_make_writes_a_test_of_held_out_sentences(proj, tmp_path):
    calls = []
    rep = _make(proj, tmp_path / "t", n=3, calls=calls)
    assert rep.conditions == ["md", "km", "original"]
    assert sorted(rep.sentences) == ["demo_0003", "demo_0004", "demo_0005"]
    assert not set(rep.sentences) & set(TRAIN)
    assert rep.n_trials == 3 * 3 * 2 and len(calls) == 9
    test = AbTest.open(tmp_path / "t")
    assert test.design.trials[0].sentence in rep.sentences
    man = test.manifest
    assert man["seed"] == 3
    md = next(c for c in man["conditions"] if c["name"] == "md")
    assert md["kind"] == "model" and len(md["sha256"]) == 64 and md["algorithm"] == "md-cart"
    for s in man["stimuli"]:
        f = tmp_path / "t" / s["file"]
        assert f.is_file()
        assert s["condition"] not in f.name and "md" not in f.name and "original" not in f.name
    # every stimulus of a sentence on the same time grid, with the sentence's own audio
    for sent in rep.sentences:
        mine = [c for c in calls if c["audio"].stem == sent]
        assert len(mine) == 3 and all(c["title"] is None for c in mine)
        t0 = mine[0]["track"].times
        assert all(np.array_equal(c["track"].times, t0) for c in mine)
        assert np.allclose(np.diff(t0), 0.04)
        assert not np.allclose(mine[0]["track"].values, mine[2]["track"].values)
    # the original is the measured track
    with Project.open(proj[0], readonly=True) as p:
        feat = p.load_features("demo_0004")
    orig = next(c for c in calls if c["audio"].stem == "demo_0004"
                and test.stimulus("original", "demo_0004") == tmp_path / "t" /
                f"stimuli/{c['path'].name}")
    k = 10
    i = int(np.argmin(np.abs(feat.times - orig["track"].times[k])))
    assert orig["track"].values[k, 0] == pytest.approx(feat.values[i, 0], abs=1e-6)
    assert not list(tmp_path.glob(".t.*"))                   # no temporary folder left


def test_not_enough_held_out_sentences(proj, tmp_path):
    with pytest.raises(BadInput, match=r"only 3 held-out.*4 asked.*3 in a model's training set"):
        _make(proj, tmp_path / "t", n=4)
    assert not (tmp_path / "t").exists()


def test_repeats_of_training_sentences_are_left_out(demo_corpus, tmp_path):
    proj = build_project(demo_corpus, tmp_path / "p", repeat_of={"demo_0004": "demo_0001"})
    rep = _make(proj, tmp_path / "t", n=2)
    assert sorted(rep.sentences) == ["demo_0003", "demo_0005"]
    with pytest.raises(BadInput, match="1 repeats a training sentence"):
        _make(proj, tmp_path / "u", n=3)


def test_target_is_never_clobbered(proj, tmp_path):
    out = tmp_path / "t"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(BadInput, match="not empty.*--force"):
        _make(proj, out)
    rep = _make(proj, out, force=True)                       # --force keeps unrelated files
    assert (out / "notes.txt").read_text() == "mine" and rep.n_trials == 12
    old = {s["file"] for s in json.loads((out / "abtest.json").read_text())["stimuli"]}
    _make(proj, out, force=True, seed=4)
    new = {s["file"] for s in json.loads((out / "abtest.json").read_text())["stimuli"]}
    assert {p.name for p in (out / "stimuli").iterdir()} == {f.split("/")[1] for f in new}
    assert old != new
    (out / "responses.csv").write_text("rater,trial,choice\nann,t01,left\n")
    with pytest.raises(BadInput, match="already has answers"):
        _make(proj, out, force=True)
    assert (out / "responses.csv").read_text().endswith("ann,t01,left\n")


def test_bad_model_lists(proj, tmp_path):
    path, (md, km) = proj
    with Project.open(path, readonly=True) as p:
        for models, original, match in (([md], False, "at least two"),
                                        ([], True, "at least two"),
                                        ([md, md], False, "given twice"),
                                        ([md, tmp_path / "nope.json"], False, "not found")):
            with pytest.raises(BadInput, match=match):
                make_test(p, models, tmp_path / "t", original=original, n_sentences=1,
                          renderer=fake_renderer())
        copy = tmp_path / md.parent.name / "md.json"          # same folder name and stem
        copy.parent.mkdir()
        copy.write_text(md.read_text().replace('"seed":0', '"seed":1'))
        with pytest.raises(BadInput, match="two model files are named"):
            make_test(p, [md, copy], tmp_path / "t", n_sentences=1, renderer=fake_renderer())
        same = tmp_path / "same.json"
        same.write_bytes(md.read_bytes())
        with pytest.raises(BadInput, match="same file as 'md'"):
            make_test(p, [md, same], tmp_path / "t", n_sentences=1, renderer=fake_renderer())
    assert not (tmp_path / "t").exists()


def test_cancel_leaves_nothing(proj, tmp_path):
    from core.errors import Cancelled
    from core.jobs import Job
    job = Job()
    seen = []

    def renderer(track, out_path, **kw):
        seen.append(out_path)
        out_path.write_bytes(b"x")
        if len(seen) == 2:
            job.cancel()
        return out_path
    path, models = proj
    with Project.open(path, readonly=True) as p, pytest.raises(Cancelled):
        make_test(p, models, tmp_path / "t", original=True, n_sentences=2, renderer=renderer,
                  job=job)
    assert len(seen) == 2 and not (tmp_path / "t").exists()
    assert list(tmp_path.iterdir()) == []


def test_condition_names_from_files():
    from core.abtest.make import condition_names
    assert condition_names(["a/md-cart.json", "b/km cart.json"]) == ["md-cart", "km-cart"]
    assert condition_names(["runs/md/model.json", "runs/km/model.json"]) == ["md-model",
                                                                             "km-model"]
    assert condition_names(["x/best.model.json", "y/rf.npz"]) == ["best", "rf"]
