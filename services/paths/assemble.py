"""A pattern's working runs (headland rings, sweep legs, cut-edge passes) joined into one path.

A run is a polyline flown with the camera or sprayer working. Runs are joined in order by
connections (not working): straight where the segment is free, else around the obstacles by
the visibility graph. A working segment never needs a detour: every run lies in free space.
"""

from __future__ import annotations

import math
from collections.abc import Callable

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
TRIM_SLACK_M = 1.0
MIN_LINE_M = 1.0  # a trimmed survey line keeps at least this (the camera fires at its start)


def headland_runs(
    area: BaseGeometry, spacing: float, count: int, here: XY, ok: Callable[[XY, XY], bool] = lambda p, q: True
) -> tuple[list[Run], int, BaseGeometry, XY]:
    """The headland passes as runs (outermost first, each ring from its point nearest to where
    the drone is, spiked into sharp corners), how many passes fit, the interior left to sweep,
    and where the passes end. `ok` vets each spike (a segment check against free space)."""
    levels, interior = headland.passes(area, spacing, count)
    runs: list[Run] = []
    for rings in levels:
        left = list(rings)
        while left:
            k = min(range(len(left)), key=lambda i: (shapely.LineString(left[i]).distance(shapely.Point(here)), i))
            ring = headland.start_at(left.pop(k), here)
            runs.append(headland.spiked(ring, spacing, ok))
            here = ring[-1]
    return runs, len(levels), interior, here


def sweep_runs(chosen: Choice | None, free: BaseGeometry, trim: tuple[float, float] = (0.0, 0.0)) -> list[Run]:
    """Each cell's legs in flight order, clipped to free space (an extended end may leave it),
    and shortened by `trim` metres at their start and end (a survey's photos reach beyond
    the ends of its lines: survey_trim) where the end is the band's own edge, not a cut: a
    line clipped at a zone's margin must photograph the margin from the margin's edge."""
    runs: list[Run] = []
    for part in chosen.parts if chosen is not None else ():
        for a, b in part.sweep.legs(part.variant):
            for p, q in clip_leg(a, b, free):
                runs.append(list(_trimmed(p, q, (trim[0] if p == a else 0.0, trim[1] if q == b else 0.0))))
    return runs


def survey_trim(footprint_h_m: float, trigger_m: float) -> tuple[float, float]:
    """How far a survey line may stop short of its band's edge and still be photographed up to
    it. The camera fires as a working run starts, then every trigger_m (services/vehicle/
    payload.py): the first photo reaches h/2 back, the last one (at most trigger_m before the
    run's end) h/2 - trigger_m on. TRIM_SLACK_M is kept for rounding."""
    return max(0.0, footprint_h_m / 2.0 - TRIM_SLACK_M), max(0.0, footprint_h_m / 2.0 - trigger_m - TRIM_SLACK_M)


def _trimmed(a: XY, b: XY, trim: tuple[float, float]) -> tuple[XY, XY]:
    length = math.dist(a, b)
    t0, t1 = trim
    if t0 <= 0.0 and t1 <= 0.0:
        return a, b
    keep = max(MIN_LINE_M, length - t0 - t1)
    if keep >= length:
        return a, b
    # Trimmed by t0 and t1 when the line is long enough; else the middle MIN_LINE_M of it, in
    # the same proportion.
    f0 = (t0 if length - t0 - t1 >= MIN_LINE_M else (length - keep) * t0 / (t0 + t1)) / length
    f1 = f0 + keep / length
    return (
        (a[0] + f0 * (b[0] - a[0]), a[1] + f0 * (b[1] - a[1])),
        (a[0] + f1 * (b[0] - a[0]), a[1] + f1 * (b[1] - a[1])),
    )


def cut_runs(area: BaseGeometry, region: BaseGeometry, target: BaseGeometry, spacing: float, here: XY) -> list[Run]:
    """Passes along the cut edges (headland.cut_edges), each end pushed on until its flat cap
    covers `target` there (a cut edge meets the region's edge at a slant: stopping on the edge
    leaves the corner's triangle under the swath's cap), in the order and direction that keep
    the connections short, from `here`."""
    edges = [_reach(e, target, spacing) for e in headland.cut_edges(area, region)]
    order = order_parts([[(e[0], e[-1]), (e[-1], e[0])] for e in edges], here)
    return [edges[i] if v == 0 else edges[i][::-1] for i, v in order]


def _reach(run: Run, target: BaseGeometry, spacing: float) -> Run:
    return _push(_push(run[::-1], target, spacing)[::-1], target, spacing)


def _push(run: Run, target: BaseGeometry, spacing: float) -> Run:
    """The run with its last segment lengthened to the far end of `target` in the band the
    segment's swath covers beyond its end (at most one spacing: the flat cap's share)."""
    (ax, ay), (bx, by) = run[-2], run[-1]
    length = math.hypot(bx - ax, by - ay)
    if length <= 0.0:
        return run
    ux, uy = (bx - ax) / length, (by - ay) / length
    ahead = shapely.Polygon(
        [
            (bx - uy * spacing / 2, by + ux * spacing / 2),
            (bx - uy * spacing / 2 + ux * spacing, by + ux * spacing / 2 + uy * spacing),
            (bx + uy * spacing / 2 + ux * spacing, by - ux * spacing / 2 + uy * spacing),
            (bx + uy * spacing / 2, by - ux * spacing / 2),
        ]
    )
    left = shapely.intersection(ahead, target)
    if left.is_empty:
        return run
    c = shapely.get_coordinates(left)
    t = float(((c[:, 0] - bx) * ux + (c[:, 1] - by) * uy).max())
    return [*run[:-1], (bx + ux * t, by + uy * t)] if t > 0.0 else run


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
