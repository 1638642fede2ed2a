"""Tree growth shared by the three criteria (METHOD §4): forced tiers, greedy splits, stopping, ties.

Works on plain arrays: the trajectories of one channel `P` (N, d) and the answers of every
question `A` (N, Q) bool. The phonetics (which question is which) stays outside; a question is
known here only by its column, its priority rank and whether it is one of the forced tiers.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from ..errors import BadInput
from .criteria import CRITERIA, Criterion, MDCriterion, deviation, delta_d

TIE_RTOL = 1e-9
"""Relative tolerance under which two scores count as tied (METHOD §4, settled points)."""
TIE_ATOL_SCALE = 1e-12
"""Absolute floor of the tie tolerance, relative to the magnitude the scores came from."""


ALGORITHMS: tuple[str, ...] = ("md-cart", "km-cart", "ss-cart")


@dataclass(frozen=True)
class TreeParams:
    """Training settings: stopping (occupancy, relative improvement), SS regulariser, seed."""

    min_occupancy: int = 5
    min_improvement: float = 0.005
    eps_rel: float = 0.1
    seed: int = 0

    def validate(self) -> "TreeParams":
        """Return self, or raise BadInput naming the setting that is out of range."""
        mo = self.min_occupancy
        if isinstance(mo, bool) or not isinstance(mo, (int, np.integer)) or mo < 1:
            raise BadInput(f"min_occupancy must be an integer >= 1, got {mo!r}",
                           where="min_occupancy", hint="1-2 is the smallest sensible value")
        for name in ("min_improvement", "eps_rel"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.number)) \
                    or not math.isfinite(float(v)) or float(v) < 0:
                raise BadInput(f"{name} must be a finite number >= 0, got {v!r}", where=name)
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)):
            raise BadInput(f"seed must be an integer, got {self.seed!r}", where="seed")
        return self

    def as_dict(self) -> dict:
        return {"min_occupancy": int(self.min_occupancy),
                "min_improvement": float(self.min_improvement),
                "eps_rel": float(self.eps_rel), "seed": int(self.seed)}


@dataclass
class GrownNode:
    """One node as grown: a split (question column, children) or a leaf (members)."""

    id: int
    members: np.ndarray                      # (n,) int row indices into P, ascending
    mean: np.ndarray                         # (d,)
    question: int | None = None              # column of A, None for a leaf
    yes: int | None = None
    no: int | None = None
    forced: bool = False
    delta_d: float | None = None             # ΔD of the split taken
    score: float | None = None               # criterion score of the split taken
    std: np.ndarray | None = None            # (d,) leaves only

    @property
    def is_leaf(self) -> bool:
        return self.question is None


@dataclass
class GrownTree:
    """A grown tree of one channel: nodes in creation order (0 = root)."""

    nodes: list[GrownNode]
    root_deviation: float
    threshold: float
    eps: float


def _canonical_partitions(M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Group columns that split the members identically (a column or its complement).

    Returns the column index of one representative per group and, per column, its group.
    """
    flip = M[0:1, :]
    canon = M ^ flip                           # every canonical column says "no" for member 0
    packed = np.packbits(canon, axis=0).T.copy()
    view = packed.view(np.dtype((np.void, packed.shape[1])))[:, 0]
    _, first, inverse = np.unique(view, return_index=True, return_inverse=True)
    return first, inverse.reshape(-1)


def choose(scores: np.ndarray, scale: float, rank: np.ndarray) -> int:
    """Index of the best score; scores within the tie tolerance go to the lowest priority rank."""
    best = float(np.max(scores))
    tol = max(TIE_RTOL * abs(best), TIE_ATOL_SCALE * abs(scale))
    tied = np.flatnonzero(scores >= best - tol)
    return int(tied[np.argmin(rank[tied])])


def grow(P: np.ndarray, A: np.ndarray, algorithm: str, params: TreeParams,
         rank: np.ndarray, forced: tuple[int, ...] = ()) -> GrownTree:
    """Grow one tree on trajectories P (N, d) with question answers A (N, Q).

    rank: (Q,) priority of each question (lower wins a tie); forced: the forced-tier columns in
    order (centre, left, right vowel). A forced split needs only the occupancy; it is skipped
    when a child would be too small, and then the next forced question is tried at that node.
    A greedy split takes the best question by the criterion among those leaving both children
    at or above min_occupancy, and is accepted only if its ΔD reaches min_improvement × D(root).
    """
    P = np.asarray(P, dtype=np.float64)
    A = np.asarray(A, dtype=bool)
    n_all, d = P.shape
    m = int(params.min_occupancy)
    root_dev = deviation(P)
    threshold = float(params.min_improvement) * root_dev
    var_root = float(P.var(axis=0).mean()) if n_all else 0.0
    eps = float(params.eps_rel) * var_root
    eps_floor = eps if eps > 0 else max(1e-12 * var_root, 1e-300)
    criterion = CRITERIA[algorithm](P, eps, eps_floor)
    nodes: list[GrownNode] = []
    queue: deque[tuple[int, tuple[int, ...]]] = deque()

    def new_node(members: np.ndarray) -> int:
        node = GrownNode(len(nodes), members, P[members].mean(axis=0) if len(members) else
                         np.zeros(d))
        nodes.append(node)
        return node.id

    queue.append((new_node(np.arange(n_all)), tuple(forced)))
    while queue:
        nid, pending = queue.popleft()
        node = nodes[nid]
        idx = node.members
        n = len(idx)
        X = P[idx]
        split = None
        if n >= 2 * m and n > 1:
            rows = A[idx]
            for k, col in enumerate(pending):
                ny = int(rows[:, col].sum())
                if ny >= m and n - ny >= m:
                    dd = float(delta_d(X, rows[:, [col]])[0])
                    split = (col, True, dd, None, pending[k + 1:])
                    break
            if split is None:
                split = _greedy(criterion, idx, X, rows, rank, m, threshold)
        if split is None:
            node.std = X.std(axis=0) if n else np.zeros(d)
            continue
        col, is_forced, dd, score, rest = split
        answer = A[idx, col]
        node.question, node.forced, node.delta_d, node.score = col, is_forced, dd, score
        node.yes = new_node(idx[answer])
        node.no = new_node(idx[~answer])
        queue.append((node.yes, rest))
        queue.append((node.no, rest))
    return GrownTree(nodes, root_dev, threshold, eps)


def _greedy(criterion: Criterion, idx: np.ndarray, X: np.ndarray, rows: np.ndarray,
            rank: np.ndarray, m: int, threshold: float):
    """The greedy split of one node, or None when no question qualifies."""
    n = X.shape[0]
    ny = rows.sum(axis=0)
    cand = np.flatnonzero((ny >= m) & (n - ny >= m))
    if len(cand) == 0:
        return None
    reps, group = _canonical_partitions(rows[:, cand])
    sc = criterion.score(idx, X, rows[:, cand[reps]], deviation(X))
    scores = sc.values[group]                       # every question gets its partition's score
    scores = np.where(np.isfinite(scores), scores, -np.inf)
    if not np.isfinite(scores).any():
        return None
    j = choose(scores, sc.scale, rank[cand])
    col = int(cand[j])
    if isinstance(criterion, MDCriterion):
        dd = float(scores[j])
    else:
        dd = float(delta_d(X, rows[:, [col]])[0])
    if not (dd >= threshold and dd > 0.0):         # a split that improves nothing is no split
        return None
    return col, False, dd, float(scores[j]), ()
