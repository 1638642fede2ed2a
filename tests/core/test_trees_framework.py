"""Tree growth on hand-made answer matrices: splits chosen, stopping, forced tiers, ties."""
from __future__ import annotations

import numpy as np
import pytest

from core.errors import BadInput
from core.trees.framework import ALGORITHMS, TreeParams, choose, grow

NO_FORCED: tuple[int, ...] = ()


def leaves(tree):
    return [n for n in tree.nodes if n.is_leaf]


def perfect_split_data(seed: int = 0):
    """40 members; question 3 separates two trajectory shapes, the others are noise."""
    rng = np.random.default_rng(seed)
    n, q = 40, 8
    A = rng.random((n, q)) < 0.5
    A[:, 3] = np.arange(n) % 2 == 0
    shape = np.linspace(0, 1, 10)
    P = np.where(A[:, 3:4], 5.0 + shape, -5.0 - shape) + 0.01 * rng.normal(size=(n, 10))
    return P, A


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_perfect_attribute_split_is_chosen_by_every_criterion(algorithm):
    P, A = perfect_split_data()
    t = grow(P, A, algorithm, TreeParams(min_occupancy=3, min_improvement=0.01),
             np.arange(A.shape[1]), NO_FORCED)
    root = t.nodes[0]
    assert root.question == 3 and not root.forced
    # parent: ±(5 + shape) around 0 → D = 5.5; each child is its shape plus 0.01 noise → D ≈ 0.008
    assert t.root_deviation == pytest.approx(5.5, abs=0.01)
    assert root.delta_d == pytest.approx(5.5 - 0.008, abs=0.01)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_min_occupancy_holds_in_every_leaf(algorithm):
    rng = np.random.default_rng(1)
    A = rng.random((300, 30)) < rng.random(30)
    P = (A[:, :10] @ rng.normal(size=(10, 10))) + rng.normal(size=(300, 10))
    for m in (1, 4, 13):
        t = grow(P, A, algorithm, TreeParams(min_occupancy=m, min_improvement=0.0),
                 np.arange(30), (0, 1, 2))
        assert len(leaves(t)) > 3
        assert min(len(n.members) for n in leaves(t)) >= m
        assert sum(len(n.members) for n in leaves(t)) == 300
        # every split's children partition their parent
        for n in t.nodes:
            if not n.is_leaf:
                kids = np.concatenate([t.nodes[n.yes].members, t.nodes[n.no].members])
                assert sorted(kids) == list(n.members)


def forced_data():
    """Columns 0, 1, 2 are the forced tiers; column 3 is by far the best greedy split."""
    rng = np.random.default_rng(2)
    n = 64
    A = np.zeros((n, 5), dtype=bool)
    A[:, 0] = np.arange(n) % 2 == 0
    A[:, 1] = (np.arange(n) // 2) % 2 == 0
    A[:, 2] = (np.arange(n) // 4) % 2 == 0
    A[:, 3] = np.arange(n) < n // 2
    A[:, 4] = rng.random(n) < 0.5
    P = np.where(A[:, 3:4], 3.0, -3.0) + 0.1 * rng.normal(size=(n, 10))
    return P, A


def test_forced_tiers_come_first_and_ignore_min_improvement():
    P, A = forced_data()
    # an unreachable improvement threshold: only the forced splits may happen
    t = grow(P, A, "md-cart", TreeParams(min_occupancy=2, min_improvement=10.0),
             np.arange(5), (0, 1, 2))
    root = t.nodes[0]
    assert root.question == 0 and root.forced
    tier2 = [t.nodes[root.yes], t.nodes[root.no]]
    assert all(n.question == 1 and n.forced for n in tier2)
    tier3 = [t.nodes[c] for n in tier2 for c in (n.yes, n.no)]
    assert all(n.question == 2 and n.forced for n in tier3)
    assert all(t.nodes[c].is_leaf for n in tier3 for c in (n.yes, n.no))
    assert len(leaves(t)) == 8
    # without a threshold the greedy splits follow on column 3
    t = grow(P, A, "md-cart", TreeParams(min_occupancy=2, min_improvement=0.01),
             np.arange(5), (0, 1, 2))
    tier4 = [n for n in t.nodes if not n.forced and not n.is_leaf]
    assert tier4 and tier4[0].question == 3


def test_skipped_forced_tier_tries_the_next_at_the_same_node():
    P, A = forced_data()
    A[:, 0] = False
    A[:3, 0] = True                  # centre-vowel split would leave a child of 3 < 4
    t = grow(P, A, "ss-cart", TreeParams(min_occupancy=4, min_improvement=10.0),
             np.arange(5), (0, 1, 2))
    root = t.nodes[0]
    assert root.question == 1 and root.forced          # tier 1 skipped, tier 2 taken here
    for c in (root.yes, root.no):
        assert t.nodes[c].question == 2 and t.nodes[c].forced   # then tier 3, never tier 1 again
        for g in (t.nodes[c].yes, t.nodes[c].no):
            assert t.nodes[g].is_leaf
    # all forced questions too unbalanced: greedy starts at the root
    A[:, 1] = A[:, 2] = A[:, 0]
    t = grow(P, A, "ss-cart", TreeParams(min_occupancy=4, min_improvement=0.01),
             np.arange(5), (0, 1, 2))
    assert t.nodes[0].question == 3 and not t.nodes[0].forced


def test_no_fallback_to_the_second_best_question():
    # column 0 separates two spreads with equal means (big likelihood gain, ΔD = 0);
    # column 1 shifts the mean a little (positive ΔD, smaller likelihood gain)
    rng = np.random.default_rng(4)
    n = 200
    A = np.zeros((n, 2), dtype=bool)
    A[:, 0] = np.arange(n) < n // 2
    A[:, 1] = np.arange(n) % 2 == 0
    base = rng.normal(size=(n // 2, 10))
    base -= base.mean(axis=0)
    P = np.concatenate([base * 0.1, base * 3.0])
    P[A[:, 1]] += 0.5
    params = TreeParams(min_occupancy=5, min_improvement=0.005)
    ss = grow(P, A, "ss-cart", params, np.arange(2), NO_FORCED)
    md = grow(P, A, "md-cart", params, np.arange(2), NO_FORCED)
    assert md.nodes[0].question == 1 and md.nodes[0].delta_d >= md.threshold
    assert len(ss.nodes) == 1                           # best by likelihood fails ΔD: a leaf
    from core.trees.criteria import delta_d, loglik_gain
    gains = loglik_gain(P, A, 0.1 * P.var(axis=0).mean())
    assert gains[0] > gains[1] > 0
    assert delta_d(P, A[:, :1])[0] < ss.threshold


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_ties_go_to_the_priority_list(algorithm):
    P, A = perfect_split_data()
    A = np.concatenate([A, ~A[:, 3:4]], axis=1)         # column 8: the same split, negated
    for rank, want in ((np.arange(9), 3), (np.array([0, 1, 2, 8, 4, 5, 6, 7, 3]), 8)):
        t = grow(P, A, algorithm, TreeParams(min_occupancy=3), rank, NO_FORCED)
        assert t.nodes[0].question == want


def test_choose_uses_relative_tolerance():
    rank = np.array([2, 0, 1])
    s = np.array([1.0, 1.0 - 1e-12, 0.5])
    assert choose(s, 1.0, rank) == 1                    # within 1e-9: tied, priority decides
    s = np.array([1.0, 1.0 - 1e-6, 0.5])
    assert choose(s, 1.0, rank) == 0                    # a real difference wins
    s = np.array([0.0, 1e-20, -1.0])
    assert choose(s, 1.0, rank) == 1                    # noise around 0 is a tie too


def test_symmetric_splits_are_ties():
    # mirror-image data: questions 0 and 1 split off the two ends, equal ΔD by symmetry
    x = np.array([-10.0, -9.0, -1.0, 0.0, 1.0, 9.0, 10.0])
    P = np.repeat(x[:, None], 10, axis=1)
    A = np.stack([x < -5, x > 5], axis=1)
    for rank, want in (([0, 1], 0), ([1, 0], 1)):
        t = grow(P, A, "md-cart", TreeParams(min_occupancy=2, min_improvement=0.0),
                 np.array(rank), NO_FORCED)
        assert t.nodes[0].question == want


def test_singular_covariance_tree_still_grows():
    # every trajectory is constant over its 10 points: rank-1 covariance, and eps_rel = 0
    A = np.zeros((12, 2), dtype=bool)
    A[:6, 0] = True
    A[::2, 1] = True
    P = np.repeat(np.where(A[:, 0], 2.0, -2.0)[:, None], 10, axis=1)
    P[:, :] += np.arange(12)[:, None] * 0.01
    t = grow(P, A, "ss-cart", TreeParams(min_occupancy=2, min_improvement=0.0, eps_rel=0.0),
             np.arange(2), NO_FORCED)
    assert t.nodes[0].question == 0
    assert all(np.isfinite(n.mean).all() for n in t.nodes)
    # constant data: no variance at all, still no crash, and no split improves ΔD
    t = grow(np.ones((12, 10)), A, "ss-cart", TreeParams(min_occupancy=2, min_improvement=0.01),
             np.arange(2), NO_FORCED)
    assert len(t.nodes) == 1


def test_no_split_possible_gives_one_leaf():
    P, A = perfect_split_data()
    t = grow(P, A, "km-cart", TreeParams(min_occupancy=21), np.arange(8), (0, 1, 2))
    assert len(t.nodes) == 1 and len(t.nodes[0].members) == 40
    np.testing.assert_allclose(t.nodes[0].mean, P.mean(axis=0))
    np.testing.assert_allclose(t.nodes[0].std, P.std(axis=0))


def test_grow_is_deterministic():
    rng = np.random.default_rng(7)
    A = rng.random((250, 40)) < 0.3
    P = A[:, :10] @ rng.normal(size=(10, 10)) + rng.normal(size=(250, 10))
    for alg in ALGORITHMS:
        a = grow(P, A, alg, TreeParams(2, 0.001), np.arange(40), (0, 1, 2))
        b = grow(P, A, alg, TreeParams(2, 0.001), np.arange(40), (0, 1, 2))
        assert [(n.question, len(n.members)) for n in a.nodes] == \
               [(n.question, len(n.members)) for n in b.nodes]


@pytest.mark.parametrize("bad", [dict(min_occupancy=0), dict(min_occupancy=2.5),
                                 dict(min_improvement=-0.1), dict(eps_rel=float("nan"))])
def test_bad_params_are_rejected(bad):
    with pytest.raises(BadInput):
        TreeParams(**bad).validate()
