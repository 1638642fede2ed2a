"""One reader of marker CSVs: the tracker's CSV and the corpus `<id>.markers.csv` share checks and
error format."""
from __future__ import annotations

import numpy as np
import pytest

from core.errors import BadInput
from core.importers.csvio import read_markers_csv
from core.model import MarkerTrack, PointStatus
from core.tracking.csvio import read_track_csv, track_to_csv


def _track(n=12) -> MarkerTrack:
    rng = np.random.default_rng(1)
    t = MarkerTrack.empty(n, 25.0)
    t.xy[:] = rng.uniform(10, 300, t.xy.shape).round(3)
    t.status[:] = PointStatus.AUTO
    t.conf[:] = 0.5
    t.status[3, 1], t.conf[3, 1] = PointStatus.FLAGGED, 0.25
    t.status[4, 2] = PointStatus.CORRECTED
    t.xy[5, 0], t.status[5, 0], t.conf[5, 0] = np.nan, PointStatus.MISSING, 0.0
    return t


def test_a_track_csv_round_trips_status_and_confidence(tmp_path):
    t = _track()
    p = tmp_path / "t.csv"
    p.write_text(track_to_csv(t))
    for got in (read_track_csv(p), read_markers_csv(p)):
        np.testing.assert_allclose(got.xy, t.xy, atol=1e-3)
        assert np.array_equal(got.status, t.status)
        np.testing.assert_allclose(got.conf, t.conf, atol=1e-3)


def test_a_frame_range_lands_at_its_frame_numbers(tmp_path):
    t = _track(20)
    p = tmp_path / "part.csv"
    p.write_text(track_to_csv(t, range(5, 20)))
    got = read_track_csv(p, fps=25.0)
    assert got.n_frames == 20
    assert (got.status[:5] == PointStatus.MISSING).all() and np.isnan(got.xy[:5]).all()
    np.testing.assert_allclose(got.xy[5:], t.xy[5:], atol=1e-3)
    assert read_markers_csv(p).n_frames == 15                 # the corpus reader keeps the rows


@pytest.mark.parametrize("bad, message, where", [
    ("abc", "non-numeric cell 'abc'", "row 3, column nose_x"),
    ("", None, None),
])
def test_both_readers_report_bad_cells_alike(tmp_path, bad, message, where):
    text = track_to_csv(_track()).splitlines()
    cells = text[2].split(",")
    cells[2] = bad
    text[2] = ",".join(cells)
    p = tmp_path / "bad.csv"
    p.write_text("\n".join(text) + "\n")
    if message is None:                                       # empty = missing, not an error
        assert read_track_csv(p).status[1, 0] == PointStatus.MISSING
        return
    errors = []
    for reader in (read_track_csv, read_markers_csv):
        with pytest.raises(BadInput) as e:
            reader(p)
        errors.append(str(e.value))
    assert errors[0] == errors[1]
    assert message in errors[0] and where in errors[0] and "bad.csv" in errors[0]


def test_an_unknown_status_names_row_and_column(tmp_path):
    text = track_to_csv(_track()).replace(",flagged,", ",wobbly,", 1)
    p = tmp_path / "s.csv"
    p.write_text(text)
    with pytest.raises(BadInput, match=r"row 5, column chin_status: unknown value 'wobbly'"):
        read_track_csv(p)
