"""Coverage patterns as the task planner needs them (PatternCost), and a sortie's piece of one.

A PatternCost holds the closed tour's length (one sortie from the region's point) and the open
pattern's stations: every vertex, with the metres along the pattern, the working metres so far
(the sprayed length), and the route length to every base and to the region's point. The
planner cuts sorties from them (services/planning/sorties.py); the mission asks for a piece
from_m..to_m and flies it. Both come from the same `pattern()`, cached per map, profile,
margin and spec, so the cut the planner made is the piece the mission flies.
"""

from __future__ import annotations

import bisect
import math

import msgspec
from harpia.schemas.drone import DroneProfile
from harpia.schemas.errors import InputError
from harpia.schemas.geo import FarmMap
from harpia.schemas.goals import Goal
from harpia.schemas.planning import PatternCost, PatternSpec, Station, StationRoute
from harpia.schemas.routing import visgraph
from harpia.schemas.routing.collision import CollisionModel, map_key
from harpia.schemas.routing.route import XY, NoRoute, Route
from harpia.schemas.sensors import spray_geometry, survey_geometry
from harpia.services.paths import coverage as cov

_CACHE: dict[tuple[object, ...], tuple[cov.Pattern, cov.Tour, PatternCost] | NoRoute] = {}
_CACHE_MAX = 256


def _route_m(cm: CollisionModel, a: XY, b: XY) -> float | None:
    if cm.segment_ok(a, b):
        return math.hypot(b[0] - a[0], b[1] - a[1])
    r = visgraph.plan(cm, a, b)
    return r.length_m if isinstance(r, Route) else None


def speed_alt(profile: DroneProfile, spec: PatternSpec) -> tuple[float, float]:
    """(speed m/s, altitude m) the pattern is flown at."""
    if spec.task == "survey":
        g = survey_geometry(profile, cov.spec_goal(spec), f"region {spec.region}")
        return g.speed_mps, g.alt_m
    sg = spray_geometry(profile, _rate_goal(spec))
    return sg.speed_mps, profile.tank.spray_alt_m


def _rate_goal(spec: PatternSpec) -> Goal:
    return Goal(action="pulverize", region=spec.region, rate_l_ha=spec.rate_l_ha)


def turn_seconds(pat: cov.Pattern, profile: DroneProfile, speed: float) -> list[float]:
    """Per vertex, the seconds its turn costs beyond length / speed (the coverage module's
    model when it has one, else none)."""
    per_vertex = getattr(cov, "turn_times_s", None)
    if per_vertex is None:
        return [0.0] * len(pat.points)
    return [float(x) for x in per_vertex(pat, profile, speed)]


def build(
    fmap: FarmMap, profile: DroneProfile, cm: CollisionModel, spec: PatternSpec
) -> tuple[cov.Pattern, cov.Tour, PatternCost] | NoRoute:
    key = (map_key(fmap), msgspec.json.encode(profile), cm.margin_m, msgspec.json.encode(spec))
    hit = _CACHE.get(key)
    if hit is not None:
        return hit
    if spec.region not in fmap.regions:
        raise InputError(f"map {fmap.name!r}: no region named {spec.region!r}")
    pat = cov.pattern(fmap, spec.region, spec.task, profile, cm, spec)
    out: tuple[cov.Pattern, cov.Tour, PatternCost] | NoRoute
    if isinstance(pat, NoRoute):
        out = pat
    else:
        tour = cov.tour(fmap, spec.region, pat, cm)
        out = tour if isinstance(tour, NoRoute) else (pat, tour, _cost(fmap, profile, cm, spec, pat, tour))
    if len(_CACHE) >= _CACHE_MAX:
        _CACHE.clear()
    _CACHE[key] = out
    return out


def _cost(
    fmap: FarmMap, profile: DroneProfile, cm: CollisionModel, spec: PatternSpec, pat: cov.Pattern, tour: cov.Tour
) -> PatternCost:
    speed, alt = speed_alt(profile, spec)
    home = fmap.location(spec.region)
    targets = {**{b: fmap.location(b) for b in sorted(fmap.bases)}, spec.region: home}
    cum = pat.cumulative
    turns = turn_seconds(pat, profile, speed)
    stations: list[Station] = []
    work = turn = 0.0
    for i, p in enumerate(pat.points):
        if i > 0 and pat.working[i - 1]:
            work += cum[i] - cum[i - 1]
        turn += turns[i]
        to = [StationRoute(to=n, m=m) for n, q in targets.items() if (m := _route_m(cm, p, q)) is not None]
        lon, lat = fmap.to_wgs84(*p)
        stations.append(Station(at_m=cum[i], working_m=work, lon=lon, lat=lat, routes=to, turn_s=turn))
    return PatternCost(
        spec=spec,
        tour_m=tour.route.length_m,
        length_m=cum[-1],
        working_m=work,
        alt_m=alt,
        speed_mps=speed,
        turn_s=turn,
        stations=stations,
    )


def piece(pat: cov.Pattern, from_m: float, to_m: float) -> tuple[list[XY], list[bool]]:
    """The pattern between from_m and to_m (clamped), with its segments' working flags."""
    cum = pat.cumulative
    a, b = max(0.0, min(from_m, cum[-1])), max(0.0, min(to_m, cum[-1]))
    if b < a:
        a, b = b, a

    def at(m: float) -> tuple[int, XY]:
        i = max(0, min(bisect.bisect_right(cum, m) - 1, len(cum) - 2))
        span = cum[i + 1] - cum[i]
        f = 0.0 if span <= 0.0 else (m - cum[i]) / span
        p, q = pat.points[i], pat.points[i + 1]
        return i, (p[0] + f * (q[0] - p[0]), p[1] + f * (q[1] - p[1]))

    if len(pat.points) < 2:
        return [pat.points[0]], []
    i, pa = at(a)
    j, pb = at(b)
    pts = [pa, *pat.points[i + 1 : j + 1], pb]
    flags = [pat.working[k] for k in range(i, j + 1)]
    out_p: list[XY] = [pts[0]]
    out_w: list[bool] = []
    for q, w in zip(pts[1:], flags, strict=True):
        if math.hypot(q[0] - out_p[-1][0], q[1] - out_p[-1][1]) > 1e-6:
            out_p.append(q)
            out_w.append(w)
    return out_p, out_w


def costs(fmap: FarmMap, profile: DroneProfile, cm: CollisionModel, specs: list[PatternSpec]) -> list[PatternCost]:
    """The PatternCost of every spec that can be flown (as with RegionCost, one that cannot is
    left out: the planner then refuses its goal, naming it); InputError for a bad spec."""
    out: list[PatternCost] = []
    for spec in specs:
        built = build(fmap, profile, cm, spec)
        if not isinstance(built, NoRoute):
            out.append(built[2])
    return out
