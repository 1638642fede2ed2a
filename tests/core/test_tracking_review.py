"""The review queue: flagged, interpolated and missing points are one queue, with their reasons."""
from __future__ import annotations

import numpy as np

from core.model import MarkerTrack, PointStatus
from core.tracking import interpolate_gaps
from core.tracking.engine import TrackReport, _summarise
from core.tracking.qc import flagged_frames
from core.tracking.review import (acceptable_points, next_in_queue, point_reasons, review_frames,
                                  review_row, review_rows)


def _track(n=30) -> MarkerTrack:
    t = MarkerTrack.empty(n, 25.0)
    base = np.array([[50, 40], [50, 90], [50, 60], [50, 72], [38, 66], [62, 66]], float)
    t.xy[:] = base + np.arange(n)[:, None, None] * 0.1
    t.status[:] = PointStatus.AUTO
    t.conf[:] = 0.9
    return t


def test_interpolated_points_stay_in_the_queue_until_accepted():
    t = _track()
    t.xy[10:13, 3] = np.nan                      # bottom lip occluded, 3 frames
    t.status[10:13, 3] = PointStatus.MISSING
    for f in range(10, 13):
        t.flags[(f, 3)] = ["missing", "occlusion"]
    t.status[20, 2] = PointStatus.FLAGGED
    t.flags[(20, 2)] = ["jump"]
    t.flags[(25, -1)] = ["bilabial_open"]        # a frame-level flag
    filled = interpolate_gaps(t, max_gap=12)
    assert (filled.status[10:13, 3] == PointStatus.INTERPOLATED).all()
    queue = review_frames(filled)
    assert np.flatnonzero(queue).tolist() == [10, 11, 12, 20, 25]
    # one definition: the qc helper, the rows, N/P and the CLI summary agree
    assert (flagged_frames(filled) == queue).all()
    assert [r.frame for r in review_rows(filled)] == [10, 11, 12, 20, 25]
    assert next_in_queue(filled, 0, 1) == 10 and next_in_queue(filled, 12, 1) == 20
    assert next_in_queue(filled, 20, -1) == 12 and next_in_queue(filled, 25, 1) is None
    rep = TrackReport("v", 30, 30, 30, 0, 30)
    _summarise(rep, filled, 0, 30)
    assert rep.flagged_frames == 5 and rep.interpolated_points == 3 and rep.flagged_points == 1
    # every reason is given, per marker, status included
    assert point_reasons(filled, 11, 3) == ("missing", "occlusion", "interpolated")
    row = review_row(filled, 11)
    assert row.markers == (3,) and "bottom: missing, occlusion, interpolated" in row.reason_text()
    assert review_row(filled, 25).reasons == (("frame", ("bilabial_open",)),)
    assert review_row(filled, 5) is None
    # accepting: the interpolated point, or every point of a frame-flagged frame
    assert acceptable_points(filled, 11) == [3]
    assert acceptable_points(filled, 25) == [0, 1, 2, 3, 4, 5]
    filled.status[11, 3] = PointStatus.CORRECTED
    filled.status[25] = PointStatus.CORRECTED
    assert np.flatnonzero(review_frames(filled)).tolist() == [10, 12, 20]


def test_missing_points_cannot_be_accepted_without_a_position():
    t = _track()
    t.xy[5, 1] = np.nan
    t.status[5, 1] = PointStatus.MISSING
    assert review_frames(t)[5]
    assert acceptable_points(t, 5) == []
    assert point_reasons(t, 5, 1) == ("missing",)
    assert point_reasons(t, 4, 1) == ()


def test_tracking_method_is_stored_per_recording(tmp_path):
    import pytest

    from core.errors import BadInput
    from core.model import Recording
    from core.store import Project
    with Project.create(tmp_path / "p.vlab") as p:
        p.add_recording(Recording("r1", n_frames=3, duration=0.12))
        assert p.tracking_method("r1") is None
        p.set_tracking_method("r1", "markerless")
        assert p.tracking_method("r1") == "markerless"
        with pytest.raises(BadInput):
            p.set_tracking_method("r1", "magic")
        with pytest.raises(BadInput):
            p.set_tracking_method("nope", "markers")
        p.remove_recording("r1")
        assert p.tracking_method("r1") is None
