"""Coverage patterns: headland passes and boustrophedon sweeps over a region, entry to exit.

Spacing: for a survey, the camera footprint across track times (1 - side overlap)
(schemas/sensors.py); for spraying, the tank's swath. The area covered is `region ∩ free space`
(free space already excludes the buffered no-fly zones). With `spec.headland = k`, k passes run
along the inside of that area's boundary first (headland.py); the rest is decomposed into cells
(cells.py: one cell when convex), and choice.py picks the cells' sweep directions and their
order by the least modelled flight time, turns included (kinematics.py), over every edge
direction and a 5° grid, folded and tie-broken so that GEOS releases agree. Sweep lines reach
the area's edge under their whole swath (sweep.py) and are clipped to free space; connections
that a straight leg cannot make are routed with the visibility graph. `tour` closes the pattern
from and to `fmap.location(region)`; its length, connections included, is the task planner's
cost of the action, and the mission flies exactly these waypoints.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Literal

import shapely
from harpia.schemas import motion
from harpia.schemas.drone import DroneProfile
from harpia.schemas.errors import InputError
from harpia.schemas.geo import FarmMap
from harpia.schemas.goals import Goal, Overlap
from harpia.schemas.planning import PatternSpec
from harpia.schemas.routing import visgraph
from harpia.schemas.routing.collision import CollisionModel
from harpia.schemas.routing.route import XY, NoRoute, Route, RouteResult
from harpia.schemas.sensors import spray_geometry, survey_geometry
from harpia.services.paths import assemble
from harpia.services.paths.choice import choose
from harpia.services.paths.kinematics import extra_time_s, vertex_extra_s
from harpia.services.paths.sweep import clip_leg, edge_angles, fold
from shapely import affinity
from shapely.geometry.base import BaseGeometry

Task = Literal["survey", "spray"]
NAME = "coverage"


@dataclass(frozen=True)
class Pattern:
    """A region's open coverage pattern, entry to exit, collision-free."""

    points: tuple[XY, ...]
    working: tuple[bool, ...]  # per segment: on a sweep line (camera/sprayer working) or a connection
    spacing_m: float
    angle_rad: float  # the sweep direction in the local frame (of the largest cell)
    cells: int = 1  # boustrophedon cells swept one after the other
    headland: int = 0  # perimeter passes flown before the sweep
    cell_angles: tuple[float, ...] = ()  # each cell's direction, in flight order

    @property
    def cumulative(self) -> list[float]:
        """Metres along the pattern at each point."""
        out = [0.0]
        for a, b in zip(self.points, self.points[1:], strict=False):
            out.append(out[-1] + math.hypot(b[0] - a[0], b[1] - a[1]))
        return out

    @property
    def length_m(self) -> float:
        return self.cumulative[-1]

    @property
    def working_m(self) -> float:
        c = self.cumulative
        return sum(c[i + 1] - c[i] for i, w in enumerate(self.working) if w)


def spec_goal(spec: PatternSpec | None) -> Goal | None:
    """The survey parameters of a spec as the Goal that sensors.py reads."""
    if spec is None:
        return None
    front = spec.front_overlap * 100.0 if spec.front_overlap >= 0.0 else -1.0
    side = spec.side_overlap * 100.0 if spec.side_overlap >= 0.0 else -1.0
    return Goal(action="take_image", region=spec.region, gsd_cm=spec.gsd_cm, overlap=Overlap(front=front, side=side))


def line_spacing(profile: DroneProfile, task: Task, spec: PatternSpec | None = None) -> float:
    if task == "survey":
        return survey_geometry(profile, spec_goal(spec), f"region {spec.region}" if spec else "camera").spacing_m
    if task == "spray":
        return float(profile.tank.swath_m)
    raise InputError(f"task {task!r}: must be survey or spray")


def long_side_angle(poly: BaseGeometry) -> float:
    """Direction (radians, folded into [0, pi)) of the long side of the minimum-area bounding
    rectangle, found over the convex hull's edge directions (rotating calipers) rather than with
    GEOS's minimum_rotated_rectangle, whose vertex order differs between GEOS releases. The
    bench's reference direction: the pattern itself uses `choice.choose`."""
    hull = poly.convex_hull
    best: tuple[float, float] | None = None  # (area, angle of the long side)
    for a in edge_angles(hull):
        rot = affinity.rotate(hull, -a, origin=(0.0, 0.0), use_radians=True)
        x0, y0, x1, y1 = rot.bounds
        w, h = x1 - x0, y1 - y0
        side = a if w >= h else fold(a + math.pi / 2.0)
        area = w * h
        if best is None or area < best[0] * (1.0 - 1e-9) or (area <= best[0] * (1.0 + 1e-9) and side < best[1]):
            best = (area, side)
    return 0.0 if best is None else best[1]


def pattern_speed(profile: DroneProfile, task: Task, spec: PatternSpec | None = None) -> float:
    """The speed the pattern is flown at (the camera's trigger rate or the pump's flow may cap it)."""
    if task == "survey":
        return survey_geometry(profile, spec_goal(spec), f"region {spec.region}" if spec else "camera").speed_mps
    return spray_geometry(profile).speed_mps


def ref_accel(profile: DroneProfile) -> float:
    """The acceleration the vehicle's reference point keeps to (schemas/motion.py)."""
    return profile.max_accel_mps2 * motion.REFERENCE_ACCEL_FRACTION


def turn_time_s(pattern: Pattern, profile: DroneProfile, speed_mps: float) -> float:
    """The seconds a pattern's corners cost beyond length / speed (kinematics.py's model)."""
    return extra_time_s(pattern.points, speed_mps, ref_accel(profile))


def turn_times_s(pattern: Pattern, profile: DroneProfile, speed_mps: float) -> list[float]:
    """The same, per point of the pattern (they add up to turn_time_s)."""
    return vertex_extra_s(pattern.points, speed_mps, ref_accel(profile))


def pattern(
    fmap: FarmMap,
    region: str,
    task: Task,
    profile: DroneProfile,
    cmodel: CollisionModel,
    spec: PatternSpec | None = None,
) -> Pattern | NoRoute:
    """The open pattern over `region ∩ free space`: headland passes, then the cells' sweeps in
    the order and directions of least modelled time, then (spraying an area that a no-fly
    zone's margin or the map's boundary cuts) a pass along the cut edges."""
    if region not in fmap.regions:
        raise InputError(f"map {fmap.name!r}: no region named {region!r}")
    spacing = line_spacing(profile, task, spec)
    speed = pattern_speed(profile, task, spec)
    poly = fmap.regions[region]
    area = shapely.make_valid(poly.intersection(cmodel.free))
    if area.is_empty or area.area <= 0.0:
        return NoRoute(f"region {region} lies entirely inside no-fly zones (or their margin)", NAME)
    count = spec.headland if spec is not None else 0
    runs, flown, interior, here = assemble.headland_runs(area, spacing, count, fmap.location(region), cmodel.segment_ok)
    chosen = choose(interior, spacing, speed, ref_accel(profile), here) if not interior.is_empty else None
    trim = (0.0, 0.0)
    if task == "survey":
        g = survey_geometry(profile, spec_goal(spec), f"region {spec.region}" if spec else "camera")
        trim = assemble.survey_trim(g.footprint_h_m, g.trigger_m)
    runs += assemble.sweep_runs(chosen, cmodel.free, trim)
    if runs and task == "spray" and area.area < poly.area * (1.0 - 1e-9):
        # Where a zone's margin (or the map's boundary) cuts the region, sweep lines stop at the
        # cut, short of the margin band that the coverage goal still asks for (region minus the
        # raw zones, schemas/routing/covered.py): a pass on the cut's edge sprays half a swath
        # into the margin (all of it when the margin is at most half a swath), and the corners
        # that slanted line ends leave at the cut.
        target = shapely.make_valid(poly.difference(cmodel.raw_zones))
        edges = assemble.cut_runs(area, poly, target, spacing, runs[-1][-1])
        runs += [p for e in edges for p in _free_parts(e, cmodel)]
    if not runs:
        return NoRoute(f"region {region}: no pattern line fits in the free part of the region", NAME)
    joined = assemble.join(runs, cmodel)
    if joined is None:
        return NoRoute(f"region {region}: pattern pieces are not connected in free space", NAME)
    pts, working = joined
    if not cmodel.route_ok(pts):
        return NoRoute(f"region {region}: internal check failed: the pattern is not collision-free", NAME)
    parts = chosen.parts if chosen is not None else ()
    return Pattern(
        tuple(pts),
        tuple(working),
        spacing,
        chosen.angle if chosen is not None and parts else 0.0,
        cells=len(parts),
        headland=flown,
        cell_angles=tuple(p.sweep.angle for p in parts),
    )


def _free_parts(run: list[XY], cmodel: CollisionModel) -> list[list[XY]]:
    """A cut pass whose pushed ends left free space, cut back to the parts inside it."""
    if cmodel.route_ok(run):
        return [run]
    out: list[list[XY]] = []
    for a, b in itertools.pairwise(run):
        for p, q in clip_leg(a, b, cmodel.free):
            if out and out[-1][-1] == p:
                out[-1].append(q)
            else:
                out.append([p, q])
    return out


@dataclass(frozen=True)
class Tour:
    """A pattern flown from the region's point and back: what one-sortie coverage flies."""

    route: Route
    working: tuple[bool, ...]
    approach_m: float  # from the region's point to the pattern's entry


def tour(fmap: FarmMap, region: str, pat: Pattern, cmodel: CollisionModel) -> Tour | NoRoute:
    home = fmap.location(region)
    first = visgraph.plan(cmodel, home, pat.points[0])
    if isinstance(first, NoRoute):
        return NoRoute(f"region {region}: cannot reach the pattern from {home}: {first.reason}", NAME)
    last = visgraph.plan(cmodel, pat.points[-1], home)
    if isinstance(last, NoRoute):
        return NoRoute(f"region {region}: cannot return from the pattern: {last.reason}", NAME)
    pts = [*first.points, *pat.points[1:], *last.points[1:]]
    working = [False] * (len(first.points) - 1) + list(pat.working) + [False] * (len(last.points) - 1)
    # dedupe drops repeated points (a pattern entry on the region's point): drop their segments too.
    keep_pts: list[XY] = [pts[0]]
    keep_w: list[bool] = []
    for q, w in zip(pts[1:], working, strict=True):
        if q != keep_pts[-1]:
            keep_pts.append(q)
            keep_w.append(w)
    if not cmodel.route_ok(keep_pts):
        return NoRoute(f"region {region}: internal check failed: the pattern is not collision-free", NAME)
    return Tour(Route.of(keep_pts, NAME), tuple(keep_w), first.length_m)


def coverage(
    fmap: FarmMap,
    region: str,
    task: Task,
    profile: DroneProfile,
    cmodel: CollisionModel,
    spec: PatternSpec | None = None,
) -> RouteResult:
    """The closed tour over a region from its point (the task planner's one-sortie cost)."""
    pat = pattern(fmap, region, task, profile, cmodel, spec)
    if isinstance(pat, NoRoute):
        return pat
    t = tour(fmap, region, pat, cmodel)
    return t if isinstance(t, NoRoute) else t.route
