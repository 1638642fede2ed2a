"""Stale results: a track correction, an alignment edit or a replacing import make the database and
the models trained from it stale; rebuilding and retraining make them current again."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from core.model import Interval, PointStatus
from core.project_ops import build_database, import_corpus
from core.staleness import MODEL_KEY, stamp_model_meta, staleness
from core.store import Project
from tests.core.synth_corpus import make_corpus


@pytest.fixture
def project(tmp_path):
    corpus = make_corpus(tmp_path / "corpus", n=3)
    with Project.create(tmp_path / "p.vlab") as p:
        import_corpus(p, corpus)
        yield p, corpus


def _train_stored(p, name="m"):
    db, version = p.load_viseme_db_versioned()
    p.save_model(name, json.dumps({"fake": True}), stamp_model_meta({"algorithm": "x"}, version))


def test_fresh_build_and_model_are_current(project):
    p, _ = project
    assert staleness(p).database is None            # no database yet: nothing to be stale
    build_database(p)
    _train_stored(p)
    st = staleness(p)
    assert st.database is False and st.models == [] and not st.any
    assert p.models()[0]["meta"][MODEL_KEY] == p.versions()["database"]


def test_track_correction_makes_database_and_model_stale(project):
    p, _ = project
    build_database(p)
    _train_stored(p)
    rec = p.recordings()[0].id
    before = p.versions()["data"]
    t = p.load_markers(rec)
    p.update_points(rec, np.array([3]), np.array([2]), t.xy[[3], 2] + 1.5,
                    np.array([PointStatus.CORRECTED], dtype=np.int8), np.ones(1, np.float32))
    assert p.versions()["data"] == before + 1
    st = staleness(p)
    assert st.database is True and st.models == ["m"]
    assert f"markers of {rec}" in st.reason and "Stale: the viseme database and 1 model" in st.message()
    build_database(p)                                # rebuilding: the database is current again
    st = staleness(p)
    assert st.database is False and st.models == ["m"]       # the model still needs retraining
    assert "rebuilt" in st.reason
    _train_stored(p)
    assert not staleness(p).any


def test_alignment_edit_makes_them_stale(project):
    p, _ = project
    build_database(p)
    _train_stored(p)
    rec = p.recordings()[1].id
    al = p.load_alignment(rec)
    ph = al.phones[1]
    al.phones[1] = Interval(ph.start, ph.end - 0.01, ph.label)
    al.phones[2] = Interval(ph.end - 0.01, al.phones[2].end, al.phones[2].label)
    p.save_alignment(rec, al)
    st = staleness(p)
    assert st.database is True and st.models == ["m"] and f"alignment of {rec}" in st.reason


def test_replacing_import_makes_them_stale_and_a_failed_edit_does_not(project):
    p, corpus = project
    build_database(p)
    _train_stored(p)
    v = p.versions()["data"]
    with pytest.raises(Exception):
        with p.transaction():
            p.save_alignment(p.recordings()[0].id, None)
            raise RuntimeError("rolled back")
    assert p.versions()["data"] == v and not staleness(p).any   # rolled back with the edit
    import_corpus(p, corpus, replace_existing=True)
    st = staleness(p)
    assert st.database is True and st.models == ["m"]


def test_untracked_models_are_named_apart(project):
    p, _ = project
    build_database(p)
    p.save_model("old", json.dumps({}), {"algorithm": "x"})
    st = staleness(p)
    assert st.untracked_models == ["old"] and st.models == []


def test_info_json_has_the_stale_entry(project, tmp_path):
    p, _ = project
    build_database(p)
    _train_stored(p, "km")
    rec = p.recordings()[0].id
    p.save_alignment(rec, p.load_alignment(rec))
    path = str(p.path)
    p.close()
    env = {"PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    out = subprocess.run([sys.executable, "-m", "app", "info", "--project", path, "--json"],
                         capture_output=True, text=True, env={**os.environ, **env}, check=True)
    stale = json.loads(out.stdout)["stale"]
    assert stale["database"] is True and stale["models"] == ["km"]
    assert f"alignment of {rec}" in stale["reason"]
