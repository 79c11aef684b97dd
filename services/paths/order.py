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
    inf = math.inf
    # cost[mask][(i, v)]: shortest connections from start through `mask`, ending with part i as v.
    cost: dict[tuple[int, int, int], float] = {}
    back: dict[tuple[int, int, int], tuple[int, int, int] | None] = {}
    for i in range(n):
        for v, (entry, _) in enumerate(parts[i]):
            cost[(1 << i, i, v)] = math.dist(start, entry)
            back[(1 << i, i, v)] = None
    for mask in range(1, 1 << n):
        for i in range(n):
            if not mask & (1 << i):
                continue
            for v in range(len(parts[i])):
                here_key = (mask, i, v)
                c = cost.get(here_key, inf)
                if c == inf:
                    continue
                here = parts[i][v][1]
                for j in range(n):
                    if mask & (1 << j):
                        continue
                    for w, (entry, _) in enumerate(parts[j]):
                        nk = (mask | (1 << j), j, w)
                        nc = c + math.dist(here, entry)
                        if nc < cost.get(nk, inf):
                            cost[nk] = nc
                            back[nk] = here_key
    full = (1 << n) - 1
    end = min(
        ((cost[(full, i, v)] + math.dist(parts[i][v][1], start), i, v) for i in range(n) for v in range(len(parts[i]))),
    )
    step: tuple[int, int, int] | None = (full, end[1], end[2])
    out: list[tuple[int, int]] = []
    while step is not None:
        out.append((step[1], step[2]))
        step = back[step]
    return out[::-1]
