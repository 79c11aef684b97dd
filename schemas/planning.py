"""The planning problem (goals + drone state + route lengths) and the plans that answer it."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec
from harpia.schemas.base import EngineName, Health, Lat, Lon, Message, Name, NonNeg, Pct
from harpia.schemas.drone import DroneProfile
from harpia.schemas.goals import Goal, MissionSpec


class Distance(msgspec.Struct, frozen=True, kw_only=True):
    """Obstacle-aware route length between two named locations ("here" = the drone's position)."""

    a: Name
    b: Name
    m: NonNeg


class RegionCost(msgspec.Struct, frozen=True, kw_only=True):
    """Lengths of the coverage patterns of a region, from the paths service."""

    region: Name
    survey_m: NonNeg
    spray_m: NonNeg


class DroneState(msgspec.Struct, frozen=True, kw_only=True):
    at: str  # a base or region name; "" when between locations (then distances hold "here")
    lon: Lon
    lat: Lat
    battery_pct: Pct
    airborne: bool = False
    tank_agent: str = ""
    tank_loads: Annotated[int, msgspec.Meta(ge=0)] = 0
    camera_clean: bool = True


class PlanningProblem(Message, frozen=True, kw_only=True, tag="problem"):
    problem_id: Name
    map_name: Name
    mission: MissionSpec  # goals still to achieve are mission.goals minus achieved
    profile: DroneProfile
    health: Health = 1.0
    # The discharge rate the planner must assume (%/s at cruise); fault detection's estimate on replans.
    discharge_pct_s: Annotated[float, msgspec.Meta(gt=0.0)] = 0.042
    state: DroneState
    achieved: list[Goal] = []
    distances: list[Distance] = []
    coverage: list[RegionCost] = []
    reason: str = "initial"  # why this problem: initial, fault, goals_changed, ...
    engine: EngineName = "auto"
    previous_plan_id: str = ""
    # The map's bases (recharge/refill/clean); empty = every name in distances that has no
    # RegionCost and is not "here".
    bases: list[str] = []


class PlanAction(msgspec.Struct, frozen=True, kw_only=True):
    name: Literal[
        "go_to",
        "go_to_base",
        "take_image",
        "pulverize_region",
        "recharge_battery",
        "recharge_input",
        "clean_camera",
    ]
    args: list[str]
    start_s: NonNeg
    duration_s: NonNeg
    battery_before_pct: float = 0.0
    battery_after_pct: float = 0.0


class Plan(Message, frozen=True, kw_only=True, tag="plan"):
    plan_id: Name
    problem_id: Name
    actions: list[PlanAction]
    makespan_s: NonNeg
    planner: str
    validated: bool
    same_as_previous: bool = False
    wall_plan_time_s: NonNeg = 0.0  # wall clock: excluded from replay comparison (wall_* fields)


class PlanFailure(Message, frozen=True, kw_only=True, tag="plan_failure"):
    problem_id: Name
    kind: Literal["infeasible", "no_plan", "timeout", "invalid_input", "error"]
    reason: str
    planner: str = ""
    goals: list[Goal] = []  # kind "infeasible": the goals that cannot be done at all (the rest may)
    wall_plan_time_s: NonNeg = 0.0


PlanReply = Plan | PlanFailure
