"""`track --project P`: every pending recording, in parallel; failures reported, others saved."""
from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from app.cli import run
from core.model import MarkerTrack, PointStatus, Recording
from core.store import Project


def _plain_video(path, n=12, size=(320, 240)):
    w, h = size
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (w, h))
    yy, xx = np.mgrid[0:h, 0:w]
    for f in range(n):
        out.write(np.stack([(xx + f) % 256, yy % 256, (xx + yy) % 256], 2).astype(np.uint8))
    out.release()
    return path


@pytest.fixture
def pending_project(tmp_path, gui_corpus):
    from core.project_ops import import_corpus
    path = tmp_path / "p" / "batch.vlab"
    path.parent.mkdir()
    with Project.create(path) as p:
        import_corpus(p, gui_corpus)
        for rec in p.recordings():                  # forget the imported tracks: pending
            p.save_markers(rec.id, MarkerTrack.empty(rec.n_frames, rec.fps))
        video = _plain_video(path.parent / "wall.avi")
        p.add_recording(Recording("wall", video=str(video), n_frames=12, duration=0.48))
    return path


def test_track_project_in_parallel(pending_project, capsys, gui_corpus):
    rc = run(["track", "--project", str(pending_project), "--jobs", "2", "--json", "--quiet"])
    captured = capsys.readouterr()
    assert rc == 2                                   # one recording could not be tracked
    rep = json.loads(captured.out)
    assert sorted(rep["tracked"]) == ["demo_0000", "demo_0001"]
    assert set(rep["failed"]) == {"wall"}
    assert "no face" in rep["failed"]["wall"] or "needs MediaPipe" in rep["failed"]["wall"]
    assert rep["methods"] == {"demo_0000": "markers", "demo_0001": "markers"}
    assert "error: wall:" in captured.err
    truth = np.genfromtxt(gui_corpus / "demo_0000.markers.csv", delimiter=",", skip_header=1)
    with Project.open(pending_project) as p:
        t = p.load_markers("demo_0000")
        assert (t.status != PointStatus.MISSING).mean() > 0.95
        err = np.hypot(*(t.xy - truth[:, 2:].reshape(-1, 6, 2)).transpose(2, 0, 1))
        assert np.nanmedian(err) < 0.3
        assert p.tracking_method("demo_0000") == "markers"
        assert p.tracking_method("wall") is None
    # a second run finds only the failed one pending, and keeps the tracked ones
    rc = run(["track", "--project", str(pending_project), "--json", "--quiet"])
    rep = json.loads(capsys.readouterr().out)
    assert rc == 2 and rep["tracked"] == [] and list(rep["failed"]) == ["wall"]


def test_track_project_bad_arguments(pending_project, tmp_path, capsys):
    assert run(["track", "--project", str(pending_project), "--jobs", "0"]) == 2
    assert "--jobs" in capsys.readouterr().err
    assert run(["track", "v.avi", "--project", str(pending_project)]) == 2
    assert run(["track", "v.avi", "-o", str(tmp_path / "o.csv"), "--jobs", "2"]) == 2
    assert run(["track", "--project", str(pending_project), "--scheduler", "127.0.0.1:1",
                "--quiet"]) == 2
    assert "Dask scheduler" in capsys.readouterr().err


def test_track_project_on_a_dask_cluster(pending_project, capsys):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        rc = run(["track", "--project", str(pending_project), "--scheduler",
                  cluster.scheduler_address, "--json", "--quiet"])
    rep = json.loads(capsys.readouterr().out)
    assert rc == 2 and sorted(rep["tracked"]) == ["demo_0000", "demo_0001"]
    assert rep["runner"].startswith("dask")
