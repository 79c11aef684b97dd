"""The goal manager's core (the paper's Algorithm 1): owns the mission as the operator states it.

On a MissionStart it validates the mission against the map and the drone, asks path planning for
the route-length table once, and publishes the initial planning problem. While the mission
flies it validates goal additions and removals and forwards the accepted ones to the mission
manager, which applies them at the next action boundary (and replans from the current state).

The state is frozen: `step` returns a new one, so a step that raises leaves the runner holding
the state as it was before the message.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import msgspec
from harpia.schemas.drone import DroneProfile
from harpia.schemas.errors import InputError
from harpia.schemas.geo import FarmMap
from harpia.schemas.goals import Goal, GoalAck, GoalAdd, GoalRemove, MissionSpec, MissionStart
from harpia.schemas.mission import LogMessage, MissionSummary
from harpia.schemas.missionfile import check_goal, check_mission
from harpia.schemas.paths import DistanceReply, DistanceRequest
from harpia.schemas.planning import DroneState, PlanningProblem
from harpia.schemas.sensors import mission_patterns
from harpia.schemas.topics import GOALS_ACCEPTED, LOG, PATHS_REQUEST, PLANNING_PROBLEM
from harpia.services.mesh.runner import LogLevel, Out


@dataclass(frozen=True)
class GoalsState:
    fmap: FarmMap
    profile: DroneProfile
    spec: MissionSpec | None = None
    start: MissionStart | None = None
    goals: tuple[Goal, ...] = ()
    expect_req: int = -1
    requests: int = 0
    finished: bool = False


def make_core(fmap: FarmMap, profile: DroneProfile) -> tuple[Any, GoalsState]:
    return step, GoalsState(fmap=fmap, profile=profile)


def _log(level: LogLevel, text: str) -> tuple[str, msgspec.Struct]:
    return (LOG, LogMessage(level=level, service="goals", text=text))


def _ack(ok: bool, reason: str, goals: tuple[Goal, ...]) -> tuple[str, msgspec.Struct]:
    return (GOALS_ACCEPTED, GoalAck(accepted=ok, reason=reason, goals=list(goals)))


def initial_problem(s: GoalsState, start: MissionStart, spec: MissionSpec, reply: DistanceReply) -> PlanningProblem:
    """The first problem: landed at the start base, full battery, empty tank, clean camera."""
    lon, lat = s.fmap.to_wgs84(*s.fmap.bases[spec.start])
    p = s.profile
    return PlanningProblem(
        problem_id=f"{spec.name}.p0",
        map_name=s.fmap.name,
        mission=spec,
        profile=p,
        health=start.assumed_health,
        discharge_pct_s=p.battery.discharge_pct_s / start.assumed_health,
        state=DroneState(at=spec.start, lon=lon, lat=lat, battery_pct=100.0),
        distances=reply.distances,
        coverage=reply.coverage,
        patterns=reply.patterns,
        # Named, not derived from the table: the table's region costs cover the goals' regions only,
        # and a region without one must not pass for a base.
        bases=sorted(s.fmap.bases),
        reason="initial",
        engine=start.engine,
    )


def step(s: GoalsState, topic: str, msg: Any, now: float) -> tuple[GoalsState, Out]:
    out: Out = []
    if isinstance(msg, MissionStart):
        if s.spec is not None:
            out.append(_ack(False, "a mission is already running on this mesh", s.goals))
            return s, out
        try:
            spec = check_mission(msg.mission, s.fmap, s.profile, f"mission {msg.mission.name!r}")
        except InputError as e:
            out.append(_ack(False, str(e), ()))
            return s, out
        n = s.requests + 1
        s = replace(s, spec=spec, start=msg, goals=tuple(spec.goals), requests=n, expect_req=n)
        out.append((PATHS_REQUEST, DistanceRequest(req_id=s.expect_req, patterns=mission_patterns(spec))))
        out.append(_log("info", f"mission {spec.name!r} accepted: {len(spec.goals)} goals; asking for route lengths"))
    elif isinstance(msg, DistanceReply) and msg.req_id == s.expect_req and s.spec and s.start:
        spec, start = s.spec, s.start
        s = replace(s, expect_req=-1)
        if not msg.ok:
            out.append(_ack(False, f"route lengths unavailable: {msg.reason}", s.goals))
            return s, out
        out.append((PLANNING_PROBLEM, initial_problem(s, start, spec, msg)))
        out.append(_ack(True, "mission started", s.goals))
    elif isinstance(msg, GoalAdd | GoalRemove):
        s, changed = _change(s, msg)
        out.extend(changed)
    elif isinstance(msg, MissionSummary) and not s.finished:
        s = replace(s, finished=True)
        out.append(
            _log("info", f"mission outcome: {msg.status}, {msg.goals_achieved}/{msg.goals_total} goals {msg.reason}")
        )
    return s, out


def _change(s: GoalsState, m: GoalAdd | GoalRemove) -> tuple[GoalsState, Out]:
    if s.spec is None or s.finished:
        return s, [_ack(False, "no mission is flying", s.goals)]
    try:
        g = check_goal(m.goal, s.fmap, s.profile, "goal")
    except InputError as e:
        return s, [_ack(False, str(e), s.goals)]
    if isinstance(m, GoalAdd):
        if g in s.goals:
            return s, [_ack(False, f"goal {g.action} {g.region} is already in the mission", s.goals)]
        goals = (*s.goals, g)
        fwd: msgspec.Struct = GoalAdd(goal=g)
    else:
        if g not in s.goals:
            return s, [_ack(False, f"goal {g.action} {g.region} is not in the mission", s.goals)]
        i = s.goals.index(g)  # the first occurrence, as list.remove did
        goals = s.goals[:i] + s.goals[i + 1 :]
        fwd = GoalRemove(goal=g)
    s = replace(s, goals=goals)
    return s, [
        (GOALS_ACCEPTED, fwd),
        _ack(True, f"{'added' if isinstance(m, GoalAdd) else 'removed'} {g.action} {g.region}", s.goals),
    ]
