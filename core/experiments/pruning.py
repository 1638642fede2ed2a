"""Cheap improvement sweeps: a tree grown at a low threshold, pruned to a higher one.

Growth decides each node's question without looking at `min_improvement`; the threshold only
accepts or rejects the chosen split (no fallback, METHOD §4), and forced splits ignore it. So
the tree trained at threshold τ is exactly the tree trained at τ0 ≤ τ with every non-forced
split whose ΔD < τ·D(root) turned into a leaf. Pruning gives the same predictions without
regrowing (tests check this against training).
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np


def prune_model(model, min_improvement: float, trajectories: dict | None = None):
    """A copy of a tree Model as if trained with the higher `min_improvement`.

    Leaves made by pruning get the members of the leaves below them and, if `trajectories`
    maps channel → {(utterance, index): (n_points,) trajectory}, their standard deviation
    (else the count-weighted pooled std of the leaves below).
    """
    from ..trees import Node, Tree
    if min_improvement < float(model.params.min_improvement):
        raise ValueError("pruning can only raise the threshold")
    trees = []
    for t in model.trees:
        thr = float(min_improvement) * float(t.root_deviation)
        new_nodes: list = []

        def leaf_parts(i):
            """(members, [(count, mean, std)]) of the leaves under node i."""
            n = t.nodes[i]
            if n.is_leaf:
                return list(n.members), [(n.count, n.mean, n.std)]
            a = leaf_parts(n.yes)
            b = leaf_parts(n.no)
            return a[0] + b[0], a[1] + b[1]

        def copy(i) -> int:
            n = t.nodes[i]
            k = len(new_nodes)
            new_nodes.append(None)
            if n.is_leaf:
                new_nodes[k] = n
            elif not n.forced and not (n.delta_d is not None and n.delta_d >= thr):
                members, parts = leaf_parts(i)
                std = _pooled_std(parts, n.mean)
                traj = (trajectories or {}).get(t.channel)
                if traj is not None and members:
                    std = np.stack([traj[m] for m in members]).std(axis=0)
                new_nodes[k] = Node(n.count, n.mean, std=std, members=tuple(members))
            else:
                yes = copy(n.yes)
                no = copy(n.no)
                new_nodes[k] = Node(n.count, n.mean, n.question, yes, no, n.forced, n.delta_d,
                                    n.score)
            return k

        copy(0)
        trees.append(Tree(t.channel, new_nodes, t.root_deviation, thr, t.eps))
    params = replace(model.params, min_improvement=float(min_improvement))
    return type(model)(model.algorithm, params, model.channels, model.questions, tuple(trees),
                       model.n_points, dict(model.training), list(model.warnings))


def _pooled_std(parts, mean) -> np.ndarray:
    """Std of the union of leaves from their counts, means and stds."""
    n = sum(c for c, _, _ in parts)
    if n == 0:
        return np.zeros_like(mean)
    second = sum(c * (np.asarray(s) ** 2 + (np.asarray(m) - mean) ** 2) for c, m, s in parts)
    return np.sqrt(np.maximum(second / n, 0.0))


class ThresholdView:
    """Predictions of a tree Model as if trained at each of several thresholds ≥ its own.

    One walk down each tree per triphone serves every threshold: the prediction for τ is the
    mean of the first node on the path that is a leaf or a non-forced split with ΔD < τ·D(root)
    (the same trees `prune_model` builds, without building them).
    """

    def __init__(self, model, thresholds) -> None:
        self.model = model
        self.channels = tuple(model.channels)
        self.thresholds = tuple(float(t) for t in thresholds)
        if any(t < float(model.params.min_improvement) for t in self.thresholds):
            raise ValueError("a view can only raise the threshold")
        self._trees = []
        for t in model.trees:
            q = np.array([-1 if n.question is None else n.question for n in t.nodes])
            yes = np.array([-1 if n.yes is None else n.yes for n in t.nodes])
            no = np.array([-1 if n.no is None else n.no for n in t.nodes])
            forced = np.array([bool(n.forced) for n in t.nodes])
            dd = np.array([np.inf if n.is_leaf or n.delta_d is None else float(n.delta_d)
                           for n in t.nodes])
            means = np.stack([np.asarray(n.mean, dtype=np.float64) for n in t.nodes])
            thr = np.array(self.thresholds) * float(t.root_deviation)
            self._trees.append((q, yes, no, forced, dd, means, thr))

    def predict_all(self, triphones) -> np.ndarray:
        """(T, N, C, n_points): the predictions at every threshold."""
        ans = self.model.answers(list(triphones))
        n = ans.shape[0]
        T = len(self.thresholds)
        out = np.empty((T, n, len(self._trees), self.model.n_points))
        rows = np.arange(n)
        for c, (q, yes, no, forced, dd, means, thr) in enumerate(self._trees):
            stop = np.full((T, n), -1, dtype=np.int64)
            cur = np.zeros(n, dtype=np.int64)
            while True:
                leaf = q[cur] < 0
                cut = leaf[None, :] | (~forced[cur][None, :] & (dd[cur][None, :] < thr[:, None]))
                new = cut & (stop < 0)
                stop[new] = np.broadcast_to(cur, (T, n))[new]
                if leaf.all() or (stop >= 0).all():
                    break
                qi = np.where(leaf, 0, q[cur])
                go = ans[rows, qi]
                cur = np.where(leaf, cur, np.where(go, yes[cur], no[cur]))
            out[:, :, c, :] = means[stop]
        return out

    def at(self, k: int) -> "_FixedThreshold":
        """A predictor for the k-th threshold."""
        return _FixedThreshold(self, k)


class _FixedThreshold:
    """One threshold of a ThresholdView, with the predictor interface."""

    def __init__(self, view: ThresholdView, k: int) -> None:
        self.view, self.k = view, k
        self.channels = view.channels

    def predict(self, triphones) -> np.ndarray:
        return self.view.predict_all(triphones)[self.k]
