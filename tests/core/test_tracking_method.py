"""The tracking method on import: from corpus.json (landmarks -> markerless, markers)."""
from __future__ import annotations

import json
import shutil

from core.project_ops import import_corpus
from core.store import Project
from core.tracking.method import corpus_method, set_corpus_method


def test_import_sets_the_method_from_corpus_json(tmp_path):
    from core.demo import generate_corpus
    src = tmp_path / "c"
    generate_corpus(src, n_utterances=1, seed=5, size=(160, 120), with_audio=False)
    assert corpus_method(src) == "markers"
    land = tmp_path / "land"
    shutil.copytree(src, land)
    meta = json.loads((land / "corpus.json").read_text())
    meta.pop("marker_radius_px", None)
    meta["landmarks"] = {"tracker": "MediaPipe FaceMesh"}
    (land / "corpus.json").write_text(json.dumps(meta))
    assert corpus_method(land) == "markerless"
    (tmp_path / "none").mkdir()
    assert corpus_method(tmp_path / "none") is None
    with Project.create(tmp_path / "p.vlab") as p:
        import_corpus(p, land)
        rid = p.recordings()[0].id
        assert set_corpus_method(p, land) == "markerless"
        assert p.tracking_method(rid) == "markerless"
        p.set_tracking_method(rid, "markers")          # a choice made later is kept
        set_corpus_method(p, land)
        assert p.tracking_method(rid) == "markers"
