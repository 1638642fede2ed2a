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
