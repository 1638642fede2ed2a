"""Pure tier edits: contiguity after every edit, clamping, linked word edges, snapping."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core.alignment import edit as ae
from core.errors import BadInput
from core.model import Alignment, Interval


def tier(*spec):
    """tier(0, "sil", .2, "a", .5, "b", 1.0) → contiguous intervals."""
    times, labels = spec[0::2], spec[1::2]
    return [Interval(times[i], times[i + 1], labels[i]) for i in range(len(labels))]


PH = tier(0.0, "sil", 0.2, "h", 0.3, "@", 0.45, "l", 0.6, "oU", 0.9, "sil", 1.0)


def labels(t):
    return [iv.label for iv in t]


def test_boundaries_and_lookup():
    assert ae.boundary_times(PH, 0.0, 1.0) == [0.2, 0.3, 0.45, 0.6, 0.9]
    assert ae.interval_at(PH, 0.35) == 2
    assert ae.interval_at(PH, 0.3) == 2          # on a boundary: the later interval
    assert ae.next_boundary(PH, 0.3, +1, 0, 1) == 0.45
    assert ae.next_boundary(PH, 0.3, -1, 0, 1) == 0.2
    assert ae.next_boundary(PH, 0.95, +1, 0, 1) is None
    assert ae.nearest_boundary(PH, 0.44, 0, 1) == 0.45
    assert ae.nearest_boundary(PH, 0.37, 0, 1, max_dist=0.01) is None


def test_move_boundary_keeps_neighbours_contiguous_and_clamps():
    new, t = ae.move_boundary(PH, 0.3, 0.33, 0.0, 1.0)
    assert t == pytest.approx(0.33)
    assert new[1].end == new[2].start == pytest.approx(0.33)
    assert ae.is_contiguous(new, 0.0, 1.0)
    assert PH[1].end == 0.3, "the input tier is not changed"
    # dragged past the next boundary: stops MIN_DURATION before it
    new, t = ae.move_boundary(PH, 0.3, 0.8, 0.0, 1.0)
    assert t == pytest.approx(0.45 - ae.MIN_DURATION)
    assert ae.is_contiguous(new, 0.0, 1.0) and all(iv.duration > 0 for iv in new)
    with pytest.raises(BadInput, match="no boundary"):
        ae.move_boundary(PH, 0.31, 0.32, 0.0, 1.0)


def test_move_linked_moves_the_word_edge_too():
    words = [Interval(0.2, 0.6, "hello"), Interval(0.6, 0.9, "oh")]   # gaps: 0-0.2, 0.9-1
    al = Alignment(phones=PH, words=words, xmin=0.0, xmax=1.0)
    out, t = ae.move_linked(al, "phones", 0.6, 0.62)
    assert out.phones[3].end == out.phones[4].start == pytest.approx(0.62)
    assert out.words[0].end == out.words[1].start == pytest.approx(0.62)
    out, t = ae.move_linked(al, "phones", 0.45, 0.5)           # not a word edge
    assert [w.end for w in out.words] == [0.6, 0.9]
    out, t = ae.move_linked(al, "words", 0.9, 0.95)            # word edge next to a gap
    assert out.words[1].end == pytest.approx(0.95) and out.phones[4].end == pytest.approx(0.95)


def test_split_and_merge_keep_the_tier_contiguous():
    s = ae.split(PH, 4, 0.75, right_label="")
    assert labels(s) == ["sil", "h", "@", "l", "oU", "", "sil"]
    assert ae.is_contiguous(s, 0.0, 1.0)
    assert s[4].end == s[5].start == 0.75
    m = ae.merge(s, 4, label="oU")
    assert [(iv.start, iv.end, iv.label) for iv in m] == [(iv.start, iv.end, iv.label) for iv in PH]
    with pytest.raises(BadInput, match="cannot split"):
        ae.split(PH, 1, 0.2)
    with pytest.raises(BadInput, match="last interval"):
        ae.merge(PH, len(PH) - 1)


def test_merge_labels_like_praat_without_pauses():
    assert ae.merge_labels("t", "S") == "tS"
    assert ae.merge_labels("sil", "a") == "a"
    assert ae.merge_labels("sil", "sil") == "sil"
    assert ae.merge_labels("", "") == ""


def test_insert_trims_and_delete_gives_time_to_neighbours():
    new, k = ae.insert(PH, 0.5, 0.55, "j", 0.0, 1.0)
    assert labels(new) == ["sil", "h", "@", "l", "j", "l", "oU", "sil"] and k == 4
    assert ae.is_contiguous(new, 0.0, 1.0)
    new, k = ae.insert(PH, 0.25, 0.65, "x", 0.0, 1.0)            # covers @ and l
    assert labels(new) == ["sil", "h", "x", "oU", "sil"] and ae.is_contiguous(new, 0, 1)
    d = ae.delete(PH, 2)                                          # "@" 0.3–0.45
    assert labels(d) == ["sil", "h", "l", "oU", "sil"]
    assert d[1].end == d[2].start == pytest.approx(0.375)
    d = ae.delete(PH, 2, give_to="left")
    assert d[1].end == 0.45 and ae.is_contiguous(d, 0, 1)
    d = ae.delete(PH, 0)                                          # first: the right one takes it
    assert d[0].start == 0.0 and d[0].label == "h"
    with pytest.raises(BadInput):
        ae.insert(PH, 0.5, 0.5, "j", 0.0, 1.0)


def test_relabel_strips():
    assert ae.relabel(PH, 2, " V ")[2].label == "V"


def test_snap_to_frames_and_frame_steps():
    assert ae.snap_to_frames(0.419, 25) == pytest.approx(0.4)
    assert ae.snap_to_frames(0.421, 25) == pytest.approx(0.44)
    assert ae.snap_to_frames(9.0, 25, n_frames=10) == pytest.approx(9 / 25)
    assert ae.step_frame(0.41, 25, +1) == pytest.approx(0.44)
    assert ae.step_frame(0.44, 25, +1) == pytest.approx(0.48)
    assert ae.step_frame(0.44, 25, -1) == pytest.approx(0.40)
    assert ae.step_frame(0.41, 25, -1) == pytest.approx(0.40)
    assert ae.snap(0.419, "off") == 0.419
    with pytest.raises(BadInput):
        ae.snap(0.4, "grid")


def test_snap_to_zero_crossing():
    sr = 16000
    t = np.arange(sr // 10) / sr
    x = np.sin(2 * np.pi * 100 * t + 0.3)             # crossings where 100 t + 0.3/2π is k/2
    z = ae.snap_to_zero_crossing(0.0213, x, sr)
    expect = (np.round((0.0213 * 200 + 0.3 / np.pi)) - 0.3 / np.pi) / 200
    assert z == pytest.approx(expect, abs=1 / sr)
    assert abs(np.sin(2 * np.pi * 100 * z + 0.3)) < 0.05
    assert ae.snap_to_zero_crossing(0.05, np.ones(sr), sr) == 0.05   # no crossing: unchanged


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.01, 0.2), min_size=2, max_size=8),
       st.lists(st.tuples(st.sampled_from(["move", "split", "merge", "delete", "insert"]),
                          st.floats(0, 1), st.floats(0, 1)), max_size=12))
def test_any_edit_sequence_keeps_the_phone_tier_contiguous(durs, edits):
    ends = np.cumsum(durs)
    xmax = float(ends[-1])
    t = [Interval(float(a), float(b), f"p{i}") for i, (a, b) in
         enumerate(zip(np.r_[0.0, ends[:-1]], ends))]
    for op, u, v in edits:
        try:
            if op == "move":
                b = ae.boundary_times(t, 0, xmax)
                if b:
                    t, _ = ae.move_boundary(t, b[int(u * (len(b) - 1))], v * xmax, 0, xmax)
            elif op == "split":
                k = int(u * (len(t) - 1))
                t = ae.split(t, k, t[k].start + v * t[k].duration, "x")
            elif op == "merge":
                t = ae.merge(t, int(u * (len(t) - 1)))
            elif op == "delete" and len(t) > 1:
                t = ae.delete(t, int(u * (len(t) - 1)))
            elif op == "insert":
                t, _ = ae.insert(t, u * xmax, v * xmax, "y", 0, xmax)
        except BadInput:
            pass
        assert ae.is_contiguous(t, 0.0, xmax), (op, t)
