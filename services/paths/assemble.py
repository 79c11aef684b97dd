"""A pattern's working runs (headland rings, sweep legs, cut-edge passes) joined into one path.

A run is a polyline flown with the camera or sprayer working. Runs are joined in order by
connections (not working): straight where the segment is free, else around the obstacles by
the visibility graph. A working segment never needs a detour: every run lies in free space.
"""

from __future__ import annotations

import shapely
from harpia.schemas.routing import visgraph
from harpia.schemas.routing.collision import CollisionModel
from harpia.schemas.routing.route import XY
from harpia.services.paths import headland
from harpia.services.paths.choice import Choice
from harpia.services.paths.order import order_parts
from harpia.services.paths.sweep import clip_leg
from shapely.geometry.base import BaseGeometry

Run = list[XY]


def headland_runs(area: BaseGeometry, spacing: float, count: int, here: XY) -> tuple[list[Run], int, BaseGeometry, XY]:
    """The headland passes as runs (outermost first, each ring from its point nearest to where
    the drone is, spiked into sharp corners), how many passes fit, the interior left to sweep,
    and where the passes end."""
    levels, interior = headland.passes(area, spacing, count)
    runs: list[Run] = []
    for rings in levels:
        left = list(rings)
        while left:
            k = min(range(len(left)), key=lambda i: (shapely.LineString(left[i]).distance(shapely.Point(here)), i))
            ring = headland.start_at(left.pop(k), here)
            runs.append(headland.spiked(ring, spacing))
            here = ring[-1]
    return runs, len(levels), interior, here


def sweep_runs(chosen: Choice | None, free: BaseGeometry) -> list[Run]:
    """Each cell's legs in flight order, clipped to free space (an extended end may leave it)."""
    runs: list[Run] = []
    for part in chosen.parts if chosen is not None else ():
        for a, b in part.sweep.legs(part.variant):
            runs.extend([p, q] for p, q in clip_leg(a, b, free))
    return runs


def cut_runs(area: BaseGeometry, region: BaseGeometry, here: XY) -> list[Run]:
    """Passes along the cut edges (headland.cut_edges), in the order and direction that keep
    the connections short, from `here`."""
    edges = headland.cut_edges(area, region)
    order = order_parts([[(e[0], e[-1]), (e[-1], e[0])] for e in edges], here)
    return [edges[i] if v == 0 else edges[i][::-1] for i, v in order]


def join(runs: list[Run], cmodel: CollisionModel) -> tuple[list[XY], list[bool]] | None:
    """The runs joined into one path with per-segment working flags; None if a connection has
    no way through free space or a working segment leaves it."""
    graph = visgraph.graph_for(cmodel)
    pts: list[XY] = [runs[0][0]]
    working: list[bool] = []

    def connect(q: XY, on: bool) -> bool:
        p = pts[-1]
        if p == q:
            return True
        if cmodel.segment_ok(p, q):
            pts.append(q)
            working.append(on)
            return True
        mid = graph.shortest(p, q)
        if mid is None or on:
            return False
        for m in mid[1:]:
            pts.append(m)
            working.append(False)
        return True

    for run in runs:
        if not connect(run[0], False) or not all(connect(q, True) for q in run[1:]):
            return None
    return pts, working
