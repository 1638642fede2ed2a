"""Property tests (hypothesis) for the triviseme segmentation of core.visemes (METHOD §3)."""
from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from core.model import N_POINTS, SILENCE, FeatureTrack, Interval
from core.visemes import BuildReport, segment_utterance, triphones

FPS = 25.0
LABELS = ["sil", "p", "a", "m", "i:", "s", "t", "u:"]

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@st.composite
def utterances(draw, min_phones=1, max_phones=25):
    """Phones whose boundaries fall on frame instants, and a track that covers them all."""
    n = draw(st.integers(min_phones, max_phones))
    frames = draw(st.lists(st.integers(1, 8), min_size=n, max_size=n))
    labels = draw(st.lists(st.sampled_from(LABELS), min_size=n, max_size=n))
    lead = draw(st.integers(0, 3))
    edges = np.concatenate([[0], np.cumsum(frames)]) + lead
    phones = [Interval(float(edges[i] / FPS), float(edges[i + 1] / FPS), labels[i]) for i in range(n)]
    n_frames = int(edges[-1]) + draw(st.integers(1, 3))
    n_ch = draw(st.integers(1, 4))
    seed = draw(st.integers(0, 2**31 - 1))
    values = np.random.default_rng(seed).normal(0.0, 10.0, size=(n_frames, n_ch))
    track = FeatureTrack(tuple(f"c{i}" for i in range(n_ch)), np.arange(n_frames) / FPS, values)
    return phones, track


def _inside(seg_start: float, seg_end: float, p: Interval) -> bool:
    return seg_start <= p.start and p.end <= seg_end


@SETTINGS
@given(utterances(min_phones=3))
def test_every_interior_phone_lies_in_exactly_three_segments(utt):
    phones, _ = utt
    segs = [tp.times for tp in triphones(phones)]
    for i in range(1, len(phones) - 1):
        holders = [k for k, (s, _, _, e) in enumerate(segs) if _inside(s, e, phones[i])]
        assert holders == [i - 1, i, i + 1]


@SETTINGS
@given(utterances())
def test_segment_count_equals_phone_count(utt):
    phones, track = utt
    assert len(triphones(phones)) == len(phones)
    report = BuildReport()
    items = segment_utterance("u", phones, track, report, fps=FPS)
    assert len(items) == len(phones)
    assert report.skipped_missing_data == 0 and report.skipped_past_end == 0
    assert [t.index for t in items] == list(range(len(phones)))
    # the edge neighbours are zero-length silences
    assert items[0].left == SILENCE and items[0].times[0] == items[0].times[1]
    assert items[-1].right == SILENCE and items[-1].times[2] == items[-1].times[3]
    for t in items:
        assert t.traj.shape == (track.values.shape[1], N_POINTS)


@SETTINGS
@given(utterances())
def test_resampled_points_start_and_end_at_the_track_values_at_the_edges(utt):
    phones, track = utt
    items = segment_utterance("u", phones, track, BuildReport(), fps=FPS)
    for t in items:
        start, end = t.times[0], t.times[3]
        i0 = int(round(start * FPS))
        i1 = int(round(end * FPS))
        # edges fall on frame instants: the first and last points are those samples exactly
        np.testing.assert_allclose(t.traj[:, 0], track.values[i0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(t.traj[:, -1], track.values[i1], rtol=0, atol=1e-9)
        # and the points in between are evenly spaced instants, linearly interpolated
        inst = np.linspace(start, end, N_POINTS)
        for c in range(track.values.shape[1]):
            np.testing.assert_allclose(t.traj[c], np.interp(inst, track.times, track.values[:, c]),
                                       atol=1e-9)


@SETTINGS
@given(utterances(min_phones=3), st.floats(0.0, 1.0))
def test_edges_between_frames_are_interpolated(utt, a):
    phones, track = utt
    # move every boundary off the frame grid, keeping the order
    shifted = []
    for p in phones:
        shifted.append(Interval(p.start + 0.3 * a / FPS, p.end + 0.3 * a / FPS, p.label))
    items = segment_utterance("u", shifted, track, BuildReport(), fps=FPS)
    for t in items:
        for c in range(track.values.shape[1]):
            col = track.values[:, c]
            assert abs(t.traj[c, 0] - np.interp(t.times[0], track.times, col)) < 1e-9
            assert abs(t.traj[c, -1] - np.interp(t.times[3], track.times, col)) < 1e-9


@SETTINGS
@given(utterances(min_phones=2), st.data())
def test_segments_touching_nan_are_left_out_and_counted(utt, data):
    phones, track = utt
    f = data.draw(st.integers(0, len(track.times) - 1))
    track.values[f, 0] = np.nan
    report = BuildReport()
    items = segment_utterance("u", phones, track, report, fps=FPS)
    assert len(items) + report.skipped_missing_data + report.skipped_past_end == len(phones)
    kept = {t.index for t in items}
    tf = track.times[f]
    for tp in triphones(phones):
        if tp.times[0] <= tf <= tp.times[3]:
            assert tp.index not in kept      # never filled in
    for t in items:
        assert np.isfinite(t.traj).all()
