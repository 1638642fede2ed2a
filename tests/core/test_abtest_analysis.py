"""The A/B analysis against a hand computation on a known responses file."""
from __future__ import annotations

import math

import numpy as np
import pytest

from core.abtest import (analyse_responses, bradley_terry, read_responses, read_trials,
                         sign_test, table_text, wilson_interval)
from core.errors import BadInput

TRIALS = """trial,left,right,sentence
t1,original,md,s
t2,md,km,s
t3,km,original,s
t4,md,original,s
t5,km,md,s
t6,original,km,s
"""
# original vs md: r1 picks original twice, r2 none twice, r3 md then none   -> 2 : 1, none 3
# md vs km:       r1 left twice (md, km), r2 md then none, r3 none twice     -> 2 : 1, none 3
# original vs km: r1 and r2 original twice, r3 km then none (a left first,
#                 superseded by none)                                         -> 4 : 1, none 1
RESPONSES = """rater,trial,choice
r1,t1,left
r1,t4,right
r1,t2,left
r1,t5,left
r1,t3,right
r1,t6,left
r2,t1,none
r2,t4,none
r2,t2,left
r2,t5,none
r2,t3,right
r2,t6,left
r3,t1,right
r3,t4,none
r3,t2,none
r3,t5,none
r3,t3,left
r3,t6,left
r3,t6,none
"""
CONDS = ["original", "md", "km"]


@pytest.fixture
def known(tmp_path):
    (tmp_path / "trials.csv").write_text(TRIALS)
    (tmp_path / "responses.csv").write_text(RESPONSES)
    design = read_trials(tmp_path / "trials.csv")
    resp = read_responses(tmp_path / "responses.csv", design, {"r1": 0, "r2": 1, "r3": 2})
    return analyse_responses(design, resp, CONDS)


def hand_wilson(k, n, z=1.959963984540054):
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return centre - half, centre + half


def test_wilson_and_sign_test_match_hand_values():
    lo, hi = wilson_interval(7, 10)
    assert lo == pytest.approx(0.39678, abs=1e-5) and hi == pytest.approx(0.89221, abs=1e-5)
    from scipy.stats import binomtest
    ci = binomtest(7, 10).proportion_ci(method="wilson")
    assert (lo, hi) == pytest.approx((ci.low, ci.high))
    assert sign_test(7, 10) == pytest.approx(2 * (120 + 45 + 10 + 1) / 1024)   # 0.34375
    assert sign_test(4, 5) == pytest.approx(2 * (5 + 1) / 32)
    assert sign_test(5, 10) == pytest.approx(1.0)
    assert wilson_interval(0, 0) is None and sign_test(0, 0) is None
    lo, hi = wilson_interval(0, 4)
    assert lo == 0.0 and 0.0 < hi < 1.0


def test_pairs_fold_both_orders(known):
    by = {(p.a, p.b): p for p in known.pairs}
    assert set(by) == {("original", "md"), ("original", "km"), ("md", "km")}
    om, ok, mk = by[("original", "md")], by[("original", "km")], by[("md", "km")]
    assert (om.wins_a, om.wins_b, om.none) == (2, 1, 3)
    assert (mk.wins_a, mk.wins_b, mk.none) == (2, 1, 3)
    assert (ok.wins_a, ok.wins_b, ok.none) == (4, 1, 1)
    assert ok.share_a == pytest.approx(0.8)
    assert ok.ci_a == pytest.approx(hand_wilson(4, 5))
    assert ok.ci_a == pytest.approx((0.3755, 0.9638), abs=1e-4)
    assert ok.p_value == pytest.approx(0.375)
    assert om.p_value == pytest.approx(1.0)
    assert ok.pct("none") == pytest.approx(100 / 6)
    d = ok.as_dict()
    assert d["none_share"] == pytest.approx(1 / 6) and d["decided"] == 5
    # original was left in t6 (two original wins, one superseded-then-none) and right in t3
    assert ok.a_left == {"a": 2, "b": 0, "none": 1}
    assert known.n_answers == 18 and known.n_superseded == 1


def test_bradley_terry_recovers_a_consistent_case(known):
    # wins 2:1, 2:1 and 4:1 are exactly what strengths 4 : 2 : 1 predict, so they are the ML fit
    bt = known.bt
    assert bt is not None and bt.converged and not bt.regularised
    assert bt.strength == pytest.approx([4 / 7, 2 / 7, 1 / 7], abs=1e-8)
    assert bt.ranking == ["original", "md", "km"]


def test_bradley_terry_score_equations_and_regularisation():
    wins = np.array([[0, 3, 1], [2, 0, 4], [5, 1, 0]], dtype=float)
    bt = bradley_terry(["a", "b", "c"], wins)
    p = np.array(bt.strength)
    n = wins + wins.T
    expected = (n * p[:, None] / (p[:, None] + p[None, :])).sum(axis=1)
    assert expected == pytest.approx(wins.sum(axis=1), abs=1e-8)   # ML: wins = expected wins
    # a never loses: no ML estimate; regularised, still ranked first
    bt = bradley_terry(["a", "b", "c"], np.array([[0, 3, 2], [0, 0, 1], [0, 1, 0]], float))
    assert bt.regularised and bt.ranking[0] == "a"
    # c never compared: nothing to rank
    assert bradley_terry(["a", "b", "c"], np.array([[0, 1, 0], [1, 0, 0], [0, 0, 0]], float)) is None


def test_rater_consistency(known):
    r = {s.rater: s for s in known.raters}
    assert (r["r1"].left, r["r1"].right, r["r1"].none) == (4, 2, 0)
    assert (r["r1"].mirrored, r["r1"].same_condition, r["r1"].same_side) == (3, 2, 1)
    assert r["r1"].agreement == pytest.approx(2 / 3)
    assert (r["r2"].same_condition, r["r2"].both_none, r["r2"].one_none) == (1, 1, 1)
    assert r["r2"].agreement == pytest.approx(2 / 3)
    assert (r["r3"].both_none, r["r3"].one_none, r["r3"].none) == (1, 2, 4)
    assert r["r3"].agreement == pytest.approx(1 / 3)
    assert r["r1"].as_dict()["left_share"] == pytest.approx(4 / 6)


def test_table_and_json(known):
    text = table_text(known)
    assert "original vs km" in text and "80.0 [ 37.6,  96.4]" in text and "0.375" in text
    assert "1. original" in text
    d = known.as_dict()
    assert d["n_raters"] == 3 and d["bradley_terry"]["ranking"][0] == "original"
    import json
    json.dumps(d, allow_nan=False)


@pytest.mark.parametrize("suffix,magic", [(".png", b"\x89PNG"), (".svg", b"<?xml"),
                                          (".pdf", b"%PDF")])
def test_figure_by_suffix(known, tmp_path, suffix, magic):
    from core.abtest.figure import write_figure
    out = write_figure(known, tmp_path / f"fig{suffix}")
    assert out.read_bytes()[:5].startswith(magic)
    with pytest.raises(BadInput, match="format"):
        write_figure(known, tmp_path / "fig.gif")


def test_two_conditions_have_no_ranking(tmp_path):
    (tmp_path / "trials.csv").write_text("trial,left,right,sentence\nt1,a,b,s\nt2,b,a,s\n")
    (tmp_path / "r.csv").write_text("rater,trial,choice\nx,t1,left\nx,t2,left\n")
    design = read_trials(tmp_path / "trials.csv")
    an = analyse_responses(design, read_responses(tmp_path / "r.csv", design))
    assert an.bt is None
    assert an.raters[0].same_side == 1 and an.raters[0].agreement == 0.0
    assert an.pairs[0].wins_a == 1 and an.pairs[0].wins_b == 1
