"""Coverage patterns: a lawnmower over a region, as a closed tour from and to the region's point.

Lines run parallel to the long side of the region's minimum rotated rectangle (fewest turns).
Spacing: for a survey, the camera footprint across track, `2 h tan(fov_x / 2)`, times
`1 - overlap`; for spraying, the tank's swath. Each line is clipped to `region ∩ free space`
(free space already excludes the buffered no-fly zones), the pieces are flown boustrophedon, and
every connection that a straight leg cannot make is routed with the visibility graph. The tour
starts and ends at `fmap.location(region)`; its length, connections included, is the task
planner's cost of the action, and the mission flies exactly these waypoints.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
import shapely
from harpia.schemas.drone import DroneProfile
from harpia.schemas.errors import InputError
from harpia.schemas.geo import FarmMap
from harpia.schemas.routing import visgraph
from harpia.schemas.routing.collision import CollisionModel
from harpia.schemas.routing.route import XY, NoRoute, Route, RouteResult, dedupe
from shapely import affinity
from shapely.geometry import LineString, MultiLineString
from shapely.geometry.base import BaseGeometry

Task = Literal["survey", "spray"]
NAME = "coverage"
_MIN_PIECE_M = 1e-3  # pieces shorter than this are tangencies, not lines to fly


def line_spacing(profile: DroneProfile, task: Task) -> float:
    if task == "survey":
        cam = profile.camera
        footprint = 2.0 * cam.survey_alt_m * math.tan(math.radians(cam.fov_x_deg) / 2.0)
        return float(footprint * (1.0 - cam.overlap))
    if task == "spray":
        return float(profile.tank.swath_m)
    raise InputError(f"task {task!r}: must be survey or spray")


def long_side_angle(poly: BaseGeometry) -> float:
    """Direction (radians) of the long side of the minimum rotated rectangle."""
    rect = poly.minimum_rotated_rectangle
    if rect.geom_type != "Polygon":
        return 0.0
    c = np.asarray(rect.exterior.coords)[:5, :2]
    sides = np.diff(c, axis=0)
    k = int(np.argmax(np.hypot(sides[:, 0], sides[:, 1])))
    # A side and its opposite are the same direction, but which one comes first depends on the
    # rectangle's starting vertex, which GEOS releases choose differently (3.11 and 3.14 differ):
    # fold into [0, pi) so that the pattern does not flip with the library. Sides within 1e-9 of
    # pi are horizontal ones that rounding pushed below zero: they fold to 0, not to pi.
    theta = math.atan2(float(sides[k, 1]), float(sides[k, 0])) % math.pi
    return 0.0 if math.pi - theta < 1e-9 else theta


def _pieces(geom: BaseGeometry) -> list[tuple[float, float]]:
    """x-intervals of a horizontal line's intersection with the area."""
    out: list[tuple[float, float]] = []
    parts = geom.geoms if isinstance(geom, MultiLineString) or hasattr(geom, "geoms") else [geom]
    for g in parts:
        if isinstance(g, LineString) and g.length > _MIN_PIECE_M:
            xs = [c[0] for c in g.coords]
            out.append((min(xs), max(xs)))
    return sorted(out)


def sweep_lines(area: BaseGeometry, spacing: float) -> list[list[tuple[float, float, float]]]:
    """Per line (bottom to top): its pieces (y, x0, x1) inside `area`, in a frame where lines are horizontal."""
    minx, miny, maxx, maxy = area.bounds
    height = maxy - miny
    n = max(1, math.ceil(height / spacing - 1e-9))
    # n lines centred in the band: the outer ones half a spacing (or less) from the edges.
    ys = miny + height / 2.0 + (np.arange(n) - (n - 1) / 2.0) * (height / n if n > 1 else 0.0)
    lines = shapely.linestrings([[(minx - 1.0, y), (maxx + 1.0, y)] for y in ys])
    cuts = shapely.intersection(lines, area)
    return [[(float(y), a, b) for a, b in _pieces(g)] for y, g in zip(ys, cuts, strict=True)]


def coverage(fmap: FarmMap, region: str, task: Task, profile: DroneProfile, cmodel: CollisionModel) -> RouteResult:
    if region not in fmap.regions:
        raise InputError(f"map {fmap.name!r}: no region named {region!r}")
    spacing = line_spacing(profile, task)
    poly = fmap.regions[region]
    theta = long_side_angle(poly)
    area = shapely.make_valid(poly.intersection(cmodel.free))
    if area.is_empty or area.area <= 0.0:
        return NoRoute(f"region {region} lies entirely inside no-fly zones (or their margin)", NAME)
    rot = affinity.rotate(area, -theta, origin=(0.0, 0.0), use_radians=True)
    lines = [ln for ln in sweep_lines(rot, spacing) if ln]
    c, s = math.cos(theta), math.sin(theta)

    def back(x: float, y: float) -> XY:
        return (c * x - s * y, s * x + c * y)

    legs: list[tuple[XY, XY]] = []
    for k, pieces in enumerate(lines):
        ordered = pieces if k % 2 == 0 else [(y, b, a) for y, a, b in reversed(pieces)]
        legs.extend((back(a, y), back(b, y)) for y, a, b in ordered)
    if not legs:
        return NoRoute(f"region {region}: no pattern line fits in the free part of the region", NAME)
    home = fmap.location(region)
    graph = visgraph.graph_for(cmodel)
    pts: list[XY] = []

    def connect(p: XY, q: XY) -> bool:
        """Append the way from p (already last in pts) to q."""
        if cmodel.segment_ok(p, q):
            pts.append(q)
            return True
        mid = graph.shortest(p, q)
        if mid is None:
            return False
        pts.extend(mid[1:])
        return True

    first = visgraph.plan(cmodel, home, legs[0][0])
    if isinstance(first, NoRoute):
        return NoRoute(f"region {region}: cannot reach the pattern from {home}: {first.reason}", NAME)
    pts.extend(first.points)
    for i, (a, b) in enumerate(legs):
        if i > 0 and not connect(pts[-1], a):
            return NoRoute(f"region {region}: pattern pieces are not connected in free space", NAME)
        if not connect(a, b):
            return NoRoute(f"region {region}: pattern pieces are not connected in free space", NAME)
    last = visgraph.plan(cmodel, pts[-1], home)
    if isinstance(last, NoRoute):
        return NoRoute(f"region {region}: cannot return from the pattern: {last.reason}", NAME)
    pts.extend(last.points[1:])
    pts = dedupe(pts)
    if not cmodel.route_ok(pts):
        return NoRoute(f"region {region}: internal check failed: the pattern is not collision-free", NAME)
    return Route.of(pts, NAME)
