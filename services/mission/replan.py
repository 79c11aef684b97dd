"""Leaving the current plan: a new problem for planning from the drone's state now, a flight to
the nearest base (and a replan from there), or the end of the mission and its summary.

Replanning and returning call each other (a replan without telemetry returns; a return that
lands replans), so they live together.
"""

from __future__ import annotations

import msgspec
from harpia.schemas.mission import DroppedGoal, MissionSummary, PlannerCount
from harpia.schemas.paths import DistanceReply, DistanceRequest, RouteRequest
from harpia.schemas.planning import DroneState, PlanningProblem
from harpia.schemas.sensors import pattern_spec
from harpia.schemas.topics import MISSION_STATUS, PATHS_REQUEST, PLANNING_PROBLEM
from harpia.services.mission import covering, progress
from harpia.services.mission.state import (
    MAX_RETURNS,
    MissionState,
    Out,
    Outcome,
    geo,
    here_geo,
    log_msg,
    nearest_base,
    next_id,
    status_msg,
)


def request_replan(s: MissionState, reason: str, discharge: float | None, out: Out) -> None:
    assert s.problem is not None
    if s.tel is None:
        start_return(s, "no telemetry to replan from", out)
        return
    s.replans += 1
    pid = f"{s.problem.problem_id.split('.')[0]}.r{s.replans}"
    t = s.tel
    if t.mode == "landed" and t.at_base:
        s.here = t.at_base  # e.g. the vehicle's own failsafe took it home while the link was down
    prog, on_pattern = progress.problem_progress(s)
    state = DroneState(
        at="" if on_pattern else s.here,
        lon=t.lon,
        lat=t.lat,
        battery_pct=t.battery_pct,
        airborne=t.mode != "landed",
        tank_agent=t.tank_agent,
        tank_l=t.tank_l,
        camera_clean=t.camera_clean,
    )
    goals, done = list(s.goals), [g for g in s.achieved if g in s.goals]
    if not goals:
        # Nothing left to do (every goal removed or dropped): a mission needs a goal, so give it
        # ones already settled, all marked achieved, and the plan is the way to the end base.
        goals = list(s.achieved) or list(s.dropped) or list(s.problem.mission.goals)
        done = list(goals)
    mission = msgspec.structs.replace(s.problem.mission, goals=goals)
    prob = msgspec.structs.replace(
        s.problem,
        problem_id=pid,
        mission=mission,
        state=state,
        achieved=done,
        discharge_pct_s=discharge if discharge else s.problem.discharge_pct_s,
        progress=prog,
        reason=reason,
        previous_plan_id=s.plan.plan_id if s.plan else "",
        t=0.0,
        seq=0,
    )
    # A problem with patterns (the goal manager's, at the start) gets the patterns of goals added
    # in flight too; one without (hand-made problems) stays as it is.
    known = {pc.spec for pc in prob.patterns}
    missing = list(dict.fromkeys(sp for g in goals if (sp := pattern_spec(g)) not in known)) if known else []
    out.append(status_msg(s, "replanning", reason))
    if missing:
        # Goals added in flight: their patterns (stations for sorties) first, from path planning.
        rid = next_id(s)
        s.expect_req, s.pending, s.phase = rid, prob, "patterns"
        names = sorted({sp.region for sp in missing})
        out.append((PATHS_REQUEST, DistanceRequest(req_id=rid, names=names, patterns=missing)))
        return
    _send_problem(s, prob, out)


def _send_problem(s: MissionState, prob: PlanningProblem, out: Out) -> None:
    s.problem = prob
    s.expect_problem = prob.problem_id
    s.phase = "planning"
    out.append((PLANNING_PROBLEM, prob))


def on_patterns(s: MissionState, r: DistanceReply, out: Out) -> None:
    """The patterns of goals added in flight: the waiting replan goes to planning with them (or
    without, planned as one tour each, when path planning could not give them)."""
    if s.phase != "patterns" or r.req_id != s.expect_req or s.pending is None:
        return
    s.expect_req = -1
    prob, s.pending = s.pending, None
    if r.ok:
        have = {c.region for c in prob.coverage}
        cov = [*prob.coverage, *(c for c in r.coverage if c.region not in have)]
        prob = msgspec.structs.replace(prob, patterns=[*prob.patterns, *r.patterns], coverage=cov)
    else:
        out.append(log_msg("warning", f"patterns of the new goals unavailable ({r.reason}): planned without sorties"))
    _send_problem(s, prob, out)


def after_return(s: MissionState, out: Out) -> None:
    """Landed at a base on fault detection's word: plan the rest from here with the battery's
    real rate (it may recharge and go on), a bounded number of times."""
    t = s.tel
    s.returns += 1
    if t is None or not t.at_base or s.returns > MAX_RETURNS:
        finish(s, "aborted", s.end_reason, out)
        return
    s.here = t.at_base
    request_replan(s, f"after returning to {t.at_base}: {s.end_reason}", s.rate_est or None, out)


def start_return(s: MissionState, reason: str, out: Out, from_here: bool = False) -> None:
    s.end_reason = reason
    s.chunks = []
    base, _ = nearest_base(s, from_here)
    t = s.tel
    if t is not None and t.mode == "landed" and t.at_base:
        if reason.startswith(("replanning failed", "replanning yields")) or s.returns >= MAX_RETURNS:
            finish(s, "aborted", reason, out)
        else:
            after_return(s, out)
        return
    s.phase = "returning"
    s.return_base = base
    rid = next_id(s)
    s.expect_req = rid
    out.append(status_msg(s, "returning", f"{reason}: returning to {base}"))
    battery = t.battery_pct if t else 0.0
    origin = here_geo(s) if t else geo(s, s.here or base)
    out.append(
        (
            PATHS_REQUEST,
            RouteRequest(
                planner=s.path_planner,
                req_id=rid,
                origin=origin,
                dest=geo(s, base),
                battery_pct=battery,
                seed=rid,
            ),
        )
    )


def finish(s: MissionState, status: Outcome, reason: str, out: Out) -> None:
    s.phase = "done"
    s.end_status = status
    t = s.tel
    times = s.plan_times or [0.0]
    summary = MissionSummary(
        status=status,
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
        dropped_goals=[DroppedGoal(goal=g, reason=r) for g, r in zip(s.dropped, s.dropped_why, strict=False)],
        goals=[covering.report(s, g) for g in [*s.goals, *s.dropped]],
    )
    out.append(status_msg(s, status, reason))
    out.append((MISSION_STATUS, summary))
