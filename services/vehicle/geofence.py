"""The vehicle's own geofence: whole-segment route checks and the violation check of each tick.

Routes are checked with whole segments (no sampling, no margin): a segment may touch a no-fly
zone's edge or vertex (shortest paths run along them) but not cross its interior, and must stay
covered by the boundary. The tick check tests the drone's position against the zones' interiors;
positions closer than `TOUCH_TOLERANCE_M` to an edge count as touching, so that float error on a
route that runs along an edge does not raise a violation.
"""

from __future__ import annotations

from collections.abc import Sequence

import shapely
from harpia.schemas.geo import FarmMap
from shapely.geometry import LineString, Point

TOUCH_TOLERANCE_M = 0.05
_INTERIORS = "T********"


class Geofence:
    def __init__(self, fmap: FarmMap) -> None:
        self.nfz = dict(fmap.nfz)
        self.boundary = fmap.boundary
        # Shrunk copies for the tick check (touching is allowed); prepared for fast point tests.
        self._inner = {n: z.buffer(-TOUCH_TOLERANCE_M) for n, z in self.nfz.items()}
        self._fence = fmap.boundary.buffer(TOUCH_TOLERANCE_M)
        for g in (*self._inner.values(), self._fence, self.boundary, *self.nfz.values()):
            shapely.prepare(g)
        self._any = shapely.union_all(list(self._inner.values())) if self._inner else None
        if self._any is not None:
            shapely.prepare(self._any)
        # Every edge the drone could cross to change the answer of `violation`.
        self._edges = shapely.union_all([self._fence.boundary, *(z.boundary for z in self._inner.values())])
        shapely.prepare(self._edges)
        self._budget = 0.0  # metres the drone may move before the next exact test
        self._last = ""

    def route_problem(self, points: Sequence[tuple[float, float]]) -> str:
        """'' when every segment is clear; else a reason naming the segment and the zone."""
        if len(points) == 1:
            p = Point(points[0])
            if not self.boundary.covers(p):
                return "waypoint 0 lies outside the boundary"
            for name, z in self.nfz.items():
                if z.relate_pattern(p, _INTERIORS):
                    return f"waypoint 0 lies inside no-fly zone {name!r}"
            return ""
        for i in range(len(points) - 1):
            a, b = points[i], points[i + 1]
            seg: LineString | Point = LineString([a, b]) if a != b else Point(a)
            if not self.boundary.covers(seg):
                return f"segment {i} leaves the boundary"
            for name, z in self.nfz.items():
                if z.relate_pattern(seg, _INTERIORS):
                    return f"segment {i} enters no-fly zone {name!r}"
        return ""

    def check(self, x: float, y: float, moved_m: float) -> str:
        """`violation`, skipping the exact test while the drone cannot have crossed an edge: the
        answer can only change by crossing one, so after an exact test it holds for as many metres
        as the distance to the nearest edge. Same answers as `violation`, at a fraction of the cost."""
        self._budget -= moved_m
        if self._budget > 0.0:
            return self._last
        self._last = self.violation(x, y)
        self._budget = float(shapely.distance(self._edges, Point(x, y))) - 1e-6
        return self._last

    def violation(self, x: float, y: float) -> str:
        """'' when the point is allowed; else the zone's name, or 'boundary'."""
        if not shapely.contains_xy(self._fence, x, y):
            return "boundary"
        if self._any is not None and shapely.contains_xy(self._any, x, y):
            for name, z in self._inner.items():
                if shapely.contains_xy(z, x, y):
                    return str(name)
        return ""
