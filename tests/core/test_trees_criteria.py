"""Known-answer tests of the three split criteria against hand computation and naive loops."""
from __future__ import annotations

import math

import numpy as np
import pytest

from core.trees.criteria import (GaussianStats, delta_d, deviation, information_gain, kmeans2,
                                 loglik_gain)


def naive_D(X: np.ndarray) -> float:
    """METHOD: D(S) = (1/10) Σ_n (1/M) Σ_i |P[n,i] - μ[n]|, by plain loops."""
    M, d = X.shape
    total = 0.0
    for n in range(d):
        mu = sum(X[i, n] for i in range(M)) / M
        total += sum(abs(X[i, n] - mu) for i in range(M)) / M
    return total / d


def naive_delta_d(X: np.ndarray, mask: np.ndarray) -> float:
    yes, no = X[mask], X[~mask]
    n = len(X)
    return naive_D(X) - len(yes) / n * naive_D(yes) - len(no) / n * naive_D(no)


def test_delta_d_hand_computed():
    # one value per member, repeated over 10 points: [0, 2 | 10, 12]
    X = np.repeat(np.array([[0.0], [2.0], [10.0], [12.0]]), 10, axis=1)
    mask = np.array([[True, False], [True, True], [False, False], [False, True]])
    # D(parent) = mean |x - 6| = 5; split {0,2}|{10,12}: children D = 1, 1 → ΔD = 4
    # split {2,12}|{0,10}: children D = 5, 5 → ΔD = 0
    assert deviation(X) == pytest.approx(5.0)
    np.testing.assert_allclose(delta_d(X, mask), [4.0, 0.0], atol=1e-12)


def test_delta_d_can_be_negative_and_matches_naive_loop():
    rng = np.random.default_rng(3)
    X = rng.exponential(size=(40, 10)) * rng.normal(size=10) + 100.0
    M = rng.random((40, 25)) < 0.4
    M[0], M[1] = True, False                     # no empty child
    got = delta_d(X, M)
    want = [naive_delta_d(X, M[:, j]) for j in range(M.shape[1])]
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-12)
    # [0, 5 | 5, 5, 10]: D(parent) = 2, children 2.5 and 20/9 → ΔD = 2 - 0.4·2.5 - 0.6·20/9 = -1/3
    Y = np.repeat(np.array([[0.0], [5.0], [5.0], [5.0], [10.0]]), 10, axis=1)
    m = np.array([[True], [True], [False], [False], [False]])
    assert delta_d(Y, m)[0] == pytest.approx(-1.0 / 3.0, abs=1e-12)


def test_delta_d_many_questions_chunks_agree():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(700, 10))
    M = rng.random((700, 300)) < 0.5
    got = delta_d(X, M)
    sub = [delta_d(X, M[:, [j]])[0] for j in range(0, 300, 37)]
    np.testing.assert_allclose(got[::37], sub, rtol=1e-12)


def test_information_gain_hand_computed():
    labels = np.array([1, 1, 0, 0], dtype=bool)
    mask = np.array([[True, True], [True, False], [True, True], [False, False]])
    # q0: {1,1,0}|{0}: IG = 1 - 3/4·H(2/3) = 0.311278; q1: {1,0}|{1,0}: IG = 0
    h23 = -(2 / 3) * math.log2(2 / 3) - (1 / 3) * math.log2(1 / 3)
    np.testing.assert_allclose(information_gain(labels, mask), [1 - 0.75 * h23, 0.0], atol=1e-12)
    perfect = np.array([[True], [True], [False], [False]])
    assert information_gain(labels, perfect)[0] == pytest.approx(1.0)


def test_kmeans2_finds_two_clusters_deterministically():
    rng = np.random.default_rng(1)
    a = rng.normal(size=(30, 10)) * 0.1
    b = rng.normal(size=(20, 10)) * 0.1 + 3.0
    X = np.concatenate([a, b])[rng.permutation(50)]
    lab = kmeans2(X)
    truth = X.mean(axis=1) > 1.5
    assert np.array_equal(lab, truth) or np.array_equal(lab, ~truth)
    assert np.array_equal(kmeans2(X), lab)
    assert not kmeans2(np.ones((5, 10))).any()          # no spread → one class


def naive_ll(X: np.ndarray, eps: float) -> float:
    n, d = X.shape
    mu = X.mean(axis=0)
    cov = (X - mu).T @ (X - mu) / n + eps * np.eye(d)
    sign, ld = np.linalg.slogdet(cov)
    assert sign > 0
    return -0.5 * n * (d * math.log(2 * math.pi) + ld + d)


def test_loglik_gain_matches_naive_per_child_fit():
    rng = np.random.default_rng(2)
    X = rng.normal(size=(60, 10)) @ rng.normal(size=(10, 10)) + 150.0
    M = rng.random((60, 12)) < 0.5
    M[0], M[1] = True, False
    eps = 0.05
    got = loglik_gain(X, M, eps)
    want = [naive_ll(X[M[:, j]], eps) + naive_ll(X[~M[:, j]], eps) - naive_ll(X, eps)
            for j in range(12)]
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-8)


def test_loglik_gain_on_a_node_uses_root_centred_stats():
    rng = np.random.default_rng(5)
    P = rng.normal(size=(80, 10)) * 2 + 150.0
    st = GaussianStats(P, 0.1, 0.1)
    idx = np.arange(10, 50)
    M = rng.random((40, 6)) < 0.5
    M[0], M[1] = True, False
    got, _ = st.gain(idx, M)
    np.testing.assert_allclose(got, loglik_gain(P[idx], M, 0.1), rtol=1e-9, atol=1e-8)


def test_singular_covariance_does_not_crash():
    # 3 members in 10 dimensions, one dimension constant, and no regularisation at all
    X = np.zeros((6, 10))
    X[:, 0] = [0, 1, 2, 10, 11, 12]
    M = np.array([[True], [True], [True], [False], [False], [False]])
    g = loglik_gain(X, M, 0.0, floor=1e-12)
    assert np.isfinite(g).all() and g[0] > 0
