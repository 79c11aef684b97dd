"""Route, coverage and distance-table requests to path planning, and the replies."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec
from harpia.schemas.base import GeoPoint, Message, Name, NonNeg, Pct
from harpia.schemas.planning import Distance, PatternCost, PatternSpec, RegionCost

ReqId = Annotated[int, msgspec.Meta(ge=0)]
PlannerName = Literal["visgraph", "rrt", "hga", "pfp", "auto"]


class RouteRequest(Message, frozen=True, kw_only=True, tag="route_request"):
    req_id: ReqId
    origin: GeoPoint
    dest: GeoPoint
    planner: PlannerName = "auto"
    battery_pct: Pct = 100.0
    seed: Annotated[int, msgspec.Meta(ge=0)] = 0


class CoverageRequest(Message, frozen=True, kw_only=True, tag="coverage_request"):
    """A region's pattern: the closed tour from the region's point (to_m = 0), or the open
    pattern's piece from_m..to_m (a sortie's share, Chunk)."""

    req_id: ReqId
    region: Name
    task: Literal["survey", "spray"]
    # The goal's pattern parameters (PatternSpec's, same sentinels: the profile's when unset).
    gsd_cm: Annotated[float, msgspec.Meta(ge=0.0, le=100.0)] = 0.0
    front_overlap: Annotated[float, msgspec.Meta(ge=-1.0, lt=1.0)] = -1.0
    side_overlap: Annotated[float, msgspec.Meta(ge=-1.0, lt=1.0)] = -1.0
    headland: Annotated[int, msgspec.Meta(ge=0, le=3)] = 0
    rate_l_ha: Annotated[float, msgspec.Meta(ge=0.0, le=1000.0)] = 0.0
    from_m: NonNeg = 0.0
    to_m: NonNeg = 0.0

    def spec(self) -> PatternSpec:
        return PatternSpec(
            region=self.region,
            task=self.task,
            gsd_cm=self.gsd_cm,
            front_overlap=self.front_overlap,
            side_overlap=self.side_overlap,
            headland=self.headland,
            rate_l_ha=self.rate_l_ha,
        )

    @classmethod
    def of(cls, req_id: int, spec: PatternSpec, from_m: float = 0.0, to_m: float = 0.0) -> CoverageRequest:
        return cls(
            req_id=req_id,
            region=spec.region,
            task=spec.task,
            gsd_cm=spec.gsd_cm,
            front_overlap=spec.front_overlap,
            side_overlap=spec.side_overlap,
            headland=spec.headland,
            rate_l_ha=spec.rate_l_ha,
            from_m=from_m,
            to_m=to_m,
        )


class DistanceRequest(Message, frozen=True, kw_only=True, tag="distance_request"):
    """All route lengths between the named locations (empty = every base and region)."""

    req_id: ReqId
    names: list[str] = []
    extra: list[GeoPoint] = []  # points named here_0, here_1, ... in the reply
    patterns: list[PatternSpec] = []  # the goals' patterns, with their stations


PathsRequest = RouteRequest | CoverageRequest | DistanceRequest


class RouteReply(Message, frozen=True, kw_only=True, tag="route_reply"):
    req_id: ReqId
    ok: bool
    planner: str
    waypoints: list[GeoPoint] = []
    length_m: NonNeg = 0.0
    reason: str = ""
    wall_time_s: NonNeg = 0.0


class CoverageReply(Message, frozen=True, kw_only=True, tag="coverage_reply"):
    req_id: ReqId
    ok: bool
    region: Name
    task: Literal["survey", "spray"]
    waypoints: list[GeoPoint] = []
    working: list[bool] = []  # per segment: camera/sprayer working
    length_m: NonNeg = 0.0
    alt_m: NonNeg = 0.0
    speed_mps: NonNeg = 0.0
    trigger_m: NonNeg = 0.0  # survey: metres between photos
    approach_m: NonNeg = 0.0  # metres of the route before the pattern (a tour's way in from the region's point)
    pattern_from_m: NonNeg = 0.0  # where along the open pattern the route's pattern part starts
    pattern_m: NonNeg = 0.0  # the open pattern's whole length
    reason: str = ""


class DistanceReply(Message, frozen=True, kw_only=True, tag="distance_reply"):
    req_id: ReqId
    ok: bool
    distances: list[Distance] = []
    coverage: list[RegionCost] = []
    patterns: list[PatternCost] = []
    reason: str = ""
    wall_time_s: NonNeg = 0.0


PathsReply = RouteReply | CoverageReply | DistanceReply
