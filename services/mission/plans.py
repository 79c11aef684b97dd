"""A mission's start and the plans that come in: the initial problem, the start ping that asks
the vehicle for its state, and each Plan or PlanFailure from planning.
"""

from __future__ import annotations

from harpia.schemas.planning import Plan, PlanFailure, PlanningProblem
from harpia.schemas.topics import VEHICLE_COMMAND
from harpia.schemas.vehicle import Hold
from harpia.services.mission.dispatch import next_action
from harpia.services.mission.replan import finish, request_replan, start_return
from harpia.services.mission.state import (
    MAX_PING_REFUSALS,
    MAX_SAME_PLANS,
    REPING,
    MissionState,
    Out,
    goal_name,
    log_msg,
    next_id,
    status_msg,
)


def on_problem(s: MissionState, p: PlanningProblem, out: Out) -> None:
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
    ping(s, out)
    out.append(status_msg(s, "planning", f"mission {p.mission.name!r}: {len(s.goals)} goals"))


def ping(s: MissionState, out: Out) -> None:
    s.ping = next_id(s)
    out.append((VEHICLE_COMMAND, Hold(cmd_id=s.ping, duration_s=0.0)))


def ping_refused(s: MissionState, reason: str, out: Out) -> None:
    """A refused ping has no CommandDone to wait for: without this the mission waited forever.
    Ask again when the vehicle next speaks, a bounded number of times."""
    s.ping_refusals += 1
    out.append(log_msg("warning", f"vehicle refused the start ping ({s.ping_refusals}/{MAX_PING_REFUSALS}): {reason}"))
    if s.ping_refusals >= MAX_PING_REFUSALS:
        s.ping = -1
        finish(s, "aborted", f"vehicle refused the start {s.ping_refusals} times: {reason}", out)
    else:
        s.ping = REPING


def on_plan(s: MissionState, m: Plan | PlanFailure, now: float, out: Out) -> None:
    if s.phase != "planning" or m.problem_id != s.expect_problem:
        return
    s.plan_times.append(m.wall_plan_time_s)
    if isinstance(m, PlanFailure):
        if s.plan is None:
            finish(s, "infeasible", m.reason, out)
            return
        drop = [g for g in m.goals if g in s.goals]
        why = dict(zip(m.goals, m.reasons, strict=False)) if len(m.reasons) == len(m.goals) else {}
        if m.kind == "infeasible" and drop:
            # The battery is weaker than planned at take-off: go on without what it cannot do.
            for g in drop:
                s.goals.remove(g)
                s.dropped.append(g)
                s.dropped_why.append(why.get(g, m.reason))
            out.append(log_msg("warning", f"goals dropped ({m.reason}): {', '.join(goal_name(g) for g in drop)}"))
            request_replan(s, f"goals dropped: {m.reason}", s.rate_est or None, out)
            return
        start_return(s, f"replanning failed: {m.reason}", out)
        return
    if m.same_as_previous:
        s.same_plans += 1
        if s.same_plans >= MAX_SAME_PLANS:
            start_return(s, "replanning yields the same plan again", out)
            return
    s.plan = m
    s.index = 0
    out.append(
        log_msg("info", f"plan {m.plan_id} by {m.planner}: {len(m.actions)} actions, makespan {m.makespan_s:.0f} s")
    )
    next_action(s, now, out)
