"""The mission manager's state, and the helpers every part of its core shares.

`MissionState` is large (one field per question outstanding, counters for the summary) and the
core's handlers update it field by field, so `step` works on `working_copy(s)`, never on the
state it was given: a handler that raises halfway leaves the runner holding the previous state.
"""

from __future__ import annotations

from dataclasses import MISSING, dataclass, field, fields
from typing import Any, Literal

import msgspec
from harpia.schemas.base import GeoPoint
from harpia.schemas.drone import DroneProfile
from harpia.schemas.geo import FarmMap
from harpia.schemas.goals import Goal, GoalAdd, GoalRemove
from harpia.schemas.mission import LogMessage, MissionStatus
from harpia.schemas.mission import MissionState as StatusState
from harpia.schemas.paths import PlannerName
from harpia.schemas.planning import PatternSpec, Plan, PlanningProblem
from harpia.schemas.routing.covered import CoverageMeter
from harpia.schemas.telemetry import Telemetry
from harpia.schemas.topics import LOG, MISSION_STATUS
from harpia.schemas.vehicle import FlyRoute
from harpia.services.mesh.runner import LogLevel

# Re-exported: the mission's modules take the runner's output type from here.
from harpia.services.mesh.runner import Out as Out
from harpia.services.mission.expand import Step

# Where the mission manager is. waiting: for the initial problem; planning: for a plan;
# patterns: for the patterns of goals added in flight (then planning);
# ready: a plan is in, the start ping's answer is not; fault / fault-mid: for fault detection's
# word at an action boundary / between two chunks of a long route; acting: running an action's
# steps; returning: flying to the nearest base; done: the summary is out.
Phase = Literal["waiting", "patterns", "planning", "ready", "fault", "fault-mid", "acting", "returning", "done"]
Outcome = Literal["completed", "partial", "aborted", "infeasible"]

MAX_SAME_PLANS = 2  # a replan that yields the same plan twice ends the mission
DETOUR = 1.25  # straight line to a base -> route length, when no route table row applies
MAX_FAILED_ACTIONS = 3
MAX_RETURNS = 2  # flights home followed by a replan; the next one ends the mission
MAX_PING_REFUSALS = 5  # start pings the vehicle may refuse (e.g. no link yet) before we give up
REPING = -2  # s.ping after a refusal: the next telemetry sends a new ping


@dataclass
class MissionState:
    fmap: FarmMap
    profile: DroneProfile
    path_planner: PlannerName = "auto"  # the planner asked for every route (auto: the KNN selector)
    phase: Phase = "waiting"
    problem: PlanningProblem | None = None
    goals: list[Goal] = field(default_factory=list)
    achieved: list[Goal] = field(default_factory=list)
    events: list[Any] = field(default_factory=list)  # GoalEvent, applied at action boundaries
    updates: list[GoalAdd | GoalRemove] = field(default_factory=list)
    plan: Plan | None = None
    index: int = 0
    here: str = ""
    tel: Telemetry | None = None
    steps: list[Step] = field(default_factory=list)
    step_i: int = 0
    cmds: list[msgspec.Struct] = field(default_factory=list)
    chunks: list[FlyRoute] = field(default_factory=list)  # the rest of a long route, flown piecewise
    chunk_total_m: float = 0.0
    chunk_left_m: float = 0.0
    expect_problem: str = ""
    expect_query: int = -1
    expect_req: int = -1
    expect_cmd: int = -1
    ping: int = -1  # the start ping's cmd_id until its CommandDone is in
    ping_refusals: int = 0  # start pings the vehicle refused; the next telemetry asks again
    counter: int = 0
    replans: int = 0
    same_plans: int = 0
    failures: int = 0
    violations: int = 0
    battery_min: float = 100.0
    plan_times: list[float] = field(default_factory=list)
    planners: dict[str, int] = field(default_factory=dict)  # routes per path planner
    path_time: float = 0.0
    return_base: str = ""
    returns: int = 0  # flights home on fault detection's word, each followed by a replan
    rate_est: float = 0.0  # fault detection's latest discharge estimate (%/s), 0 = none yet
    dropped: list[Goal] = field(default_factory=list)  # goals found beyond the battery in flight
    dropped_why: list[str] = field(default_factory=list)  # the reason of each, same order
    # Coverage across sorties (progress.py): metres of each goal's pattern done, and the
    # coverage running now (its key, where along the pattern its route starts, the route's
    # way in before the pattern, the pattern's length; cov_piece_m: the piece flying now).
    progress: dict[tuple[PatternSpec, str], float] = field(default_factory=dict)
    cov_key: tuple[PatternSpec, str] | None = None
    cov_from_m: float = 0.0
    cov_approach_m: float = 0.0
    cov_pattern_m: float = 0.0
    cov_piece_m: float = 0.0
    sorties: dict[str, int] = field(default_factory=dict)  # coverage flights per goal (covering.goal_key)
    # What the photos and the sprayed swath cover (covering.py); mutable, so not a container
    # field: the working copy shares it (it only ever grows, and only from vehicle reports).
    meter: CoverageMeter | None = None
    pending: PlanningProblem | None = None  # the replan waiting for the patterns of new goals
    end_status: Outcome | Literal[""] = ""
    end_reason: str = ""


# Every field with a default factory is a container the handlers mutate in place.
_CONTAINERS = tuple(f.name for f in fields(MissionState) if f.default_factory is not MISSING)


def working_copy(s: MissionState) -> MissionState:
    """A state to mutate: shallow, with fresh containers. Their elements (goals, plans, steps,
    commands) are frozen, and so are the map, the profile and the last telemetry. Built from the
    instance dict rather than by copy.copy or __init__: it runs once per message."""
    fresh = s.__dict__.copy()
    for name in _CONTAINERS:
        fresh[name] = fresh[name].copy()
    new = object.__new__(MissionState)
    new.__dict__ = fresh
    return new


def next_id(s: MissionState) -> int:
    s.counter += 1
    return s.counter


def log_msg(level: LogLevel, text: str) -> tuple[str, msgspec.Struct]:
    return (LOG, LogMessage(level=level, service="mission", text=text))


def status_msg(s: MissionState, state: StatusState, text: str = "") -> tuple[str, msgspec.Struct]:
    act = ""
    if s.plan is not None and s.index < len(s.plan.actions):
        a = s.plan.actions[s.index]
        act = f"{a.name}({', '.join(a.args)})"
    return (
        MISSION_STATUS,
        MissionStatus(
            state=state,
            plan_id=s.plan.plan_id if s.plan else "",
            action_index=s.index,
            action=act,
            goals_total=len(s.goals),
            goals_achieved=len([g for g in s.achieved if g in s.goals]),
            replans=s.replans,
            battery_pct=s.tel.battery_pct if s.tel else 0.0,
            text=text,
        ),
    )


def goal_name(g: Goal) -> str:
    return f"{g.action} {g.region}" + (f" ({g.agent})" if g.agent else "")


def goal_text(m: GoalAdd | GoalRemove) -> str:
    op = "add" if isinstance(m, GoalAdd) else "remove"
    return f"{op} {m.goal.action} {m.goal.region}" + (f" ({m.goal.agent})" if m.goal.agent else "")


def geo(s: MissionState, name: str) -> GeoPoint:
    """A location's point: a base or region of the map, or a sortie's chunk of the plan (where
    the drone enters it)."""
    if s.plan is not None and name not in s.fmap.bases and name not in s.fmap.regions:
        for c in s.plan.chunks:
            if c.name == name:
                return GeoPoint(lon=c.entry_lon, lat=c.entry_lat)
    lon, lat = s.fmap.to_wgs84(*s.fmap.location(name))
    return GeoPoint(lon=lon, lat=lat)


def here_geo(s: MissionState) -> GeoPoint:
    assert s.tel is not None
    return GeoPoint(lon=s.tel.lon, lat=s.tel.lat)


def _distance(s: MissionState, a: str, b: str) -> float | None:
    assert s.problem is not None
    for d in s.problem.distances:
        if d.a == a and d.b == b:
            return d.m
    return None


def nearest_base(s: MissionState, from_here: bool = False) -> tuple[str, float]:
    """The base cheapest to reach from here, and the battery (%) the flight needs. At a named
    location the route lengths of the problem say; between locations (`from_here`, mid-route)
    the straight line does, lengthened by DETOUR for the way around no-fly zones."""
    assert s.problem is not None
    if s.tel is not None and s.tel.at_base and s.tel.mode == "landed":
        return s.tel.at_base, 0.0
    best, best_m = "", float("inf")
    for b in sorted(s.fmap.bases):
        m = _distance(s, s.here, b) if s.here and not from_here else None
        if m is None and s.tel is not None:
            x, y = s.fmap.to_local(s.tel.lon, s.tel.lat)
            bx, by = s.fmap.bases[b]
            m = DETOUR * ((x - bx) ** 2 + (y - by) ** 2) ** 0.5
        if m is not None and m < best_m:
            best, best_m = b, m
    secs = best_m / s.profile.cruise_speed_mps + s.profile.transit_alt_m / s.profile.climb_speed_mps
    return best, secs * s.problem.discharge_pct_s
