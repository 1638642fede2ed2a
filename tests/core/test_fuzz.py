"""Fuzzing in CI (a bounded hypothesis profile; benchmarks/fuzz.py runs 10,000 examples per
reader): every reader either accepts a hostile input with sane values or refuses it with
BadInput/ProjectError. The targets are in fuzz_targets.py."""
from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import fuzz_targets as ft
from corrupt_rows import full_project

settings.register_profile(
    "visemelab-ci", max_examples=60, deadline=None, database=None, derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                           HealthCheck.data_too_large, HealthCheck.filter_too_much])
CI = settings.get_profile("visemelab-ci")
NAMES = ["textgrid", "features-csv", "markers-csv", "track-csv", "lab", "model-json",
         "shapekey-map", "project-rows"]


@pytest.fixture(scope="module")
def targets(tmp_path_factory):
    from core.demo import generate_corpus
    from core.export import ShapeKeyMap
    from core.store import Project
    root = tmp_path_factory.mktemp("fuzz")
    generate_corpus(root / "corpus", n_utterances=2, seed=4, size=(160, 120), with_audio=False)
    project = full_project(root / "p.vlab", root / "corpus")
    with Project.open(project) as p:
        model_json = p.load_model("md")
    return {t.name: t for t in ft.targets(model_json, ShapeKeyMap.default().to_json(), project)}


@pytest.mark.parametrize("name", NAMES)
def test_reader_refuses_or_accepts_cleanly(name, targets, tmp_path):
    target = targets[name]

    @settings(CI, max_examples=30 if name == "project-rows" else CI.max_examples)
    @given(data=st.data())
    def run(data):
        target.check(data.draw(target.strategy(), label=name), tmp_path)
    run()
