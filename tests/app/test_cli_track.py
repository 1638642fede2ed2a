"""`visemelab track`: the CSV it writes, its JSON summary, and bad input (exit 2, no file)."""
from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from app.cli import run
from core.model import MARKERS
from core.tracking.csvio import read_track_csv


def _corpus_header(vtl_dir) -> list[str]:
    with open(vtl_dir / "A_s1_0000.markers.csv", newline="") as fh:
        return next(csv.reader(fh))


def test_track_writes_the_corpus_columns_then_status_and_conf(vtl_dir, tmp_path, capsys):
    out = tmp_path / "out" / "A_s1_0058.csv"
    out.parent.mkdir()                                  # VisemeLab writes into existing folders
    rc = run(["track", str(vtl_dir / "A_s1_0058.mp4"), "-o", str(out), "--json"])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["frames_read"] == 59 and summary["seconds"] > 0
    assert summary["flags_by_reason"].get("occlusion", 0) >= 4
    with open(out, newline="") as fh:
        rows = list(csv.reader(fh))
    head = rows[0]
    base = _corpus_header(vtl_dir)
    assert head[:len(base)] == base
    assert head[len(base):] == [f"{m}_{k}" for m in MARKERS for k in ("status", "conf")]
    assert len(rows) == 1 + 59
    track = read_track_csv(out)
    truth = np.genfromtxt(vtl_dir / "A_s1_0058.markers.csv", delimiter=",", skip_header=1)
    err = np.hypot(*(track.xy - truth[:, 2:].reshape(-1, 6, 2)).transpose(2, 0, 1))
    assert np.median(err) < 0.3
    statuses = {r[len(base) + 2 * i] for r in rows[1:] for i in range(6)}
    assert statuses <= {"auto", "flagged", "interpolated", "missing"} and "auto" in statuses
    assert list(out.parent.iterdir()) == [out]          # no temporary files left


def test_range_and_manual_init(vtl_dir, tmp_path, capsys):
    truth = np.genfromtxt(vtl_dir / "A_s1_0000.markers.csv", delimiter=",", skip_header=1)
    xy = truth[5, 2:].reshape(6, 2)
    init = ";".join(f"{m}={x:.1f},{y:.1f}" for m, (x, y) in zip(MARKERS, xy))
    out = tmp_path / "part.csv"
    rc = run(["track", str(vtl_dir / "A_s1_0000.mp4"), "-o", str(out), "--init", init,
              "--start", "5", "--end", "20", "--quiet"])
    assert rc == 0
    assert "wrote" in capsys.readouterr().out
    rows = list(csv.reader(open(out, newline="")))
    assert [int(r[0]) for r in rows[1:]] == list(range(5, 20))


def _bad(tmp_path, argv, capsys, match):
    out = tmp_path / "res" / "m.csv"
    out.parent.mkdir(exist_ok=True)
    rc = run(["track", *argv, "-o", str(out)])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert match in err
    assert list(out.parent.iterdir()) == []             # nothing half-written


def test_unreadable_file(tmp_path, capsys):
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(b"\x00\x01garbage" * 500)
    _bad(tmp_path, [str(junk)], capsys, "cannot open as a video")


def test_zero_length_video(tmp_path, capsys):
    empty = tmp_path / "empty.mp4"
    empty.write_bytes(b"")
    _bad(tmp_path, [str(empty)], capsys, "empty")


def test_video_without_markers(realdata, tmp_path, capsys):
    clip = realdata / "grid_corpus_samples" / "lipnet_samples" / "lbax4n.mpg"
    _bad(tmp_path, [str(clip)], capsys, "no face markers")


@pytest.mark.parametrize("init, match", [
    ("nose=320,225;chin=320,307;top=320,256;bottom=320,268;left=280,262", "missing marker"),
    ("nose=320,225;chin=320,907;top=320,256;bottom=320,268;left=280,262;right=356,261",
     "outside the image"),
    ("nose=320;chin=1,2", "two numbers"),
])
def test_bad_init(vtl_dir, tmp_path, capsys, init, match):
    _bad(tmp_path, [str(vtl_dir / "A_s1_0000.mp4"), "--init", init], capsys, match)
