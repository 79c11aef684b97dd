"""The vehicle's own link-loss failsafe: where to go when the mesh has been silent too long.

The route to the nearest base comes from the path-planning library in-process (exact shortest
paths on the visibility graph), because the paths service is on the other side of the dead link.
"Nearest" is by route length, not straight-line distance. Every candidate is checked once more
against the vehicle's own geofence (no margin) before it is flown.
"""

from __future__ import annotations

from dataclasses import dataclass

from harpia.schemas.geo import FarmMap
from harpia.services.vehicle.geofence import Geofence

DEFAULT_LINK_TIMEOUT_S = 10.0
# Planning margins tried in order: the paths service's default first; with no route at that
# margin (the vehicle or a base close to a zone), the zones' edges themselves.
MARGINS_M = (10.0, 0.0)


@dataclass(frozen=True)
class BaseRoute:
    base: str
    points: list[tuple[float, float]]  # from the vehicle's position to the base, local ENU metres
    length_m: float


def nearest_base_route(fmap: FarmMap, fence: Geofence, xy: tuple[float, float]) -> BaseRoute | str:
    """The shortest collision-free route to any base, or why there is none."""
    from harpia.schemas.routing.collision import collision_model
    from harpia.schemas.routing.route import Route
    from harpia.schemas.routing.visgraph import plan

    why = "no base in the map"
    for margin in MARGINS_M:
        cmodel = collision_model(fmap, margin)
        best: BaseRoute | None = None
        for name, bxy in fmap.bases.items():  # map order: ties go to the first base listed
            r = plan(cmodel, xy, bxy)
            if not isinstance(r, Route):
                why = r.reason
                continue
            pts = [xy, *r.points[1:]]
            problem = fence.route_problem(pts)
            if problem:
                why = f"route to {name} rejected by the geofence: {problem}"
                continue
            if best is None or r.length_m < best.length_m:
                best = BaseRoute(name, pts, r.length_m)
        if best is not None:
            return best
    return why
