"""The A/B design is balanced, counterbalanced across raters, and round-trips through trials.csv."""
from __future__ import annotations

from collections import Counter
from itertools import combinations

import pytest

from core.abtest import make_design, read_trials, write_trials
from core.errors import BadInput


@pytest.mark.parametrize("k,n_sent", [(2, 3), (3, 4), (3, 5), (4, 4), (5, 2)])
def test_every_pair_in_both_orders_and_sides_balanced(k, n_sent):
    conds = [f"c{i}" for i in range(k)]
    sents = [f"s{j}" for j in range(n_sent)]
    d = make_design(conds, sents, seed=7)
    assert len(d.trials) == n_sent * k * (k - 1)
    ordered = Counter((t.left, t.right) for t in d.trials)
    for a, b in combinations(conds, 2):
        assert ordered[(a, b)] == ordered[(b, a)] == n_sent          # both orders equally often
    per_sentence = Counter((t.left, t.right, t.sentence) for t in d.trials)
    assert set(per_sentence.values()) == {1}                         # once per order and sentence
    left = Counter(t.left for t in d.trials)
    right = Counter(t.right for t in d.trials)
    for c in conds:
        assert left[c] == right[c] == n_sent * (k - 1)               # each side equally often
    # the first half holds exactly one order of every (pair, sentence), the second its mirror
    h0, h1 = d.half(0), d.half(1)
    assert sorted(t.key for t in h0) == sorted(t.key for t in h1)
    assert len({t.key for t in h0}) == len(h0)


def test_first_half_sides_balanced_per_sentence_for_odd_k():
    d = make_design(["a", "b", "c"], ["s0", "s1", "s2", "s3"], seed=3)
    for s in d.sentences:
        lefts = Counter(t.left for t in d.half(0) if t.sentence == s)
        assert sorted(lefts.values()) == [1, 1, 1]                   # a regular tournament
    # over every two sentences each ordered pair appears once in the first half
    first = Counter((t.left, t.right) for t in d.half(0))
    assert set(first.values()) == {2}


@pytest.mark.parametrize("k,n_sent", [(3, 2), (2, 5), (4, 1), (2, 1)])
def test_rater_slots_counterbalance_order_and_position(k, n_sent):
    d = make_design([f"c{i}" for i in range(k)], [f"s{j}" for j in range(n_sent)], seed=11)
    L = d.half_length
    assert d.n_slots == 2 * L
    orders = [d.rater_order(k) for k in range(d.n_slots)]
    for order in orders:                                             # everyone sees every trial
        assert sorted(t.id for t in order) == sorted(t.id for t in d.trials)
    for slot in range(0, d.n_slots, 2):                              # which order comes first
        first_a = {t.key: (t.left, t.right) for t in orders[slot][:L]}
        first_b = {t.key: (t.left, t.right) for t in orders[slot + 1][:L]}
        assert first_a.keys() == first_b.keys()
        assert all(first_a[key] == first_b[key][::-1] for key in first_a)
    for t in d.trials:                                               # a Latin square of positions
        positions = [next(i for i, x in enumerate(o) if x.id == t.id) for o in orders]
        assert sorted(positions) == list(range(2 * L))
    assert orders[1] != orders[0] and (L == 1 or orders[2] != orders[0])
    assert [t.id for t in d.rater_order(d.n_slots)] == [t.id for t in orders[0]]   # wraps


def test_seeded_and_randomised():
    a = make_design(["a", "b", "c"], ["s0", "s1", "s2"], seed=1)
    b = make_design(["a", "b", "c"], ["s0", "s1", "s2"], seed=1)
    c = make_design(["a", "b", "c"], ["s0", "s1", "s2"], seed=2)
    assert a.trials == b.trials
    assert [(t.left, t.right, t.sentence) for t in a.trials] != \
        [(t.left, t.right, t.sentence) for t in c.trials]


def test_trials_csv_roundtrip_and_columns(tmp_path):
    d = make_design(["md-cart", "km-cart", "original"], ["A_1", "A_2"], seed=0)
    write_trials(d, tmp_path / "trials.csv")
    text = (tmp_path / "trials.csv").read_text()
    assert text.splitlines()[0] == "trial,left,right,sentence"
    assert read_trials(tmp_path / "trials.csv").trials == d.trials


def test_bad_designs():
    with pytest.raises(BadInput, match="at least two"):
        make_design(["a"], ["s"])
    with pytest.raises(BadInput, match="twice"):
        make_design(["a", "a"], ["s"])
    with pytest.raises(BadInput, match="not usable"):
        make_design(["a", "b,c"], ["s"])
    with pytest.raises(BadInput, match="sentence"):
        make_design(["a", "b"], [])


@pytest.mark.parametrize("text,match", [
    ("trial,left,right\nt1,a,b\n", "missing column"),
    ("trial,left,right,sentence\nt1,a,b,s\nt1,b,a,s\n", "row 3.*repeats row 2"),
    ("trial,left,right,sentence\nt1,a,a,s\nt2,a,a,s\n", "row 2.*same condition"),
    ("trial,left,right,sentence\nt1,a,b,s\nt2,b,a\n", "row 3.*field"),
    ("trial,left,right,sentence\nt1,a,b,s\nt2,b,\x00a,s\n", "binary"),
    ("", "empty"),
    ("trial,left,right,sentence\n", "no trials"),
])
def test_damaged_trials_file_names_the_row(tmp_path, text, match):
    p = tmp_path / "trials.csv"
    p.write_text(text)
    with pytest.raises(BadInput, match=match):
        read_trials(p)


def test_hand_made_trials_without_mirrored_halves(tmp_path):
    p = tmp_path / "trials.csv"
    p.write_text("trial,left,right,sentence\nt1,a,b,s\nt2,b,a,s\nt3,a,b,u\nt4,a,b,u\n")
    d = read_trials(p)                                   # read and rated, just not mirrored
    assert not d.mirrored
    with pytest.raises(BadInput, match="row 4.*no mirrored"):
        d.check(file=str(p))
    for k in range(4):
        assert sorted(t.id for t in d.rater_order(k)) == ["t1", "t2", "t3", "t4"]
    assert make_design(["a", "b"], ["s", "u"]).mirrored
