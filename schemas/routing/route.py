"""What every planner returns: a route (local ENU metres) or an explicit "no route" with a reason."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

XY = tuple[float, float]


def polyline_length(points: Sequence[XY]) -> float:
    return float(sum(math.dist(a, b) for a, b in itertools.pairwise(points)))


@dataclass(frozen=True)
class Route:
    """A route validated against the collision model: first point = origin, last = destination."""

    points: tuple[XY, ...]
    planner: str
    length_m: float

    @staticmethod
    def of(points: Sequence[XY], planner: str) -> Route:
        pts = tuple((float(x), float(y)) for x, y in points)
        return Route(pts, planner, polyline_length(pts))

    @property
    def ok(self) -> bool:
        return True


@dataclass(frozen=True)
class NoRoute:
    """There is no route, and why (origin inside a zone, destination unreachable, ...)."""

    reason: str
    planner: str

    @property
    def ok(self) -> bool:
        return False


RouteResult = Route | NoRoute


def dedupe(points: Sequence[XY], tol: float = 1e-9) -> list[XY]:
    """Drop consecutive duplicates (zero-length legs) but keep the first and last point."""
    out: list[XY] = []
    for p in points:
        if not out or math.dist(out[-1], p) > tol:
            out.append(p)
    if len(out) == 1 and len(points) > 1:
        out.append(points[-1])
    return out
