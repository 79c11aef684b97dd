"""The mission manager's core (the paper's Algorithms 2–3): dispatch, watch, replan, return.

A pure state machine: `step(state, topic, message, now) -> (state, outputs)`. It has at most one
question outstanding at any time (a plan, a fault decision, a route, a vehicle command), so the
order of what it sees is fixed by causality and the same inputs give the same outputs.

Per action: ask fault detection; on `continue` expand the action into steps (take-off, a route
or coverage pattern from path planning, land, recharge, refill, clean), run them one command at
a time and confirm each from the vehicle's CommandDone; on `replan` send planning a problem from
the current state with fault detection's discharge estimate; on `return` fly to the nearest base.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import msgspec
from harpia.schemas.base import GeoPoint
from harpia.schemas.drone import DroneProfile
from harpia.schemas.fault import FaultDecision, FaultQuery
from harpia.schemas.geo import FarmMap
from harpia.schemas.goals import Goal, GoalAdd, GoalRemove
from harpia.schemas.mission import (
    ActionDispatch,
    ActionFeedback,
    LogMessage,
    MissionStatus,
    MissionSummary,
    PlannerCount,
)
from harpia.schemas.paths import CoverageReply, CoverageRequest, RouteReply, RouteRequest
from harpia.schemas.planning import DroneState, Plan, PlanAction, PlanFailure, PlanningProblem
from harpia.schemas.telemetry import GeofenceViolation, Telemetry, VehicleEvent
from harpia.schemas.vehicle import (
    Arm,
    CleanCamera,
    CommandAck,
    CommandDone,
    FlyRoute,
    Hold,
    Land,
    Recharge,
    RefillTank,
    ReturnToBase,
    Takeoff,
)
from harpia.services.mission.expand import Step, destination, expand
from harpia.services.mission.legs import route_length, split_route

Out = list[tuple[str, msgspec.Struct]]

MAX_SAME_PLANS = 2  # a replan that yields the same plan twice ends the mission
DETOUR = 1.25  # straight line to a base -> route length, when no route table row applies
MAX_FAILED_ACTIONS = 3
MAX_RETURNS = 2  # flights home followed by a replan; the next one ends the mission
MAX_PING_REFUSALS = 5  # start pings the vehicle may refuse (e.g. no link yet) before we give up


@dataclass
class MissionState:
    fmap: FarmMap
    profile: DroneProfile
    path_planner: str = "auto"  # the planner asked for every route (auto: the KNN selector)
    phase: str = "waiting"  # waiting, planning, fault, acting, returning, done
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
    planners: Counter[str] = field(default_factory=Counter)
    path_time: float = 0.0
    return_base: str = ""
    returns: int = 0  # flights home on fault detection's word, each followed by a replan
    rate_est: float = 0.0  # fault detection's latest discharge estimate (%/s), 0 = none yet
    dropped: list[Goal] = field(default_factory=list)  # goals found beyond the battery in flight
    end_status: str = ""
    end_reason: str = ""


def make_core(fmap: FarmMap, profile: DroneProfile, path_planner: str = "auto") -> tuple[Any, MissionState]:
    return step, MissionState(fmap=fmap, profile=profile, path_planner=path_planner)


def _next_id(s: MissionState) -> int:
    s.counter += 1
    return s.counter


def _log(level: str, text: str) -> tuple[str, msgspec.Struct]:
    return ("log", LogMessage(level=level, service="mission", text=text))  # type: ignore[arg-type]


def _status(s: MissionState, state: str, text: str = "") -> tuple[str, msgspec.Struct]:
    act = ""
    if s.plan is not None and s.index < len(s.plan.actions):
        a = s.plan.actions[s.index]
        act = f"{a.name}({', '.join(a.args)})"
    return (
        "mission/status",
        MissionStatus(
            state=state,  # type: ignore[arg-type]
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


def step(s: MissionState, topic: str, msg: Any, now: float) -> tuple[MissionState, Out]:
    out: Out = []
    if isinstance(msg, Telemetry):
        s.tel = msg
        s.battery_min = min(s.battery_min, msg.battery_pct)
    elif isinstance(msg, GeofenceViolation):
        s.violations += 1
        out.append(_log("error", f"geofence violation: {msg.zone} at {msg.lon:.6f},{msg.lat:.6f}"))
    elif isinstance(msg, VehicleEvent):
        out.append(_log("warning" if msg.kind in ("fault", "failsafe", "low_battery") else "info", msg.text))
    if s.phase == "done":
        return s, out
    if isinstance(msg, CommandDone) and msg.cmd_id == s.ping:
        s.ping = -1
        if s.phase == "ready":
            _next_action(s, now, out)
        return s, out
    if isinstance(msg, CommandAck) and msg.cmd_id == s.ping and not msg.accepted:
        _ping_refused(s, msg.reason, out)
        return s, out
    if isinstance(msg, Telemetry) and s.ping == REPING:
        _ping(s, out)  # the vehicle speaks again after refusing the ping: ask once more
    if isinstance(msg, PlanningProblem):
        _on_problem(s, msg, out)
    elif isinstance(msg, Plan | PlanFailure):
        _on_plan(s, msg, now, out)
    elif isinstance(msg, FaultDecision):
        _on_decision(s, msg, now, out)
    elif isinstance(msg, RouteReply | CoverageReply):
        _on_path(s, msg, out)
    elif isinstance(msg, CommandAck | CommandDone):
        _on_vehicle(s, msg, now, out)
    elif isinstance(msg, GoalAdd | GoalRemove):
        s.updates.append(msg)
        out.append(_log("info", f"goal change queued for the next action boundary: {_goal_text(msg)}"))
    return s, out


def _goal_name(g: Goal) -> str:
    return f"{g.action} {g.region}" + (f" ({g.agent})" if g.agent else "")


def _goal_text(m: GoalAdd | GoalRemove) -> str:
    op = "add" if isinstance(m, GoalAdd) else "remove"
    return f"{op} {m.goal.action} {m.goal.region}" + (f" ({m.goal.agent})" if m.goal.agent else "")


# -- planning -------------------------------------------------------------------------------


def _on_problem(s: MissionState, p: PlanningProblem, out: Out) -> None:
    if s.phase != "waiting" or p.reason != "initial":
        return  # our own replans echo back on this topic, and a second mission start is ignored
    s.problem = p
    s.goals = list(p.mission.goals)
    s.achieved = list(p.achieved)
    s.events = list(p.mission.events)
    s.here = p.state.at
    s.phase = "planning"
    s.expect_problem = p.problem_id
    # Ask the vehicle for its state: every command is answered with a telemetry sample first.
    # The first action waits for the ping's CommandDone (and the telemetry before it), whether the
    # plan or the ping's answer comes first: both orders give the same outputs.
    _ping(s, out)
    out.append(_status(s, "planning", f"mission {p.mission.name!r}: {len(s.goals)} goals"))


REPING = -2  # s.ping after a refusal: the next telemetry sends a new ping


def _ping(s: MissionState, out: Out) -> None:
    s.ping = _next_id(s)
    out.append(("vehicle/command", Hold(cmd_id=s.ping, duration_s=0.0)))


def _ping_refused(s: MissionState, reason: str, out: Out) -> None:
    """A refused ping has no CommandDone to wait for: without this the mission waited forever.
    Ask again when the vehicle next speaks, a bounded number of times."""
    s.ping_refusals += 1
    out.append(_log("warning", f"vehicle refused the start ping ({s.ping_refusals}/{MAX_PING_REFUSALS}): {reason}"))
    if s.ping_refusals >= MAX_PING_REFUSALS:
        s.ping = -1
        _finish(s, "aborted", f"vehicle refused the start {s.ping_refusals} times: {reason}", out)
    else:
        s.ping = REPING


def _on_plan(s: MissionState, m: Plan | PlanFailure, now: float, out: Out) -> None:
    if s.phase != "planning" or m.problem_id != s.expect_problem:
        return
    s.plan_times.append(m.wall_plan_time_s)
    if isinstance(m, PlanFailure):
        if s.plan is None:
            _finish(s, "infeasible", m.reason, out)
            return
        drop = [g for g in m.goals if g in s.goals]
        if m.kind == "infeasible" and drop:
            # The battery is weaker than planned at take-off: go on without what it cannot do.
            for g in drop:
                s.goals.remove(g)
                s.dropped.append(g)
            out.append(_log("warning", f"goals dropped ({m.reason}): {', '.join(_goal_name(g) for g in drop)}"))
            _request_replan(s, f"goals dropped: {m.reason}", s.rate_est or None, out)
            return
        _start_return(s, f"replanning failed: {m.reason}", out)
        return
    if m.same_as_previous:
        s.same_plans += 1
        if s.same_plans >= MAX_SAME_PLANS:
            _start_return(s, "replanning yields the same plan again", out)
            return
    s.plan = m
    s.index = 0
    out.append(
        _log("info", f"plan {m.plan_id} by {m.planner}: {len(m.actions)} actions, makespan {m.makespan_s:.0f} s")
    )
    _next_action(s, now, out)


def _request_replan(s: MissionState, reason: str, discharge: float | None, out: Out) -> None:
    assert s.problem is not None
    if s.tel is None:
        _start_return(s, "no telemetry to replan from", out)
        return
    s.replans += 1
    pid = f"{s.problem.problem_id.split('.')[0]}.r{s.replans}"
    t = s.tel
    if t.mode == "landed" and t.at_base:
        s.here = t.at_base  # e.g. the vehicle's own failsafe took it home while the link was down
    state = DroneState(
        at=s.here,
        lon=t.lon,
        lat=t.lat,
        battery_pct=t.battery_pct,
        airborne=t.mode != "landed",
        tank_agent=t.tank_agent,
        tank_loads=t.tank_loads,
        camera_clean=t.camera_clean,
    )
    mission = msgspec.structs.replace(
        s.problem.mission, goals=list(s.goals) or list(s.achieved) or s.problem.mission.goals
    )
    prob = msgspec.structs.replace(
        s.problem,
        problem_id=pid,
        mission=mission,
        state=state,
        achieved=[g for g in s.achieved if g in s.goals],
        discharge_pct_s=discharge if discharge else s.problem.discharge_pct_s,
        reason=reason,
        previous_plan_id=s.plan.plan_id if s.plan else "",
        t=0.0,
        seq=0,
    )
    s.problem = prob
    s.expect_problem = pid
    s.phase = "planning"
    out.append(("planning/problem", prob))
    out.append(_status(s, "replanning", reason))


# -- action boundaries ----------------------------------------------------------------------


def _apply_goal_changes(s: MissionState, now: float) -> list[str]:
    changes: list[str] = []
    while s.events and s.events[0].at_s <= now:
        ev = s.events.pop(0)
        changes.append(_apply(s, ev.op, ev.goal))
    while s.updates:
        u = s.updates.pop(0)
        changes.append(_apply(s, "add" if isinstance(u, GoalAdd) else "remove", u.goal))
    return [c for c in changes if c]


def _apply(s: MissionState, op: str, goal: Goal) -> str:
    if op == "add" and goal not in s.goals:
        s.goals.append(goal)
        return f"added {goal.action} {goal.region}"
    if op == "remove" and goal in s.goals:
        s.goals.remove(goal)
        return f"removed {goal.action} {goal.region}"
    return ""


def _next_action(s: MissionState, now: float, out: Out) -> None:
    assert s.plan is not None and s.problem is not None
    changes = _apply_goal_changes(s, now)
    if changes:
        _request_replan(s, "goals changed: " + "; ".join(changes), None, out)
        return
    if s.index >= len(s.plan.actions):
        t = s.tel
        end = s.problem.mission.end
        if t is not None and t.mode == "landed" and t.at_base == end and s.dropped:
            names = ", ".join(_goal_name(g) for g in s.dropped)
            _finish(s, "aborted", f"landed at {end} without {len(s.dropped)} goals beyond the battery: {names}", out)
        elif t is not None and t.mode == "landed" and t.at_base == end:
            _finish(s, "completed", "", out)
        else:
            _finish(s, "aborted", f"plan ended away from the end base {end!r}", out)
        return
    if s.ping != -1 or s.tel is None:  # pending, or refused and to be asked again
        s.phase = "ready"  # the ping's answer is not in yet: its arrival resumes us
        return
    _ask_fault(s, list(s.plan.actions[s.index :]), "fault", out)


def _ask_fault(s: MissionState, remaining: list[PlanAction], phase: str, out: Out) -> None:
    """Ask fault detection about `remaining` from the battery observed now. Mid-route (phase
    "fault-mid") the nearest base is measured from the drone's position, not the leg's origin."""
    assert s.plan is not None and s.problem is not None and s.tel is not None
    qid = _next_id(s)
    s.expect_query = qid
    s.phase = phase
    out.append(
        (
            "fault/query",
            FaultQuery(
                query_id=qid,
                plan_id=s.plan.plan_id,
                next_index=s.index,
                remaining=remaining,
                battery_pct=s.tel.battery_pct,
                telemetry_seq=s.tel.seq,
                planned_discharge_pct_s=s.problem.discharge_pct_s,
                reserve_pct=s.profile.reserve_pct,
                abort_pct=s.profile.abort_pct,
                base_margin_pct=s.profile.base_margin_pct,
                nearest_base_battery_pct=_nearest_base(s, from_here=phase == "fault-mid")[1],
            ),
        )
    )


def _distance(s: MissionState, a: str, b: str) -> float | None:
    assert s.problem is not None
    for d in s.problem.distances:
        if d.a == a and d.b == b:
            return d.m
    return None


def _nearest_base(s: MissionState, from_here: bool = False) -> tuple[str, float]:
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


def _mid_leg_query(s: MissionState, out: Out) -> None:
    """Between two chunks of a long route: the rest of this action, scaled to what is left of
    its route, and the remaining plan."""
    assert s.plan is not None and s.problem is not None and s.tel is not None
    a = s.plan.actions[s.index]
    left = s.chunk_left_m / s.chunk_total_m if s.chunk_total_m > 0 else 0.0
    used = a.battery_before_pct - a.battery_after_pct
    rest = msgspec.structs.replace(
        a, duration_s=a.duration_s * left, battery_before_pct=a.battery_after_pct + used * left
    )
    _ask_fault(s, [rest, *s.plan.actions[s.index + 1 :]], "fault-mid", out)


def _on_mid_decision(s: MissionState, d: FaultDecision, out: Out) -> None:
    # Replanning needs the drone at a named location, so mid-route a `replan` finishes the route
    # when its end is still safe to reach (the boundary's question replans), else returns now.
    if d.decision == "return" or (d.decision == "replan" and d.p_next < 0.5):
        s.chunks = []
        _start_return(s, f"fault detection (mid-route): {d.reason}", out, from_here=True)
        return
    s.phase = "acting"
    s.cmds = [s.chunks.pop(0)]
    s.chunk_left_m -= route_length(s.fmap, s.cmds[0].waypoints)  # type: ignore[attr-defined]
    _send(s, out)


def _on_decision(s: MissionState, d: FaultDecision, now: float, out: Out) -> None:
    if d.query_id == s.expect_query and d.discharge_pct_s_est > 0.0:
        s.rate_est = d.discharge_pct_s_est
    if s.phase == "fault-mid" and d.query_id == s.expect_query:
        _on_mid_decision(s, d, out)
        return
    if s.phase != "fault" or d.query_id != s.expect_query:
        return
    if d.decision == "replan":
        out.append(_log("warning", f"fault detection: replan ({d.reason})"))
        _request_replan(s, f"fault: {d.reason}", d.discharge_pct_s_est or None, out)
        return
    if d.decision == "return":
        _start_return(s, f"fault detection: {d.reason}", out)
        return
    assert s.plan is not None and s.tel is not None
    action = s.plan.actions[s.index]
    out.append(("mission/dispatch", ActionDispatch(plan_id=s.plan.plan_id, index=s.index, action=action)))
    out.append(_status(s, "flying"))
    s.steps = expand(action, airborne=s.tel.mode != "landed")
    s.step_i = 0
    s.phase = "acting"
    _run_step(s, now, out)


# -- running an action's steps --------------------------------------------------------------


def _geo(s: MissionState, name: str) -> GeoPoint:
    lon, lat = s.fmap.to_wgs84(*s.fmap.location(name))
    return GeoPoint(lon=lon, lat=lat)


def _here_geo(s: MissionState) -> GeoPoint:
    assert s.tel is not None
    return GeoPoint(lon=s.tel.lon, lat=s.tel.lat)


def _send(s: MissionState, out: Out) -> None:
    cmd = s.cmds.pop(0)
    s.expect_cmd = cmd.cmd_id  # type: ignore[attr-defined]
    out.append(("vehicle/command", cmd))


def _run_step(s: MissionState, now: float, out: Out) -> None:
    if s.step_i >= len(s.steps):
        _action_done(s, now, out)
        return
    st = s.steps[s.step_i]
    p = s.profile
    if st.kind == "takeoff":
        s.cmds = [Arm(cmd_id=_next_id(s)), Takeoff(cmd_id=_next_id(s), alt_m=p.transit_alt_m)]
    elif st.kind == "route":
        rid = _next_id(s)
        s.expect_req = rid
        battery = s.tel.battery_pct if s.tel else 100.0
        out.append(
            (
                "paths/request",
                RouteRequest(
                    planner=s.path_planner,  # type: ignore[arg-type]
                    req_id=rid,
                    origin=_here_geo(s),
                    dest=_geo(s, st.target),
                    battery_pct=battery,
                    seed=rid,
                ),
            )
        )
        return
    elif st.kind == "coverage":
        rid = _next_id(s)
        s.expect_req = rid
        out.append(("paths/request", CoverageRequest(req_id=rid, region=st.target, task=st.task)))  # type: ignore[arg-type]
        return
    elif st.kind == "land":
        s.cmds = [Land(cmd_id=_next_id(s))]
    elif st.kind == "recharge":
        s.cmds = [Recharge(cmd_id=_next_id(s), target_pct=100.0)]
    elif st.kind == "refill":
        s.cmds = [RefillTank(cmd_id=_next_id(s), agent=st.target)]
    elif st.kind == "clean":
        s.cmds = [CleanCamera(cmd_id=_next_id(s))]
    _send(s, out)


def _on_path(s: MissionState, r: RouteReply | CoverageReply, out: Out) -> None:
    if r.req_id != s.expect_req:
        return
    s.expect_req = -1
    if isinstance(r, RouteReply):
        s.planners[r.planner] += 1
        s.path_time += r.wall_time_s
    if not r.ok:
        if s.phase == "returning":
            _finish(s, "aborted", f"no route to base {s.return_base!r}: {r.reason}", out)
        else:
            _action_failed(s, f"no route: {r.reason}", out)
        return
    p = s.profile
    if s.phase == "returning":
        s.cmds = [
            ReturnToBase(cmd_id=_next_id(s), base=s.return_base, waypoints=r.waypoints, speed_mps=p.cruise_speed_mps)
        ]
        if s.tel is not None and s.tel.mode == "landed":
            s.cmds = [Arm(cmd_id=_next_id(s)), Takeoff(cmd_id=_next_id(s), alt_m=p.transit_alt_m), *s.cmds]
        _send(s, out)
        return
    st = s.steps[s.step_i]
    alt = p.transit_alt_m
    if st.task == "survey":
        alt = p.camera.survey_alt_m
    elif st.task == "spray":
        alt = p.tank.spray_alt_m
    # Transit and survey routes fly chunk by chunk with a fault check in between (legs.py); a
    # spray is one FlyRoute because the vehicle spends one tank load per spraying route.
    pieces = [r.waypoints] if st.task == "spray" else split_route(s.fmap, r.waypoints)
    s.chunks = [
        FlyRoute(cmd_id=_next_id(s), waypoints=w, speed_mps=p.cruise_speed_mps, alt_m=alt, task=st.task) for w in pieces
    ]
    s.chunk_total_m = route_length(s.fmap, r.waypoints)
    s.chunk_left_m = s.chunk_total_m
    s.cmds = [s.chunks.pop(0)]
    s.chunk_left_m -= route_length(s.fmap, s.cmds[0].waypoints)  # type: ignore[attr-defined]
    _send(s, out)


def _on_vehicle(s: MissionState, m: CommandAck | CommandDone, now: float, out: Out) -> None:
    if m.cmd_id != s.expect_cmd:
        return  # e.g. the start ping's answers: the telemetry it brought is all we wanted
    if isinstance(m, CommandAck):
        if not m.accepted:
            s.expect_cmd = -1
            if s.phase == "returning":
                _finish(s, "aborted", f"vehicle refused the return: {m.reason}", out)
            else:
                _action_failed(s, f"vehicle rejected command: {m.reason}", out)
        return
    s.expect_cmd = -1
    if not m.ok:
        if s.phase == "returning":
            _finish(s, "aborted", f"return to base failed: {m.reason}", out)
        else:
            _action_failed(s, f"vehicle: {m.reason}", out)
        return
    if s.cmds:
        _send(s, out)
        return
    if s.chunks and s.phase == "acting":
        _mid_leg_query(s, out)
        return
    if s.phase == "returning":
        _after_return(s, out)
        return
    s.step_i += 1
    _run_step(s, now, out)


def _action_done(s: MissionState, now: float, out: Out) -> None:
    assert s.plan is not None
    a = s.plan.actions[s.index]
    battery = s.tel.battery_pct if s.tel else 0.0
    out.append(
        (
            "mission/dispatch",
            ActionFeedback(plan_id=s.plan.plan_id, index=s.index, status="succeeded", battery_pct=battery),
        )
    )
    if a.name == "take_image":
        _achieve(s, Goal(action="take_image", region=a.args[0]))
    elif a.name == "pulverize_region":
        _achieve(s, Goal(action="pulverize", region=a.args[0], agent=a.args[1]))
    s.here = destination(a, s.here)
    s.index += 1
    _next_action(s, now, out)


def _achieve(s: MissionState, g: Goal) -> None:
    if g not in s.achieved:
        s.achieved.append(g)


def _action_failed(s: MissionState, reason: str, out: Out) -> None:
    assert s.plan is not None
    s.failures += 1
    s.chunks = []
    battery = s.tel.battery_pct if s.tel else 0.0
    out.append(
        (
            "mission/dispatch",
            ActionFeedback(plan_id=s.plan.plan_id, index=s.index, status="failed", reason=reason, battery_pct=battery),
        )
    )
    out.append(_log("warning", f"action {s.index} failed: {reason}"))
    if s.failures >= MAX_FAILED_ACTIONS:
        _start_return(s, f"{s.failures} actions failed (last: {reason})", out)
        return
    _request_replan(s, f"action failed: {reason}", None, out)


# -- the end --------------------------------------------------------------------------------


def _after_return(s: MissionState, out: Out) -> None:
    """Landed at a base on fault detection's word: plan the rest from here with the battery's
    real rate (it may recharge and go on), a bounded number of times."""
    t = s.tel
    s.returns += 1
    if t is None or not t.at_base or s.returns > MAX_RETURNS:
        _finish(s, "aborted", s.end_reason, out)
        return
    s.here = t.at_base
    _request_replan(s, f"after returning to {t.at_base}: {s.end_reason}", s.rate_est or None, out)


def _start_return(s: MissionState, reason: str, out: Out, from_here: bool = False) -> None:
    s.end_reason = reason
    s.chunks = []
    base, _ = _nearest_base(s, from_here)
    t = s.tel
    if t is not None and t.mode == "landed" and t.at_base:
        if reason.startswith(("replanning failed", "replanning yields")) or s.returns >= MAX_RETURNS:
            _finish(s, "aborted", reason, out)
        else:
            _after_return(s, out)
        return
    s.phase = "returning"
    s.return_base = base
    rid = _next_id(s)
    s.expect_req = rid
    out.append(_status(s, "returning", f"{reason}: returning to {base}"))
    battery = t.battery_pct if t else 0.0
    origin = _here_geo(s) if t else _geo(s, s.here or base)
    out.append(
        (
            "paths/request",
            RouteRequest(
                planner=s.path_planner,  # type: ignore[arg-type]
                req_id=rid,
                origin=origin,
                dest=_geo(s, base),
                battery_pct=battery,
                seed=rid,
            ),
        )
    )


def _finish(s: MissionState, status: str, reason: str, out: Out) -> None:
    s.phase = "done"
    s.end_status = status
    t = s.tel
    times = s.plan_times or [0.0]
    summary = MissionSummary(
        status=status,  # type: ignore[arg-type]
        reason=reason,
        goals_total=len(s.goals) + len(s.dropped),
        goals_achieved=len([g for g in s.achieved if g in s.goals]),
        replans=s.replans,
        wall_plan_time_mean_s=sum(times) / len(times),
        wall_plan_time_max_s=max(times),
        wall_path_time_s=s.path_time,
        path_planners=[PlannerCount(planner=k, count=v) for k, v in sorted(s.planners.items())],
        battery_min_pct=s.battery_min if t else 0.0,
        battery_final_pct=t.battery_pct if t else 0.0,
        landed_at=t.at_base if t and t.mode == "landed" else "",
        nfz_violations=s.violations,
        distance_m=t.distance_m if t else 0.0,
        mission_time_s=t.t if t else 0.0,
    )
    out.append(_status(s, status, reason))
    out.append(("mission/status", summary))
