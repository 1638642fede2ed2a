"""Calibration from hand alignments: fitting per-class shifts, shrinkage, applying safely."""
from __future__ import annotations

import numpy as np
import pytest

from core.alignment.calibrate import (MIN_PHONE_S, Calibration, ClassShift, apply_calibration,
                                      boundary_class, check_enough, fit_calibration)
from core.errors import BadInput
from core.model import Alignment, Interval, Tier

# sil | t a s a n a l a | sil: boundaries of every class but vowel-vowel
LABELS = ["sil", "t", "a", "s", "a", "n", "a", "l", "a", "a", "sil"]


def _alignment(labels=LABELS, dur=0.08, jitter=0.0, seed=0):
    rng = np.random.default_rng(seed)
    d = dur + rng.uniform(-jitter, jitter, len(labels))
    t = np.r_[0.0, np.cumsum(d)]
    phones = [Interval(float(t[i]), float(t[i + 1]), lab) for i, lab in enumerate(labels)]
    conf = Tier("phone-confidence", "interval", [(p.start, p.end, "0.90") for p in phones],
                0.0, float(t[-1]))
    words = [Interval(phones[0].start, phones[0].end, "sil"),
             Interval(phones[1].start, phones[5].start, "tasa"),
             Interval(phones[5].start, phones[-1].start, "nalaa"),
             Interval(phones[-1].start, phones[-1].end, "sil")]
    return Alignment(phones, words, 0.0, float(t[-1]), other_tiers=[conf])


def _shifted(al, shift_of_class):
    """A 'hand' alignment: al's boundaries moved by a per-class shift."""
    starts = [al.phones[0].start] + [
        p.start + shift_of_class[boundary_class(al.phones[i].label, p.label)]
        for i, p in enumerate(al.phones[1:])]
    ends = starts[1:] + [al.phones[-1].end]
    return Alignment([Interval(s, e, p.label) for s, e, p in zip(starts, ends, al.phones)], [],
                     al.xmin, al.xmax)


SHIFT = {"stop release": 0.004, "fricative onset": -0.012, "nasal": -0.008, "other": 0.002,
         "vowel-vowel": -0.003}


def test_classes_of_boundaries():
    assert boundary_class("t", "a") == "stop release"
    assert boundary_class("a", "s") == "fricative onset"
    assert boundary_class("a", "a") == "vowel-vowel"
    assert boundary_class("a", "n") == "nasal"
    assert boundary_class("sil", "a") == "other"


def test_fitting_recovers_a_known_per_class_shift():
    autos = [_alignment(jitter=0.02, seed=s) for s in range(8)]
    cal = fit_calibration([(_shifted(a, SHIFT), a) for a in autos], prior=0.0)
    assert cal.n_recordings == 8 and cal.n_boundaries == 8 * (len(LABELS) - 1)
    for c, v in SHIFT.items():
        assert cal.classes[c].shift_s == pytest.approx(v, abs=1e-9)
        assert cal.classes[c].n == 8 * sum(
            boundary_class(a, b) == c for a, b in zip(LABELS, LABELS[1:]))
    out = apply_calibration(autos[0], cal)
    hand = _shifted(autos[0], SHIFT)
    assert [p.start for p in out.phones] == pytest.approx([p.start for p in hand.phones],
                                                          abs=1e-6)


def test_few_examples_are_shrunk_toward_the_overall_shift_and_that_toward_zero():
    a = _alignment()
    shift = dict.fromkeys(SHIFT, 0.010)
    shift["vowel-vowel"] = -0.010                     # one example only
    cal = fit_calibration([(_shifted(a, shift), a)], prior=10.0)
    n = cal.overall.n
    assert cal.overall.median_s == pytest.approx(0.010)
    assert cal.overall.shift_s == pytest.approx(0.010 * n / (n + 10))
    vv = cal.classes["vowel-vowel"]
    assert vv.n == 1 and vv.median_s == pytest.approx(-0.010)
    assert vv.shift_s == pytest.approx((-0.010 + 10 * cal.overall.shift_s) / 11)
    assert vv.shift_s > 0                              # mostly the overall shift, not its own


def test_differences_beyond_the_cap_are_errors_not_a_convention():
    a = _alignment()
    far = dict.fromkeys(SHIFT, 0.004)
    far["fricative onset"] = 0.070
    cal = fit_calibration([(_shifted(a, far), a)], prior=0.0, max_abs_s=0.05)
    assert "fricative onset" not in cal.classes and cal.n_excluded == 1


def test_applying_keeps_tiers_contiguous_ordered_and_phones_above_the_minimum():
    a = _alignment(dur=0.05, jitter=0.03, seed=3)      # some phones already shorter than 30 ms
    big = Calibration(ClassShift(100, 0.0, 0.0),
                      {c: ClassShift(100, s, s) for c, s in
                       {"stop release": 0.2, "fricative onset": -0.2, "nasal": 0.2,
                        "other": -0.2}.items()})
    out = apply_calibration(a, big)
    assert [p.label for p in out.phones] == LABELS
    assert out.phones[0].start == a.phones[0].start and out.phones[-1].end == a.phones[-1].end
    for p, q in zip(out.phones, out.phones[1:]):
        assert p.end == q.start                       # contiguous
    for p, old in zip(out.phones, a.phones):
        assert p.end - p.start >= min(MIN_PHONE_S, old.end - old.start) - 1e-9
    words = out.words
    assert words[0].start == 0.0 and words[-1].end == a.xmax
    assert all(w.end == v.start for w, v in zip(words, words[1:]))
    assert words[1].end == out.phones[5].start         # words follow their phone boundaries
    conf = next(t for t in out.other_tiers if t.name == "phone-confidence").entries
    assert [(s, e) for s, e, _ in conf] == [(p.start, p.end) for p in out.phones]


def test_json_round_trip_and_bad_files(tmp_path):
    a = _alignment()
    cal = fit_calibration([(_shifted(a, SHIFT), a)] * 3, detail="manner", source="test")
    p = tmp_path / "cal.json"
    cal.save(p)
    back = Calibration.load(p)
    assert back.to_json() == cal.to_json()
    assert back.shift("sil", "t") == pytest.approx(cal.shift("sil", "t"), abs=1e-6)
    assert any("fricative onset" in line for line in back.describe())
    p.write_text('{"format": "something else"}')
    with pytest.raises(BadInput, match="not an alignment calibration"):
        Calibration.load(p)
    with pytest.raises(BadInput, match="not found"):
        Calibration.load(tmp_path / "none.json")


def test_too_few_recordings_or_boundaries_are_refused():
    check_enough(3, 30)
    with pytest.raises(BadInput, match="too few"):
        check_enough(2, 100)
    with pytest.raises(BadInput, match="too few"):
        check_enough(5, 29)


def test_subclasses_shrink_toward_their_class():
    a = _alignment()
    shift = dict.fromkeys(SHIFT, 0.006)
    cal = fit_calibration([(_shifted(a, shift), a)] * 2, prior=10.0, detail="manner")
    # two "other" boundaries of this alignment: silence → stop and approximant → vowel, ...
    c = cal.classes["other"]
    for key, v in cal.sub.items():
        cls = key.split("|")[0]
        assert v.shift_s == pytest.approx((v.n * v.median_s + 10 * cal.classes[cls].shift_s)
                                          / (v.n + 10))
    assert cal.shift("sil", "t") == cal.sub["other|silence→stop"].shift_s
    assert abs(cal.sub["other|silence→stop"].shift_s) < abs(c.median_s)
    phone = fit_calibration([(_shifted(a, shift), a)] * 2, prior=10.0, detail="phone")
    v = phone.sub["other|silence→stop|sil→t"]
    assert v.shift_s == pytest.approx((v.n * v.median_s + 10 * phone.sub["other|silence→stop"]
                                       .shift_s) / (v.n + 10))
    assert cal.describe(levels=0) == [ln for ln in cal.describe() if not ln.startswith("  ")]


def test_the_project_keeps_its_calibration(tmp_path):
    from core.store import Project
    a = _alignment()
    cal = fit_calibration([(_shifted(a, SHIFT), a)] * 3)
    with Project.create(tmp_path / "p.vlab") as p:
        assert p.alignment_calibration() is None
        p.set_alignment_calibration(cal.to_json())
    with Project.open(tmp_path / "p.vlab") as p:
        back = Calibration.from_json(p.alignment_calibration())
        assert back.to_json() == cal.to_json()
        p.set_alignment_calibration(None)
        assert p.alignment_calibration() is None
