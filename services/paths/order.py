"""The order in which to fly a pattern's parts, and which way round each one.

Each part (a cell's sweep, a headland ring) offers variants, each an (entry, exit) pair. The
order minimises the straight-line length of the connections, from `start`, through every part
once, back to `start` (the tour from the region's point is what the task planner pays for):
exactly by dynamic programming over subsets up to EXACT_MAX parts, greedily (nearest next entry)
beyond. Ties keep the lower index, so the order is deterministic.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from harpia.schemas.routing.route import XY

EXACT_MAX = 8
Variants = Sequence[tuple[XY, XY]]


def _greedy(parts: Sequence[Variants], start: XY) -> list[tuple[int, int]]:
    left = set(range(len(parts)))
    here = start
    out: list[tuple[int, int]] = []
    while left:
        best = min(
            ((math.dist(here, parts[i][v][0]), i, v) for i in sorted(left) for v in range(len(parts[i]))),
        )
        _, i, v = best
        out.append((i, v))
        left.remove(i)
        here = parts[i][v][1]
    return out


def order_parts(parts: Sequence[Variants], start: XY) -> list[tuple[int, int]]:
    """(part index, variant) in flight order."""
    n = len(parts)
    if n == 0:
        return []
    if n > EXACT_MAX:
        return _greedy(parts, start)
    # Nodes: (part, variant) pairs; dist[a, b] = from a's exit to b's entry.
    nodes = [(i, v) for i in range(n) for v in range(len(parts[i]))]
    part_of = np.asarray([i for i, _ in nodes])
    entry = np.asarray([parts[i][v][0] for i, v in nodes], dtype=float)
    exit_ = np.asarray([parts[i][v][1] for i, v in nodes], dtype=float)
    dist = np.hypot(exit_[:, None, 0] - entry[None, :, 0], exit_[:, None, 1] - entry[None, :, 1])
    home = np.asarray(start, dtype=float)
    m = len(nodes)
    # cost[mask, a]: shortest connections from start through the parts in mask, ending as node a.
    cost = np.full((1 << n, m), np.inf)
    back = np.full((1 << n, m), -1, dtype=np.int64)
    cost[1 << part_of, np.arange(m)] = np.hypot(*(entry - home).T)
    for mask in range(1, 1 << n):
        c = cost[mask]
        if not np.isfinite(c).any():
            continue
        cand = c[:, None] + dist  # from each node (inf if not ending mask) to each node
        src = np.argmin(cand, axis=0)  # first (lowest) source on ties
        best = cand[src, np.arange(m)]
        for t in range(m):
            j = int(part_of[t])
            if mask & (1 << j):
                continue
            nm = mask | (1 << j)
            if best[t] < cost[nm, t]:
                cost[nm, t] = best[t]
                back[nm, t] = src[t]
    full = (1 << n) - 1
    total = cost[full] + np.hypot(*(exit_ - home).T)
    a = int(np.argmin(total))
    mask = full
    out: list[tuple[int, int]] = []
    while a >= 0:
        out.append(nodes[a])
        prev = int(back[mask, a])
        mask &= ~(1 << int(part_of[a]))
        a = prev
    return out[::-1]
