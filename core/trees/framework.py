"""Tree growth shared by the three criteria (METHOD §4): forced tiers, greedy splits, stopping, ties.

Works on plain arrays: the trajectories of one channel `P` (N, d) and the answers of every
question `A` (N, Q) bool. The phonetics (which question is which) stays outside; a question is
known here only by its column, its priority rank and whether it is one of the forced tiers.

Growth goes breadth first, one wave (the nodes queued at that moment) at a time. The small nodes
of a wave, where per-call overhead would dominate, are scored together (`score_many`); every
number is still computed by the same operations as for a node on its own, so the trees, and
the model files, are bit-identical to one-node-at-a-time growth.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from ..errors import BadInput
from .criteria import (CRITERIA, Criterion, MDCriterion, NodeData, delta_d_many, delta_d_node,
                       deviation)

TIE_RTOL = 1e-9
"""Relative tolerance under which two scores count as tied (METHOD §4, settled points)."""
TIE_ATOL_SCALE = 1e-12
"""Absolute floor of the tie tolerance, relative to the magnitude the scores came from."""


ALGORITHMS: tuple[str, ...] = ("md-cart", "km-cart", "ss-cart")
BATCH_MAX_N = 64
"""Nodes with at most this many members are scored together with the rest of their wave."""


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

    Returns the column index of one representative per group (the first column of each group,
    groups in the byte order of their packed canonical bits) and, per column, its group.
    """
    n, c = M.shape
    if c == 1:
        return np.zeros(1, dtype=np.intp), np.zeros(1, dtype=np.intp)
    canon = M ^ M[0:1, :]                      # every canonical column says "no" for member 0
    packed = np.packbits(canon, axis=0)        # (ceil(n/8), c), member 0 the highest bit
    if n <= 64:
        # the packed bytes read as one big-endian integer sort like the bytes themselves
        buf = np.zeros((c, 8), dtype=np.uint8)
        buf[:, :packed.shape[0]] = packed.T
        keys = buf.view(">u8").ravel()
        if (keys == keys[0]).all():
            return np.zeros(1, dtype=np.intp), np.zeros(c, dtype=np.intp)
        perm = np.argsort(keys, kind="stable")  # what np.unique(return_index=True) does
        sk = keys[perm]
        new = np.empty(c, dtype=bool)
        new[0] = True
        np.not_equal(sk[1:], sk[:-1], out=new[1:])
        inverse = np.empty(c, dtype=np.intp)
        inverse[perm] = np.cumsum(new) - 1
        return perm[new], inverse
    packed = packed.T.copy()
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
    rank = np.asarray(rank)
    n_all, d = P.shape
    m = int(params.min_occupancy)
    root_dev = deviation(P)
    threshold = float(params.min_improvement) * root_dev
    var_root = float(P.var(axis=0).mean()) if n_all else 0.0
    eps = float(params.eps_rel) * var_root
    eps_floor = eps if eps > 0 else max(1e-12 * var_root, 1e-300)
    criterion = CRITERIA[algorithm](P, eps, eps_floor)
    nodes: list[GrownNode] = []
    data: dict[int, NodeData] = {}
    queue: deque[tuple[int, tuple[int, ...]]] = deque()
    big = np.iinfo(np.int64).max

    def new_node(members: np.ndarray) -> int:
        nd = NodeData(P, members)
        node = GrownNode(len(nodes), members, nd.mean)
        nodes.append(node)
        data[node.id] = nd
        return node.id

    queue.append((new_node(np.arange(n_all)), tuple(forced)))
    while queue:
        # one breadth-first wave at a time: its small nodes are scored together, and children
        # are created in queue order, so node ids are those of one-node-at-a-time growth
        wave = list(queue)
        queue.clear()
        splits: list = [None] * len(wave)
        rows_of: list = [None] * len(wave)
        batch: list[tuple[int, _Prepared]] = []
        for w, (nid, pending) in enumerate(wave):
            nd = data[nid]
            n = nd.n
            if not (n >= 2 * m and n > 1):
                continue
            rows = A[nd.idx]
            rows_of[w] = rows
            ny = rows.sum(axis=0)
            for k, col in enumerate(pending):
                c = int(ny[col])
                if c >= m and n - c >= m:
                    dd = float(delta_d_node(nd, rows[:, [col]])[0])
                    splits[w] = (col, True, dd, None, pending[k + 1:])
                    break
            if splits[w] is not None:
                continue
            prep = _prepare(nd, rows, ny, m)
            if prep is None:
                continue
            if n <= BATCH_MAX_N:
                batch.append((w, prep))
            else:
                splits[w] = _accept(criterion, prep, criterion.score(nd, prep.M), rank, big,
                                    threshold)
        if batch:
            preps = [p for _, p in batch]
            scored = criterion.score_many([p.node for p in preps], [p.M for p in preps])
            chosen = [_choose(p, sc, rank, big) for p, sc in zip(preps, scored)]
            if not isinstance(criterion, MDCriterion):
                todo = [k for k, c in enumerate(chosen) if c is not None]
                dds = delta_d_many([preps[k].node for k in todo],
                                   [preps[k].rows[:, [chosen[k][0]]] for k in todo])
                for k, v in zip(todo, dds):
                    chosen[k] = (chosen[k][0], chosen[k][1], float(v[0]))
            for (w, _), c in zip(batch, chosen):
                if c is not None and c[2] >= threshold and c[2] > 0.0:
                    splits[w] = (c[0], False, c[2], c[1], ())
        for w, (nid, pending) in enumerate(wave):
            node = nodes[nid]
            nd = data.pop(nid)
            split = splits[w]
            if split is None:
                node.std = nd.std() if nd.n else np.zeros(d)
                continue
            col, is_forced, dd, score, rest = split
            idx = node.members
            answer = rows_of[w][:, col]
            node.question, node.forced, node.delta_d, node.score = col, is_forced, dd, score
            node.yes = new_node(idx[answer])
            node.no = new_node(idx[~answer])
            queue.append((node.yes, rest))
            queue.append((node.no, rest))
    return GrownTree(nodes, root_dev, threshold, eps)


@dataclass
class _Prepared:
    """A node's candidate questions grouped into distinct partitions, ready to be scored."""

    node: NodeData
    rows: np.ndarray            # (n, Q) answers of the members
    cand: np.ndarray            # candidate question columns
    group: np.ndarray           # partition of every candidate
    M: np.ndarray               # (n, partitions) one representative column each


def _prepare(nd: NodeData, rows: np.ndarray, ny: np.ndarray, m: int) -> _Prepared | None:
    """The node's candidates (both children ≥ m) and their distinct partitions, or None."""
    n = nd.n
    cand = np.flatnonzero((ny >= m) & (n - ny >= m))
    if len(cand) == 0:
        return None
    reps, group = _canonical_partitions(rows[:, cand])
    return _Prepared(nd, rows, cand, group, rows[:, cand[reps]])


def _choose(p: _Prepared, sc, rank: np.ndarray, big: int):
    """(column, score, score) of the best candidate (ties to the priority list), or None.

    The same as choose() over every candidate question, each scored with its partition's score.
    """
    vals = np.where(np.isfinite(sc.values), sc.values, -np.inf)
    if not np.isfinite(vals).any():
        return None
    best = float(np.max(vals))
    tol = max(TIE_RTOL * abs(best), TIE_ATOL_SCALE * abs(sc.scale))
    tied = (vals >= best - tol)[p.group]
    j = int(np.argmin(np.where(tied, rank[p.cand], big)))
    score = float(vals[p.group[j]])
    return int(p.cand[j]), score, score


def _accept(criterion: Criterion, p: _Prepared, sc, rank: np.ndarray, big: int,
            threshold: float):
    """The greedy split of one scored node, or None when it improves too little."""
    c = _choose(p, sc, rank, big)
    if c is None:
        return None
    col, score, dd = c
    if not isinstance(criterion, MDCriterion):
        dd = float(delta_d_node(p.node, p.rows[:, [col]])[0])
    if not (dd >= threshold and dd > 0.0):         # a split that improves nothing is no split
        return None
    return col, False, dd, score, ()
