"""The batched (one wave of small nodes at a time) tree growth gives bit-identical numbers."""
from __future__ import annotations

import numpy as np
import pytest

from core.trees import framework
from core.trees.criteria import (CRITERIA, GaussianStats, NodeData, delta_d, delta_d_many,
                                 deviation, information_gain, kmeans2)
from core.trees.framework import ALGORITHMS, TreeParams, _canonical_partitions, grow


def data(seed=0, n=300, q=60):
    rng = np.random.default_rng(seed)
    A = rng.random((n, q)) < 0.3
    P = A[:, :10] @ rng.normal(size=(10, 10)) + rng.normal(size=(n, 10)) + 150.0
    return P, A


def nodes_and_masks(P, A, rng, count=40):
    out = []
    for _ in range(count):
        n = int(rng.integers(2, 70))
        idx = np.sort(rng.choice(len(P), n, replace=False))
        M = A[idx][:, rng.choice(A.shape[1], int(rng.integers(1, 12)), replace=False)]
        M[0], M[-1] = True, False                       # no empty child
        out.append((NodeData(P, idx), M))
    return out


def test_node_statistics_are_the_plain_numpy_ones():
    P, _ = data()
    for idx in (np.array([7]), np.array([3, 9]), np.arange(0, 300, 7)):
        nd = NodeData(P, idx)
        X = P[idx]
        assert np.array_equal(nd.mean, X.mean(axis=0))
        assert np.array_equal(nd.std(), X.std(axis=0))
        assert nd.deviation == deviation(X)


def test_batched_scores_equal_one_call_per_node():
    P, A = data(1)
    rng = np.random.default_rng(2)
    pairs = nodes_and_masks(P, A, rng)
    nds, Ms = [p[0] for p in pairs], [p[1] for p in pairs]
    for got, (nd, M) in zip(delta_d_many(nds, Ms), pairs):
        assert np.array_equal(got, delta_d(nd.X, M))
    stats = GaussianStats(P, 0.3, 0.3)
    gains, scales = stats.gain_many([nd.idx for nd in nds], Ms)
    for g, s, (nd, M) in zip(gains, scales, pairs):
        want, scale = stats.gain(nd.idx, M)
        assert np.array_equal(g, want) and float(s) == scale
    km = CRITERIA["km-cart"](P, 0.0, 1e-12)
    for sc, (nd, M) in zip(km.score_many(nds, Ms), pairs):
        assert np.array_equal(sc.values, information_gain(kmeans2(nd.X), M))


def test_canonical_partitions_match_numpy_unique():
    rng = np.random.default_rng(3)
    for n in (2, 3, 8, 9, 64, 65, 130):
        M = rng.random((n, 40)) < 0.5
        M[:, 5] = ~M[:, 2]                               # a complement: same partition
        M[:, 7] = M[:, 2]
        first, inverse = _canonical_partitions(M)
        canon = np.packbits(M ^ M[0:1], axis=0).T.copy()
        view = canon.view(np.dtype((np.void, canon.shape[1])))[:, 0]
        _, f2, i2 = np.unique(view, return_index=True, return_inverse=True)
        assert np.array_equal(first, f2) and np.array_equal(inverse, i2.reshape(-1))
        assert inverse[2] == inverse[5] == inverse[7]


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_wave_batching_changes_no_number(algorithm, monkeypatch):
    P, A = data(4, n=400, q=50)
    params = TreeParams(1, 0.0)
    batched = grow(P, A, algorithm, params, np.arange(50), (0, 1, 2))
    monkeypatch.setattr(framework, "BATCH_MAX_N", 0)     # every node on its own
    single = grow(P, A, algorithm, params, np.arange(50), (0, 1, 2))
    assert len(batched.nodes) == len(single.nodes) > 100
    for a, b in zip(batched.nodes, single.nodes):
        assert (a.question, a.yes, a.no, a.forced) == (b.question, b.yes, b.no, b.forced)
        assert a.delta_d == b.delta_d and a.score == b.score
        assert np.array_equal(a.members, b.members) and np.array_equal(a.mean, b.mean)
        assert (a.std is None) == (b.std is None)
        if a.std is not None:
            assert np.array_equal(a.std, b.std)
