"""Route, coverage and distance-table requests to path planning, and the replies."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec
from harpia.schemas.base import GeoPoint, Message, Name, NonNeg, Pct
from harpia.schemas.planning import Distance, RegionCost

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
    req_id: ReqId
    region: Name
    task: Literal["survey", "spray"]


class DistanceRequest(Message, frozen=True, kw_only=True, tag="distance_request"):
    """All route lengths between the named locations (empty = every base and region)."""

    req_id: ReqId
    names: list[str] = []
    extra: list[GeoPoint] = []  # points named here_0, here_1, ... in the reply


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
    length_m: NonNeg = 0.0
    reason: str = ""


class DistanceReply(Message, frozen=True, kw_only=True, tag="distance_reply"):
    req_id: ReqId
    ok: bool
    distances: list[Distance] = []
    coverage: list[RegionCost] = []
    reason: str = ""
    wall_time_s: NonNeg = 0.0


PathsReply = RouteReply | CoverageReply | DistanceReply
