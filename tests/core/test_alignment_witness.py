"""The video as a witness: lip closures bound /p b m/; a shifted bilabial boundary is flagged and
snapping fixes it."""
from __future__ import annotations

import json

import numpy as np
import pytest

from core.alignment.witness import closures, mouth_opening, snap_to_video, witness_flags
from core.model import MARKERS, Alignment, Interval, MarkerTrack
from core.textgrid_io import read_alignment
from tests.conftest import shared_path


def _track(opening: np.ndarray, fps: float = 25.0) -> MarkerTrack:
    tr = MarkerTrack.empty(len(opening), fps)
    tr.xy[:] = 100.0
    tr.xy[:, MARKERS.index("top"), 1] = 100.0
    tr.xy[:, MARKERS.index("bottom"), 1] = 100.0 + opening
    tr.xy[:, MARKERS.index("left"), 0] = 60.0
    tr.xy[:, MARKERS.index("right"), 0] = 140.0
    return tr


def _closing_track():
    """Lips open 12 px, closed (1 px) over frames 13–15 (0.52–0.60 s), at 25 fps."""
    a = np.full(30, 12.0)
    a[13:16] = 1.0
    return _track(a)


def test_closures_are_found_between_frames_and_rest_closure_has_no_onset():
    t, a = mouth_opening(_closing_track())
    (on, off), = closures(t, a)
    assert 0.48 < on < 0.52 and 0.60 < off < 0.64
    rest = np.r_[np.full(5, 1.0), np.full(20, 12.0)]
    assert closures(*mouth_opening(_track(rest))) == [(None, pytest.approx(0.17, abs=0.02))]


def test_a_shifted_bilabial_boundary_is_flagged_and_the_snap_fixes_it():
    tr = _closing_track()
    t, a = mouth_opening(tr)
    (on, off), = closures(t, a)
    good = Alignment([Interval(0, 0.3, "sil"), Interval(0.3, on, "a:"), Interval(on, off, "b"),
                      Interval(off, 1.2, "a:")], xmin=0.0, xmax=1.2)
    assert witness_flags(good, tr, 25.0) == []
    shifted = Alignment([Interval(0, 0.3, "sil"), Interval(0.3, on + 0.07, "a:"),
                         Interval(on + 0.07, off, "b"), Interval(off, 1.2, "a:")],
                        words=[Interval(0.3, on + 0.07, "ah"), Interval(on + 0.07, 1.2, "ba")],
                        xmin=0.0, xmax=1.2)
    (flag,) = witness_flags(shifted, tr, 25.0)
    assert flag.phone == 2 and flag.edge == "start"
    assert flag.video_time == pytest.approx(on, abs=1e-6) and flag.offset == pytest.approx(0.07)
    fixed = snap_to_video(shifted, [flag])
    assert fixed.phones[2].start == pytest.approx(on, abs=1e-6)
    assert fixed.phones[1].end == fixed.phones[2].start == fixed.words[1].start
    assert shifted.phones[2].start == pytest.approx(on + 0.07)      # the input is not changed
    never_closed = Alignment([Interval(0, 0.2, "sil"), Interval(0.2, 0.3, "m"),
                              Interval(0.3, 1.2, "a:")], xmin=0.0, xmax=1.2)
    (f2,) = witness_flags(never_closed, tr, 25.0)
    assert f2.video_time is None and "no lip closure" in f2.reason


def test_on_vtl_a_shifted_bilabial_is_flagged_and_snapped_back():
    """Exact markers (25 fps): move a true /b/ onset 80 ms late; the witness puts it back."""
    from core.tracking.csvio import read_track_csv
    folder = shared_path("corpus", "vtl-speaker-a")
    fps = float(json.loads((folder / "corpus.json").read_text())["fps"])
    ref = read_alignment(folder / "A_s1_0000.TextGrid")
    track = read_track_csv(folder / "A_s1_0000.markers.csv", fps)
    assert witness_flags(ref, track, fps) == []         # the truth agrees with the lips
    i = next(k for k, p in enumerate(ref.phones) if p.label == "b" and k > 1)
    true = ref.phones[i].start
    from core.alignment.edit import move_linked
    shifted, _ = move_linked(ref, "phones", true, true + 0.08)
    flags = [f for f in witness_flags(shifted, track, fps) if f.phone == i and f.edge == "start"]
    assert flags and flags[0].video_time is not None
    fixed = snap_to_video(shifted, flags)
    assert abs(fixed.phones[i].start - true) < 0.02


def test_a_closure_shared_by_two_labials_witnesses_only_its_own_edges():
    """/a: b V m a:/ where the short vowel does not reopen the lips: one closure of the video
    spans /b V m/; its onset is /b/'s and its release /m/'s, so /m/'s start (and /b/'s end)
    are not compared with them, however the aligner placed them."""
    a = np.full(40, 12.0)
    a[10:20] = 1.0
    a[14:16] = 2.5                   # the short vowel: the lips part a little, below closure
    tr = _track(a)
    (on, off), = closures(*mouth_opening(tr))
    al = Alignment([Interval(0, on, "a:"), Interval(on, 0.55, "b"), Interval(0.55, 0.6, "V"),
                    Interval(0.6, off, "m"), Interval(off, 1.6, "a:")], xmin=0.0, xmax=1.6)
    assert witness_flags(al, tr, 25.0) == []
    labiodental = Alignment([Interval(0, on, "a:"), Interval(on, 0.55, "f"),
                             Interval(0.55, 0.6, "{"), Interval(0.6, off, "m"),
                             Interval(off, 1.6, "a:")], xmin=0.0, xmax=1.6)
    assert witness_flags(labiodental, tr, 25.0) == []


def test_a_closure_between_frames_is_not_called_missing():
    """A 30 ms /m/ at 25 fps: the frames catch the lips only half closed (no sample below the
    closure threshold), so the video cannot say there was no closure: no flag."""
    a = np.full(40, 12.0)
    a[20:23] = 1.0                   # a real closure elsewhere gives the range
    a[9] = 5.0                       # the undersampled one: half way down in one frame
    tr = _track(a)
    al = Alignment([Interval(0, 0.34, "a:"), Interval(0.34, 0.38, "m"),
                    Interval(0.38, 1.6, "a:")], xmin=0.0, xmax=1.6)
    assert not [f for f in witness_flags(al, tr, 25.0) if f.phone == 1]


def test_an_onset_off_by_frames_is_suggested_up_to_three_and_an_end_is_only_flagged():
    tr = _closing_track()
    (on, off), = closures(*mouth_opening(tr))

    def shifted(d):
        return Alignment([Interval(0, 0.2, "sil"), Interval(0.2, on + d, "a:"),
                          Interval(on + d, off, "m"), Interval(off, 1.2, "a:")],
                         xmin=0.0, xmax=1.2)
    for d in (-0.1, 0.1):                               # 2.5 frames early or late
        (f,) = witness_flags(shifted(d), tr, 25.0)
        assert f.edge == "start" and f.video_time == pytest.approx(on, abs=1e-6)
    (far,) = witness_flags(shifted(-0.2), tr, 25.0)     # 5 frames: check it, no suggestion
    assert far.edge == "start" and far.video_time is None and "check" in far.reason
    assert witness_flags(shifted(0.03), tr, 25.0) == []  # within a frame: agrees
    late_end = Alignment([Interval(0, 0.2, "sil"), Interval(0.2, on, "a:"),
                          Interval(on, off + 0.1, "m"), Interval(off + 0.1, 1.2, "a:")],
                         xmin=0.0, xmax=1.2)
    (f,) = witness_flags(late_end, tr, 25.0)
    assert f.edge == "end" and f.video_time is None     # the release is a flag, not a fix
