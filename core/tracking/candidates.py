"""Candidate blobs near the markers: merge fragments of one blob, assign candidates to markers
within their gates, and tell whether another blob lies close by."""
from __future__ import annotations

import math

import numpy as np

from .identify import linear_sum_assignment


def dedupe(cands: list[list[float]], rows: list[tuple], lim: float) -> list[list[float]]:
    """Candidates that refined onto the same spot (fragments of one blob): keep the largest."""
    drop = set()
    l2 = lim * lim
    for u in range(len(cands)):
        for v in range(u + 1, len(cands)):
            a, b = cands[u], cands[v]
            if (a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 < l2:
                drop.add(u if rows[a[4]][2] < rows[b[4]][2] else v)
    return [c for j, c in enumerate(cands) if j not in drop] if drop else cands


def gated_match(pred, gate, cands, free, looks=None) -> tuple[list[int], list[float]]:
    """Gated assignment of candidates to markers: direct when unambiguous, else Hungarian.

    `looks(i, cand)` (optional) says whether a candidate can be marker i at all (its size and
    brightness), so a lost marker's widened gate does not pick up some other bright spot.
    """
    m = len(pred)
    match = [-1] * m
    dist = [math.inf] * m
    if not cands or not free:
        return match, dist
    near: dict[int, list[tuple[float, int]]] = {}
    claimed = [0] * len(cands)
    for i in free:
        px, py = pred[i]
        g2 = gate[i] * gate[i]
        lst = []
        for j, c in enumerate(cands):
            dx = c[0] - px
            dy = c[1] - py
            d2 = dx * dx + dy * dy
            if d2 <= g2 and (looks is None or looks(i, c)):
                lst.append((d2, j))
                claimed[j] += 1
        if lst:
            near[i] = lst
    if max(claimed) <= 1 and all(len(v) == 1 for v in near.values()):
        for i, lst in near.items():
            match[i] = lst[0][1]
            dist[i] = math.sqrt(lst[0][0])
        return match, dist
    rows = list(near)
    cost = np.full((len(rows), len(cands)), 1e6)
    for a, i in enumerate(rows):
        g2 = gate[i] * gate[i]
        for d2, j in near[i]:
            cost[a, j] = d2 / g2
    ri, ci = linear_sum_assignment(cost)
    for a, j in zip(ri.tolist(), ci.tolist()):
        if cost[a, j] < 1e6:
            i = rows[a]
            match[i] = j
            dist[i] = math.sqrt(cost[a, j]) * gate[i]
    return match, dist


def box_near(rows: list[tuple], own: int, x: float, y: float, reach: float) -> bool:
    """Whether another bright blob's box comes within `reach` of (x, y) (crop coordinates)."""
    for j, row in enumerate(rows):
        if j == own:
            continue
        dx = max(row[4] - x, x - (row[6] - 1), 0.0)
        dy = max(row[5] - y, y - (row[7] - 1), 0.0)
        if dx * dx + dy * dy <= reach * reach:
            return True
    return False
