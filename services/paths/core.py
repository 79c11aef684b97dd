"""The paths service core: route, coverage and distance-table requests in, replies out.

The reply depends only on the map, the profile, the selector model it is given and the request
(its seed seeds the planner's RNG). The wall-clock figure `wall_time_s` (excluded from replay
comparison) is left at 0 here: the shell measures it around the step.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import msgspec
import numpy as np
from harpia.schemas.base import GeoPoint
from harpia.schemas.drone import DroneProfile
from harpia.schemas.errors import InputError
from harpia.schemas.geo import FarmMap
from harpia.schemas.paths import (
    CoverageReply,
    CoverageRequest,
    DistanceReply,
    DistanceRequest,
    RouteReply,
    RouteRequest,
)
from harpia.schemas.planning import PatternCost, PatternSpec
from harpia.schemas.routing.collision import CollisionModel, collision_model
from harpia.schemas.routing.route import XY, NoRoute, Route, RouteResult
from harpia.schemas.sensors import survey_geometry
from harpia.schemas.topics import PATHS_REPLY, PATHS_REQUEST
from harpia.services.mesh.runner import Out
from harpia.services.paths import patterns, planners
from harpia.services.paths.coverage import spec_goal
from harpia.services.paths.selector import KnnModel
from harpia.services.paths.selector import choose as choose_planner
from harpia.services.paths.table import distance_table, distance_table_with

REQUEST_TOPIC = PATHS_REQUEST
REPLY_TOPIC = PATHS_REPLY


@dataclass(frozen=True)
class PathsState:
    fmap: FarmMap
    profile: DroneProfile
    cmodel: CollisionModel
    seed: int
    # None: no model trained, auto takes the visibility graph. Not compared: numpy inside.
    selector: KnnModel | None = field(compare=False)
    answered: int = 0


def plan_route(
    cmodel: CollisionModel, o: XY, d: XY, planner: str, battery_pct: float, seed: int, selector: KnnModel | None
) -> RouteResult:
    """One route with the named planner (`auto`: the selector's choice; if that planner finds
    nothing, the exact planner answers, and the result names it)."""
    rng = np.random.default_rng(seed)
    name = choose_planner(selector, cmodel, o, d, battery_pct) if planner == "auto" else planner
    r = planners.run(name, cmodel, o, d, rng)
    if planner == "auto" and isinstance(r, NoRoute) and name != "visgraph":
        r = planners.run("visgraph", cmodel, o, d, rng)
    return r


def _geo(
    fmap: FarmMap, pts: tuple[XY, ...], first: GeoPoint | None = None, last: GeoPoint | None = None
) -> list[GeoPoint]:
    out = [GeoPoint(lon=lon, lat=lat) for lon, lat in (fmap.to_wgs84(x, y) for x, y in pts)]
    # The ends are the request's own points, bit for bit (no round trip through the frame).
    if first is not None and out:
        out[0] = first
    if last is not None and out:
        out[-1] = last
    return out


def on_route(st: PathsState, req: RouteRequest) -> RouteReply:
    o = st.fmap.to_local(req.origin.lon, req.origin.lat)
    d = st.fmap.to_local(req.dest.lon, req.dest.lat)
    try:
        r = plan_route(st.cmodel, o, d, req.planner, req.battery_pct, req.seed, st.selector)
    except InputError as e:
        return RouteReply(req_id=req.req_id, ok=False, planner=req.planner, reason=str(e))
    if isinstance(r, NoRoute):
        return RouteReply(req_id=req.req_id, ok=False, planner=r.planner or req.planner, reason=r.reason)
    return RouteReply(
        req_id=req.req_id,
        ok=True,
        planner=r.planner,
        waypoints=_geo(st.fmap, r.points, req.origin, req.dest),
        length_m=r.length_m,
    )


def on_coverage(st: PathsState, req: CoverageRequest) -> CoverageReply:
    fail = msgspec.structs.replace
    base = CoverageReply(req_id=req.req_id, region=req.region, task=req.task, ok=False)
    spec = req.spec()
    try:
        built = patterns.build(st.fmap, st.profile, st.cmodel, spec)
    except InputError as e:
        return fail(base, reason=str(e))
    if isinstance(built, NoRoute):
        return fail(base, reason=built.reason)
    pat, tour, cost = built
    if req.to_m > 0.0:
        pts, working = patterns.piece(pat, req.from_m, req.to_m)
        length = sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in itertools.pairwise(pts))
        approach, start = 0.0, min(req.from_m, cost.length_m)
    else:
        pts, working, length = list(tour.route.points), list(tour.working), tour.route.length_m
        approach, start = tour.approach_m, 0.0
    trigger = 0.0
    if req.task == "survey":
        trigger = survey_geometry(st.profile, spec_goal(spec), f"region {req.region}").trigger_m
    return CoverageReply(
        req_id=req.req_id,
        region=req.region,
        task=req.task,
        ok=True,
        waypoints=_geo(st.fmap, tuple(pts)),
        working=working,
        length_m=length,
        alt_m=cost.alt_m,
        speed_mps=cost.speed_mps,
        trigger_m=trigger,
        approach_m=approach,
        pattern_from_m=start,
        pattern_m=cost.length_m,
    )


def _pattern_costs(st: PathsState, specs: list[PatternSpec]) -> tuple[list[PatternCost], str]:
    try:
        return patterns.costs(st.fmap, st.profile, st.cmodel, specs), ""
    except InputError as e:
        return [], str(e)


def on_distances(st: PathsState, req: DistanceRequest) -> DistanceReply:
    known = set(st.fmap.names())
    unknown = [n for n in req.names if n not in known]
    if unknown:
        return DistanceReply(req_id=req.req_id, ok=False, reason=f"unknown location(s): {', '.join(unknown)}")
    extra = {f"here_{i}": st.fmap.to_local(p.lon, p.lat) for i, p in enumerate(req.extra)}
    # With patterns asked for (a mission's goals), region costs of those regions only: a region's
    # patterns cost ~50 ms each, and the planner reads the goals' own (PatternCost) anyway.
    regions = sorted({sp.region for sp in req.patterns} | set(req.names)) if req.patterns else None
    if extra:
        dists, costs = distance_table_with(st.fmap, st.profile, extra, st.cmodel.margin_m, regions)
    else:
        dists, costs = distance_table(st.fmap, st.profile, st.cmodel.margin_m, regions)
    if req.names:
        keep = set(req.names) | set(extra)
        dists = [x for x in dists if x.a in keep and x.b in keep]
        costs = [c for c in costs if c.region in keep]
    pats, why = _pattern_costs(st, req.patterns)
    if why:
        return DistanceReply(req_id=req.req_id, ok=False, reason=why)
    return DistanceReply(req_id=req.req_id, ok=True, distances=dists, coverage=costs, patterns=pats)


def step(st: PathsState, topic_name: str, msg: Any, now: float) -> tuple[PathsState, Out]:
    if topic_name != REQUEST_TOPIC:
        return st, []
    handlers: dict[type, Callable[[PathsState, Any], msgspec.Struct]] = {
        RouteRequest: on_route,
        CoverageRequest: on_coverage,
        DistanceRequest: on_distances,
    }
    h = handlers.get(type(msg))
    if h is None:
        return st, []
    reply = h(st, msg)
    return replace(st, answered=st.answered + 1), [(REPLY_TOPIC, reply)]


def make_core(
    fmap: FarmMap, profile: DroneProfile, seed: int = 0, margin_m: float = 10.0, *, selector: KnnModel | None
) -> tuple[Callable[[PathsState, str, Any, float], tuple[PathsState, Out]], PathsState]:
    """The step function and its initial state; the collision model and graph are built here.
    selector: the parsed planner-selector model (selector_file.load_selector()), read by the
    caller when it builds the core, never on a request."""
    cm = collision_model(fmap, margin_m)
    from harpia.schemas.routing.visgraph import graph_for

    graph_for(cm)  # build the graph before the first request, not during it
    return step, PathsState(fmap=fmap, profile=profile, cmodel=cm, seed=seed, selector=selector)


__all__ = ["PathsState", "Route", "make_core", "plan_route", "step"]
