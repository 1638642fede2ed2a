"""The three split criteria (METHOD §4), each scoring every candidate question of a node at once.

Every scorer takes the node's trajectories `X` (n, d) float64 and the answers `M` (n, q) bool of
the candidate questions, and returns one score per column (higher is better) plus a `scale`: the
magnitude of the terms the score was computed from, used for the absolute floor of the tie
tolerance. All work is matrix products over the mask, never a loop over members.

Tree growth calls the criteria through `NodeData`, which computes a node's mean, centred data and
deviation once and shares them; every number is computed by the same operations, in the same
order, as the plain functions below, so both give bit-identical results (tests check this).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
import numpy as np

try:                                   # the gufunc behind np.linalg.slogdet, without its checks
    from numpy.linalg import _umath_linalg as _ul
    _SLOGDET = _ul.slogdet
except (ImportError, AttributeError):  # pragma: no cover - other numpy layouts
    _SLOGDET = None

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


class NodeData:
    """A node's trajectories with the statistics its criteria share, each computed once.

    `mean`, `centred`, `deviation` and `std` equal X.mean(axis=0), X - X.mean(axis=0),
    deviation(X) and X.std(axis=0) bit for bit (same operations in the same order).
    """

    __slots__ = ("idx", "X", "n", "mean", "_xc", "_dev", "_colsum", "_xt")

    def __init__(self, P: np.ndarray, idx: np.ndarray) -> None:
        self.idx = idx
        self.n = n = len(idx)
        if n == 1:
            self.X = P[idx]
            self.mean = self.X[0].copy()          # a one-row sum divided by 1 is the row itself
        else:
            self.X = X = P[idx]
            self.mean = np.add.reduce(X, axis=0) / n if n else np.zeros(P.shape[1])
        self._xc = self._dev = self._colsum = self._xt = None

    @property
    def centred(self) -> np.ndarray:
        if self._xc is None:
            self._xc = self.X - self.mean
        return self._xc

    @property
    def deviation(self) -> float:
        if self._dev is None:
            n, d = self.X.shape
            self._dev = float(np.abs(self.centred).sum() / (n * d)) if n else 0.0
        return self._dev

    @property
    def colsum(self) -> np.ndarray:
        """Column sums of the centred data."""
        if self._colsum is None:
            self._colsum = self.centred.sum(axis=0)
        return self._colsum

    @property
    def transposed(self) -> np.ndarray:
        """(1, d, n) contiguous centred data: members contiguous per point."""
        if self._xt is None:
            self._xt = np.ascontiguousarray(self.centred.T)[None]
        return self._xt

    def std(self) -> np.ndarray:
        """X.std(axis=0)."""
        n, d = self.X.shape
        if n <= 1:
            return np.zeros(d)
        xc = self.centred
        return np.sqrt(np.add.reduce(np.square(xc), axis=0) / n)


def _side_means(X: np.ndarray, Mf: np.ndarray, ny: np.ndarray,
                colsum: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(q, d) means of the yes and the no child of every question."""
    n = X.shape[0]
    sy = Mf.T @ X
    sn = (X.sum(axis=0) if colsum is None else colsum)[None, :] - sy
    return sy / ny[:, None], sn / (n - ny)[:, None]


def _delta_d(Xc: np.ndarray, parent: float, colsum: np.ndarray | None, Xt: np.ndarray | None,
             M: np.ndarray) -> np.ndarray:
    """ΔD of every column of M from the node's centred data and parent deviation."""
    n, d = Xc.shape
    q = M.shape[1]
    Mf = M.astype(np.float64)
    ny = Mf.sum(axis=0)
    mu_y, mu_n = _side_means(Xc, Mf, ny, colsum)
    total = np.empty(q)
    if Xt is None:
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


def delta_d(X: np.ndarray, M: np.ndarray) -> np.ndarray:
    """Occupancy-weighted deviation improvement ΔD of every column of M (each child non-empty).

    ΔD = D(parent) - |yes|/|parent|·D(yes) - |no|/|parent|·D(no); the weights cancel the
    1/|child| of D, so the children's part is the total absolute deviation of every member
    around its own child's mean, over n·d.
    """
    n, d = X.shape
    Xc = X - X.mean(axis=0)                    # centring changes no deviation, helps precision
    parent = float(np.abs(Xc).sum() / (n * d))
    return _delta_d(Xc, parent, None, None, M)


def delta_d_node(node: NodeData, M: np.ndarray) -> np.ndarray:
    """delta_d(node.X, M), reusing the node's centred data (bit-identical)."""
    return _delta_d(node.centred, node.deviation, node.colsum, node.transposed, M)


def delta_d_many(nodes: list[NodeData], Ms: list[np.ndarray]) -> list[np.ndarray]:
    """delta_d_node for many (node, M) pairs at once, bit-identical to one call per pair.

    Each node keeps its own mask product (the one BLAS call whose summation order is the
    library's); every other step is elementwise, or the same per-block reduction, on stacks.
    """
    if not nodes:
        return []
    d = nodes[0].X.shape[1]
    qs = np.array([M.shape[1] for M in Ms])
    ns = np.array([nd.n for nd in nodes])
    sy = np.concatenate([M.astype(np.float64).T @ nd.centred for nd, M in zip(nodes, Ms)])
    ny = np.concatenate([M.sum(axis=0) for M in Ms]).astype(np.float64)
    owner = np.repeat(np.arange(len(nodes)), qs)
    n_rep = ns[owner]
    colsum = np.stack([nd.colsum for nd in nodes])
    sn = colsum[owner] - sy
    mu_y = sy / ny[:, None]
    mu_n = sn / (n_rep - ny)[:, None]
    total = np.empty(len(owner))
    starts = np.concatenate([[0], np.cumsum(qs)[:-1]])
    for n in np.unique(ns):
        mine = np.flatnonzero(ns == n)
        reps = np.concatenate([np.arange(starts[b], starts[b] + qs[b]) for b in mine])
        Xt = np.stack([nodes[b].transposed[0] for b in mine])           # (B_n, d, n)
        Mt = np.concatenate([np.ascontiguousarray(Ms[b].T) for b in mine])  # (R_n, n)
        local = np.repeat(np.arange(len(mine)), qs[mine])
        mu = np.where(Mt[:, None, :], mu_y[reps][:, :, None], mu_n[reps][:, :, None])
        np.subtract(Xt[local], mu, out=mu)
        np.abs(mu, out=mu)
        total[reps] = mu.sum(axis=(1, 2))
    parent = np.array([nd.deviation for nd in nodes])
    dd = parent[owner] - total / (n_rep * d)
    return np.split(dd, starts[1:])


def _kmeans2_centred(Xc: np.ndarray) -> np.ndarray:
    """kmeans2 of data already centred on its mean."""
    return _kmeans2_many([Xc])[0]


def _kmeans2_many(Xcs: list[np.ndarray]) -> list[np.ndarray]:
    """kmeans2 labels of many centred nodes; their principal directions in one eigh call."""
    out: list = [None] * len(Xcs)
    covs, todo = [], []
    for b, Xc in enumerate(Xcs):
        n = Xc.shape[0]
        if n < 2:
            out[b] = np.zeros(n, dtype=bool)
            continue
        cov = Xc.T @ Xc
        if not cov.any():
            out[b] = np.zeros(n, dtype=bool)
            continue
        covs.append(cov)
        todo.append(b)
    if todo:
        _, vecs = np.linalg.eigh(np.stack(covs))        # the same LAPACK call per matrix
        for b, v in zip(todo, vecs):
            out[b] = _lloyd(Xcs[b], v[:, -1])
    return out


def _lloyd(Xc: np.ndarray, pc: np.ndarray) -> np.ndarray:
    """2-means labels seeded by the split at the mean along the principal direction pc."""
    n = Xc.shape[0]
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


def kmeans2(X: np.ndarray) -> np.ndarray:
    """Deterministic 2-means labels (n,) bool: centres seeded from the principal direction.

    The node is split at its mean along the first principal component, the two halves' means
    seed a few Lloyd iterations (no random restarts). A node without spread gives one class.
    """
    if X.shape[0] < 2:
        return np.zeros(X.shape[0], dtype=bool)
    return _kmeans2_centred(X - X.mean(axis=0))


def _entropy2(k: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Binary entropy (bits) of k successes out of n, elementwise; 0·log 0 = 0."""
    p = np.divide(k, n, out=np.zeros_like(k, dtype=np.float64), where=n > 0)
    out = np.zeros_like(p)
    for f in (p, 1.0 - p):
        ok = f > 0
        out[ok] -= f[ok] * np.log2(f[ok])
    return out


def _information_gain(y_sum: float, ky: np.ndarray, ny: np.ndarray, n: int) -> np.ndarray:
    """IG from the class count, per-question class-in-yes counts and yes counts."""
    q = ny.shape[0]
    k_all = np.concatenate([[y_sum], ky, y_sum - ky])
    n_all = np.concatenate([[float(n)], ny, n - ny])
    h = _entropy2(k_all, n_all)
    return h[0] - (ny / n) * h[1:q + 1] - ((n - ny) / n) * h[q + 1:]


def information_gain(labels: np.ndarray, M: np.ndarray) -> np.ndarray:
    """IG = H(parent) - Σ_j p_j·H(child_j) (bits) of the class labels for every column of M."""
    n = labels.shape[0]
    y = labels.astype(np.float64)
    Mf = M.astype(np.float64)
    return _information_gain(y.sum(), y @ Mf, Mf.sum(axis=0), n)


def _logdet(S: np.ndarray, floor: float) -> np.ndarray:
    """log|Σ| of a stack of symmetric matrices; singular or indefinite ones by clipped eigenvalues."""
    if _SLOGDET is not None:
        sign, ld = _SLOGDET(S, signature="d->dd")
    else:  # pragma: no cover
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
        tri = np.empty((d, d), dtype=np.intp)                            # full matrix ← triangle
        tri[self.iu[0], self.iu[1]] = np.arange(len(self.iu[0]))
        tri[self.iu[1], self.iu[0]] = np.arange(len(self.iu[0]))
        self.full = tri.ravel()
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
        np.subtract(s1[0], s1[1:q + 1], out=s1[q + 1:])
        np.subtract(s2u[0], s2u[1:q + 1], out=s2u[q + 1:])
        cnt = count[:, None]
        mu = s1 / cnt
        cu = s2u / cnt - mu[:, self.iu[0]] * mu[:, self.iu[1]]
        cu[:, self.diag] += self.eps
        cov = cu[:, self.full].reshape(2 * q + 1, d, d)
        ll = gaussian_loglik(count, _logdet(cov, self.floor), d)
        return ll[1:q + 1] + ll[q + 1:] - ll[0], abs(float(ll[0]))


    def gain_many(self, idxs: list[np.ndarray], Ms: list[np.ndarray]
                  ) -> tuple[list[np.ndarray], np.ndarray]:
        """gain() of many (members, M) pairs at once, bit-identical to one call per pair."""
        d = self.d
        B = len(idxs)
        qs = np.array([M.shape[1] for M in Ms])
        ns = np.array([len(i) for i in idxs], dtype=np.float64)
        p1, p2, y1, y2, nys = [], [], [], [], []
        for idx, M in zip(idxs, Ms):
            X = self.X[idx]
            O = self.outer[idx]
            Mf = M.astype(np.float64)
            p1.append(X.sum(axis=0))
            p2.append(O.sum(axis=0))
            y1.append(Mf.T @ X)
            y2.append(Mf.T @ O)
            nys.append(Mf.sum(axis=0))
        owner = np.repeat(np.arange(B), qs)
        ny = np.concatenate(nys)
        # rows: the B parents, then every yes child, then every no child
        count = np.concatenate([ns, ny, ns[owner] - ny])
        P1, P2 = np.stack(p1), np.stack(p2)
        Y1, Y2 = np.concatenate(y1), np.concatenate(y2)
        s1 = np.concatenate([P1, Y1, P1[owner] - Y1])
        s2u = np.concatenate([P2, Y2, P2[owner] - Y2])
        cnt = count[:, None]
        mu = s1 / cnt
        cu = s2u / cnt - mu[:, self.iu[0]] * mu[:, self.iu[1]]
        cu[:, self.diag] += self.eps
        cov = cu[:, self.full].reshape(len(count), d, d)
        ll = gaussian_loglik(count, _logdet(cov, self.floor), d)
        Q = len(ny)
        g = ll[B:B + Q] + ll[B + Q:] - ll[:B][owner]
        return np.split(g, np.cumsum(qs)[:-1]), np.abs(ll[:B])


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

    def score(self, node: NodeData, M: np.ndarray) -> Scores:
        """Scores of the columns of M for the node (its members' data and statistics)."""
        raise NotImplementedError

    def score_many(self, nodes: list[NodeData], Ms: list[np.ndarray]) -> list[Scores]:
        """score() of many nodes at once (identical numbers)."""
        return [self.score(nd, M) for nd, M in zip(nodes, Ms)]


class MDCriterion(Criterion):
    """MD-CART: the deviation improvement ΔD itself."""

    name = "md-cart"

    def score(self, node, M):
        return Scores(delta_d_node(node, M), node.deviation)

    def score_many(self, nodes, Ms):
        return [Scores(v, nd.deviation) for nd, v in zip(nodes, delta_d_many(nodes, Ms))]


class KMCriterion(Criterion):
    """KM-CART: information gain of the node's deterministic 2-means classes."""

    name = "km-cart"

    def score(self, node, M):
        labels = _kmeans2_centred(node.centred)
        Mf = M.astype(np.float64)
        y = labels.astype(np.float64)
        return Scores(_information_gain(y.sum(), y @ Mf, Mf.sum(axis=0), node.n), 1.0)

    def score_many(self, nodes, Ms):
        B = len(nodes)
        qs = np.array([M.shape[1] for M in Ms])
        owner = np.repeat(np.arange(B), qs)
        ys, kys, nys = [], [], []
        for nd, M, labels in zip(nodes, Ms, _kmeans2_many([nd.centred for nd in nodes])):
            ys.append(int(labels.sum()))
            kys.append(np.count_nonzero(M & labels[:, None], axis=0))
            nys.append(M.sum(axis=0))
        # class and question counts are small integers: exact in any order of summation
        y_sum = np.array(ys, dtype=np.float64)
        ky = np.concatenate(kys).astype(np.float64)
        ny = np.concatenate(nys).astype(np.float64)
        n = np.array([nd.n for nd in nodes], dtype=np.float64)
        n_rep = n[owner]
        Q = len(ny)
        h = _entropy2(np.concatenate([y_sum, ky, y_sum[owner] - ky]),
                      np.concatenate([n, ny, n_rep - ny]))
        ig = h[:B][owner] - (ny / n_rep) * h[B:B + Q] - ((n_rep - ny) / n_rep) * h[B + Q:]
        return [Scores(v, 1.0) for v in np.split(ig, np.cumsum(qs)[:-1])]


class SSCriterion(Criterion):
    """SS-CART: Gaussian log-likelihood gain from sufficient statistics."""

    name = "ss-cart"

    def __init__(self, P, eps, eps_floor):
        super().__init__(P, eps, eps_floor)
        self.stats = GaussianStats(P, eps, eps_floor)

    def score(self, node, M):
        gain, scale = self.stats.gain(node.idx, M)
        return Scores(gain, max(scale, 1.0))

    def score_many(self, nodes, Ms):
        gains, scales = self.stats.gain_many([nd.idx for nd in nodes], Ms)
        return [Scores(g, max(float(s), 1.0)) for g, s in zip(gains, scales)]


CRITERIA: dict[str, type[Criterion]] = {"md-cart": MDCriterion, "km-cart": KMCriterion,
                                        "ss-cart": SSCriterion}
"""Criterion class per algorithm name."""
