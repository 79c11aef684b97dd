"""The task planner's distance table: route lengths between every base and region, and the
lengths of every region's coverage patterns, cached per (map, profile, margin) in the process.

Lengths are visibility-graph optima (obstacle-aware, escape legs included), in both directions.
A pair without a route is left out of the table (the task planner then cannot fly that leg); a
region whose pattern cannot be flown is left out of the coverage list.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import msgspec
from harpia.schemas.drone import DroneProfile
from harpia.schemas.errors import InputError
from harpia.schemas.geo import FarmMap
from harpia.schemas.planning import Distance, PatternSpec, RegionCost
from harpia.schemas.routing import visgraph
from harpia.schemas.routing.collision import CollisionModel, collision_model, map_key
from harpia.schemas.routing.route import XY, NoRoute, Route
from harpia.services.paths import patterns

MARGIN_M = 10.0  # the safety margin around no-fly zones every service uses unless told otherwise
_TABLES: dict[tuple[object, ...], tuple[list[Distance], list[RegionCost]]] = {}


def _lengths(cm: CollisionModel, points: Mapping[str, XY], pairs: list[tuple[str, str]]) -> list[Distance]:
    out: list[Distance] = []
    for a, b in pairs:
        if a == b:
            continue
        r = visgraph.plan(cm, points[a], points[b])
        if isinstance(r, Route):
            out.append(Distance(a=a, b=b, m=r.length_m))
    return out


def region_costs(
    fmap: FarmMap, profile: DroneProfile, cm: CollisionModel, regions: Sequence[str] | None = None
) -> list[RegionCost]:
    """Tour lengths of the default patterns of `regions` (None: every region), through the same
    cache as the goals' own patterns (patterns.build): a goal at the profile's defaults costs one
    pattern build, not two."""
    out: list[RegionCost] = []
    for name in fmap.regions if regions is None else [r for r in fmap.regions if r in regions]:
        s = patterns.build(fmap, profile, cm, PatternSpec(region=name, task="survey"))
        p = patterns.build(fmap, profile, cm, PatternSpec(region=name, task="spray"))
        if not isinstance(s, NoRoute) and not isinstance(p, NoRoute):
            out.append(RegionCost(region=name, survey_m=s[2].tour_m, spray_m=p[2].tour_m))
    return out


def distance_table(
    fmap: FarmMap, profile: DroneProfile, margin_m: float = 10.0, regions: Sequence[str] | None = None
) -> tuple[list[Distance], list[RegionCost]]:
    """Route lengths for every ordered pair of bases and regions, and survey/spray lengths of
    `regions` (None: every region; a pattern costs ~50 ms, so a mission asks for its goals')."""
    wanted = None if regions is None else tuple(sorted(set(regions)))
    key = (map_key(fmap), msgspec.json.encode(profile).decode(), float(margin_m), wanted)
    hit = _TABLES.get(key)
    if hit is not None:
        return list(hit[0]), list(hit[1])
    cm = collision_model(fmap, margin_m)
    names = fmap.names()
    points = {n: fmap.location(n) for n in names}
    # Routes are symmetric: plan each unordered pair once and emit both directions.
    half = _lengths(cm, points, [(a, b) for i, a in enumerate(names) for b in names[i + 1 :]])
    dists = [d for x in half for d in (x, Distance(a=x.b, b=x.a, m=x.m))]
    table = (dists, region_costs(fmap, profile, cm, wanted))
    if len(_TABLES) > 16:
        _TABLES.clear()
    _TABLES[key] = table
    return list(table[0]), list(table[1])


def distance_table_with(
    fmap: FarmMap,
    profile: DroneProfile,
    extra: Mapping[str, XY],
    margin_m: float = 10.0,
    regions: Sequence[str] | None = None,
) -> tuple[list[Distance], list[RegionCost]]:
    """The table plus rows and columns for named local points (e.g. "here": the drone's position)."""
    dists, costs = distance_table(fmap, profile, margin_m, regions)
    names = fmap.names()
    for n, p in extra.items():
        if n in names:
            raise InputError(f"extra point {n!r}: the name is already a base or region of the map")
        if len(p) != 2 or not all(math.isfinite(float(v)) for v in p):
            raise InputError(f"extra point {n!r}: must be two finite local coordinates (x, y)")
    cm = collision_model(fmap, margin_m)
    points: dict[str, XY] = {n: fmap.location(n) for n in names}
    points.update({n: (float(p[0]), float(p[1])) for n, p in extra.items()})
    ex = list(extra)
    pairs = [(e, n) for e in ex for n in names] + [(a, b) for i, a in enumerate(ex) for b in ex[i + 1 :]]
    half = _lengths(cm, points, pairs)
    dists.extend(d for x in half for d in (x, Distance(a=x.b, b=x.a, m=x.m)))
    return dists, costs
