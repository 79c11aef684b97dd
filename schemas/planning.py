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


class PatternSpec(msgspec.Struct, frozen=True, kw_only=True, omit_defaults=True):
    """Which coverage pattern: a region, a task and the goal's parameters (0 / -1: the profile's,
    as in Goal; overlaps here as fractions)."""

    region: Name
    task: Literal["survey", "spray"]
    gsd_cm: Annotated[float, msgspec.Meta(ge=0.0, le=100.0)] = 0.0
    front_overlap: Annotated[float, msgspec.Meta(ge=-1.0, lt=1.0)] = -1.0
    side_overlap: Annotated[float, msgspec.Meta(ge=-1.0, lt=1.0)] = -1.0
    headland: Annotated[int, msgspec.Meta(ge=0, le=3)] = 0  # perimeter passes before the sweep
    rate_l_ha: Annotated[float, msgspec.Meta(ge=0.0, le=1000.0)] = 0.0  # spray: caps the speed


class StationRoute(msgspec.Struct, frozen=True, kw_only=True):
    to: Name
    m: NonNeg


class Station(msgspec.Struct, frozen=True, kw_only=True):
    """A vertex of a coverage pattern: where a sortie may stop and the next one resume."""

    at_m: NonNeg  # metres along the open pattern (entry = 0)
    working_m: NonNeg  # of which with the camera/sprayer working (sprayed length)
    lon: Lon
    lat: Lat
    routes: list[StationRoute]  # route length to each reachable base, and to the region's point
    turn_s: NonNeg = 0.0  # seconds the pattern's turns cost up to here, beyond length / speed


class PatternCost(msgspec.Struct, frozen=True, kw_only=True):
    """A coverage pattern as the task planner sees it: the closed tour from the region's point
    (one sortie), and the open pattern with its stations (to split into sorties)."""

    spec: PatternSpec
    tour_m: NonNeg
    length_m: NonNeg
    working_m: NonNeg
    alt_m: NonNeg
    speed_mps: Annotated[float, msgspec.Meta(gt=0.0)]
    turn_s: NonNeg = 0.0  # the whole tour's turns, beyond tour_m / speed
    stations: list[Station]


class Progress(msgspec.Struct, frozen=True, kw_only=True):
    """How much of a goal's open pattern is done (metres from its entry)."""

    spec: PatternSpec
    agent: str = ""
    done_m: NonNeg
    # The drone is in the air at the pattern's point done_m (a sortie cut there): the plan
    # starts from it (state.at is then "").
    drone_here: bool = False


class Chunk(msgspec.Struct, frozen=True, kw_only=True):
    """One sortie's share of a coverage goal: the plan's location `name` stands for it (entry
    on arrival, exit after the work)."""

    name: Name
    spec: PatternSpec
    agent: str = ""
    from_m: NonNeg
    to_m: NonNeg
    litres: NonNeg = 0.0
    entry_lon: Lon
    entry_lat: Lat
    exit_lon: Lon
    exit_lat: Lat


class DroneState(msgspec.Struct, frozen=True, kw_only=True):
    at: str  # a base or region name; "" when between locations (then distances hold "here")
    lon: Lon
    lat: Lat
    battery_pct: Pct
    airborne: bool = False
    tank_agent: str = ""
    tank_l: NonNeg = 0.0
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
    patterns: list[PatternCost] = []  # the goals' own patterns (sorties); else coverage
    progress: list[Progress] = []  # coverage goals interrupted part-way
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
    chunks: list[Chunk] = []  # the sortie locations the actions name
    same_as_previous: bool = False
    wall_plan_time_s: NonNeg = 0.0  # wall clock: excluded from replay comparison (wall_* fields)


class PlanFailure(Message, frozen=True, kw_only=True, tag="plan_failure"):
    problem_id: Name
    kind: Literal["infeasible", "no_plan", "timeout", "invalid_input", "error"]
    reason: str
    planner: str = ""
    goals: list[Goal] = []  # kind "infeasible": the goals that cannot be done at all (the rest may)
    reasons: list[str] = []  # the same order: why each of them cannot
    wall_plan_time_s: NonNeg = 0.0


PlanReply = Plan | PlanFailure
