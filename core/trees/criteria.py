"""The three split criteria (METHOD §4), each scoring every candidate question of a node at once.

Every scorer takes the node's trajectories `X` (n, d) float64 and the answers `M` (n, q) bool of
the candidate questions, and returns one score per column (higher is better) plus a `scale`: the
magnitude of the terms the score was computed from, used for the absolute floor of the tie
tolerance. All work is matrix products over the mask, never a loop over members.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
import numpy as np

LOG2PI = math.log(2.0 * math.pi)
_CHUNK_ELEMENTS = 1 << 16          # n × questions × d elements per MD chunk (fits in cache)
KM_MAX_ITER = 20


@dataclass(frozen=True)
class Scores:
    """Scores of a node's candidate questions (higher is better) and their magnitude scale."""

    values: np.ndarray      # (q,) float64
    scale: float


def deviation(X: np.ndarray) -> float:
    """Average deviation D(S) = (1/d) Σ_n (1/M) Σ_i |P[n,i] - μ[n]| of a set of trajectories."""
    n, d = X.shape
    if n == 0:
        return 0.0
    return float(np.abs(X - X.mean(axis=0)).sum() / (n * d))


def _side_means(X: np.ndarray, Mf: np.ndarray, ny: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(q, d) means of the yes and the no child of every question."""
    n = X.shape[0]
    sy = Mf.T @ X
    sn = X.sum(axis=0)[None, :] - sy
    return sy / ny[:, None], sn / (n - ny)[:, None]


def delta_d(X: np.ndarray, M: np.ndarray) -> np.ndarray:
    """Occupancy-weighted deviation improvement ΔD of every column of M (each child non-empty).

    ΔD = D(parent) - |yes|/|parent|·D(yes) - |no|/|parent|·D(no); the weights cancel the
    1/|child| of D, so the children's part is the total absolute deviation of every member
    around its own child's mean, over n·d.
    """
    n, d = X.shape
    q = M.shape[1]
    Xc = X - X.mean(axis=0)                    # centring changes no deviation, helps precision
    parent = float(np.abs(Xc).sum() / (n * d))
    Mf = M.astype(np.float64)
    ny = Mf.sum(axis=0)
    mu_y, mu_n = _side_means(Xc, Mf, ny)
    total = np.empty(q)
    Xt = np.ascontiguousarray(Xc.T)[None]             # (1, d, n): members contiguous, 4x faster
    Mt = np.ascontiguousarray(M.T)
    step = max(1, _CHUNK_ELEMENTS // max(1, n * d))
    for a in range(0, q, step):
        b = min(q, a + step)
        # own child's mean of every member, for every question of the chunk: (qc, d, n)
        mu = np.where(Mt[a:b, None, :], mu_y[a:b, :, None], mu_n[a:b, :, None])
        np.subtract(Xt, mu, out=mu)
        np.abs(mu, out=mu)
        total[a:b] = mu.sum(axis=(1, 2))
    return parent - total / (n * d)


def kmeans2(X: np.ndarray) -> np.ndarray:
    """Deterministic 2-means labels (n,) bool: centres seeded from the principal direction.

    The node is split at its mean along the first principal component, the two halves' means
    seed a few Lloyd iterations (no random restarts). A node without spread gives one class.
    """
    n = X.shape[0]
    labels = np.zeros(n, dtype=bool)
    if n < 2:
        return labels
    Xc = X - X.mean(axis=0)
    cov = Xc.T @ Xc
    if not np.any(cov):
        return labels
    _, vecs = np.linalg.eigh(cov)
    pc = vecs[:, -1]
    pc = pc if pc[np.argmax(np.abs(pc))] > 0 else -pc    # fixed sign, so labels never flip
    labels = (Xc @ pc) > 0
    for _ in range(KM_MAX_ITER):
        k1 = int(labels.sum())
        if k1 == 0 or k1 == n:
            return np.zeros(n, dtype=bool)
        s1 = labels.astype(np.float64) @ Xc
        c1 = s1 / k1
        c0 = -s1 / (n - k1)                               # Xc sums to 0
        # nearer to c1 than to c0 ⟺ x·(c1 - c0) > (|c1|² - |c0|²)/2; ties go to cluster 0
        new = Xc @ (c1 - c0) > 0.5 * (c1 @ c1 - c0 @ c0)
        if np.array_equal(new, labels) or new.all() or not new.any():
            break                                          # converged (or would empty a cluster)
        labels = new
    return labels


def _entropy2(k: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Binary entropy (bits) of k successes out of n, elementwise; 0·log 0 = 0."""
    p = np.divide(k, n, out=np.zeros_like(k, dtype=np.float64), where=n > 0)
    out = np.zeros_like(p)
    for f in (p, 1.0 - p):
        ok = f > 0
        out[ok] -= f[ok] * np.log2(f[ok])
    return out


def information_gain(labels: np.ndarray, M: np.ndarray) -> np.ndarray:
    """IG = H(parent) - Σ_j p_j·H(child_j) (bits) of the class labels for every column of M."""
    n = labels.shape[0]
    y = labels.astype(np.float64)
    Mf = M.astype(np.float64)
    q = M.shape[1]
    ny = Mf.sum(axis=0)
    ky = y @ Mf
    k_all = np.concatenate([[y.sum()], ky, y.sum() - ky])
    n_all = np.concatenate([[float(n)], ny, n - ny])
    h = _entropy2(k_all, n_all)
    return h[0] - (ny / n) * h[1:q + 1] - ((n - ny) / n) * h[q + 1:]


def _logdet(S: np.ndarray, floor: float) -> np.ndarray:
    """log|Σ| of a stack of symmetric matrices; singular or indefinite ones by clipped eigenvalues."""
    sign, ld = np.linalg.slogdet(S)
    bad = (sign <= 0) | ~np.isfinite(ld)
    if bad.any():
        ev = np.linalg.eigvalsh(S[bad])
        ld[bad] = np.log(np.maximum(ev, floor)).sum(axis=-1)
    return ld


def gaussian_loglik(count: np.ndarray, logdet: np.ndarray, d: int) -> np.ndarray:
    """log L = -(N/2)(d·log 2π + log|Σ| + d) of ML Gaussians with the given log-determinants."""
    return -0.5 * count * (d * LOG2PI + logdet + d)


class GaussianStats:
    """Per-member sufficient statistics of one channel for SS-CART, computed once per tree.

    The data are centred on the root mean in float64; each member keeps x and the upper
    triangle of x·xᵀ, so a node's children's statistics are one mask product away.
    """

    def __init__(self, P: np.ndarray, eps: float, floor: float):
        self.X = np.asarray(P, dtype=np.float64) - np.asarray(P, dtype=np.float64).mean(axis=0)
        d = self.X.shape[1]
        self.d = d
        self.iu = np.triu_indices(d)
        self.outer = self.X[:, self.iu[0]] * self.X[:, self.iu[1]]      # (N, d(d+1)/2)
        self.diag = np.flatnonzero(self.iu[0] == self.iu[1])
        self.eps = eps
        self.floor = floor

    def gain(self, idx: np.ndarray, M: np.ndarray) -> tuple[np.ndarray, float]:
        """log L(yes) + log L(no) - log L(parent) per column of M, and the parent's |log L|."""
        X = self.X[idx]
        O = self.outer[idx]
        n, d = X.shape
        q = M.shape[1]
        Mf = M.astype(np.float64)
        ny = Mf.sum(axis=0)
        # rows: parent, the q yes children, the q no children
        count = np.concatenate([[float(n)], ny, n - ny])
        s1 = np.empty((2 * q + 1, d))
        s2u = np.empty((2 * q + 1, O.shape[1]))
        s1[0], s2u[0] = X.sum(axis=0), O.sum(axis=0)
        s1[1:q + 1], s2u[1:q + 1] = Mf.T @ X, Mf.T @ O
        s1[q + 1:], s2u[q + 1:] = s1[0] - s1[1:q + 1], s2u[0] - s2u[1:q + 1]
        mu = s1 / count[:, None]
        cu = s2u / count[:, None] - mu[:, self.iu[0]] * mu[:, self.iu[1]]
        cu[:, self.diag] += self.eps
        cov = np.empty((2 * q + 1, d, d))
        cov[:, self.iu[0], self.iu[1]] = cu
        cov[:, self.iu[1], self.iu[0]] = cu
        ll = gaussian_loglik(count, _logdet(cov, self.floor), d)
        return ll[1:q + 1] + ll[q + 1:] - ll[0], abs(float(ll[0]))


def loglik_gain(X: np.ndarray, M: np.ndarray, eps: float, floor: float | None = None
                ) -> np.ndarray:
    """Log-likelihood gain of every column of M on the set X alone (its own root)."""
    st = GaussianStats(X, eps, eps if floor is None else floor)
    return st.gain(np.arange(X.shape[0]), M)[0]


class Criterion:
    """A split criterion prepared for one channel's data P (N, d)."""

    name = ""

    def __init__(self, P: np.ndarray, eps: float, eps_floor: float):
        self.P = P

    def score(self, idx: np.ndarray, X: np.ndarray, M: np.ndarray, node_dev: float) -> Scores:
        """Scores of the columns of M for the node with members idx (data X = P[idx])."""
        raise NotImplementedError


class MDCriterion(Criterion):
    """MD-CART: the deviation improvement ΔD itself."""

    name = "md-cart"

    def score(self, idx, X, M, node_dev):
        return Scores(delta_d(X, M), node_dev)


class KMCriterion(Criterion):
    """KM-CART: information gain of the node's deterministic 2-means classes."""

    name = "km-cart"

    def score(self, idx, X, M, node_dev):
        return Scores(information_gain(kmeans2(X), M), 1.0)


class SSCriterion(Criterion):
    """SS-CART: Gaussian log-likelihood gain from sufficient statistics."""

    name = "ss-cart"

    def __init__(self, P, eps, eps_floor):
        super().__init__(P, eps, eps_floor)
        self.stats = GaussianStats(P, eps, eps_floor)

    def score(self, idx, X, M, node_dev):
        gain, scale = self.stats.gain(idx, M)
        return Scores(gain, max(scale, 1.0))


CRITERIA: dict[str, type[Criterion]] = {"md-cart": MDCriterion, "km-cart": KMCriterion,
                                        "ss-cart": SSCriterion}
"""Criterion class per algorithm name."""
