"""Running the plan: action boundaries (goal changes, fault detection's question), an action's
steps one vehicle command at a time, the routes they fly, and the vehicle's answers.

Per action: ask fault detection; on `continue` expand the action into steps (expand.py), ask
path planning for each route or coverage pattern, fly long routes chunk by chunk (legs.py) with
a question between chunks, and confirm each command from the vehicle's CommandDone.
"""

from __future__ import annotations

import msgspec
from harpia.schemas.fault import FaultDecision, FaultQuery
from harpia.schemas.goals import Goal, GoalAdd
from harpia.schemas.mission import ActionDispatch, ActionFeedback
from harpia.schemas.paths import CoverageReply, CoverageRequest, RouteReply, RouteRequest
from harpia.schemas.planning import PlanAction
from harpia.schemas.sensors import spray_geometry
from harpia.schemas.topics import FAULT_QUERY, MISSION_DISPATCH, PATHS_REQUEST, VEHICLE_COMMAND
from harpia.schemas.vehicle import (
    Arm,
    CleanCamera,
    CommandAck,
    CommandDone,
    FlyRoute,
    Land,
    Recharge,
    RefillTank,
    ReturnToBase,
    Takeoff,
)
from harpia.services.mission import covering, progress
from harpia.services.mission.expand import destination, expand
from harpia.services.mission.legs import route_length, split_flagged, split_route
from harpia.services.mission.replan import after_return, finish, request_replan, start_return
from harpia.services.mission.state import (
    MAX_FAILED_ACTIONS,
    MissionState,
    Out,
    Phase,
    geo,
    goal_name,
    here_geo,
    log_msg,
    nearest_base,
    next_id,
    status_msg,
)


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


def next_action(s: MissionState, now: float, out: Out) -> None:
    assert s.plan is not None and s.problem is not None
    changes = _apply_goal_changes(s, now)
    if changes:
        request_replan(s, "goals changed: " + "; ".join(changes), None, out)
        return
    if s.index >= len(s.plan.actions):
        t = s.tel
        end = s.problem.mission.end
        if t is not None and t.mode == "landed" and t.at_base == end and s.dropped:
            names = ", ".join(goal_name(g) for g in s.dropped)
            finish(s, "partial", f"landed at {end} without {len(s.dropped)} goals ({names}): see dropped_goals", out)
        elif t is not None and t.mode == "landed" and t.at_base == end:
            finish(s, "completed", "", out)
        else:
            finish(s, "aborted", f"plan ended away from the end base {end!r}", out)
        return
    if s.ping != -1 or s.tel is None:  # pending, or refused and to be asked again
        s.phase = "ready"  # the ping's answer is not in yet: its arrival resumes us
        return
    _ask_fault(s, list(s.plan.actions[s.index :]), "fault", out)


def _ask_fault(s: MissionState, remaining: list[PlanAction], phase: Phase, out: Out) -> None:
    """Ask fault detection about `remaining` from the battery observed now. Mid-route (phase
    "fault-mid") the nearest base is measured from the drone's position, not the leg's origin."""
    assert s.plan is not None and s.problem is not None and s.tel is not None
    qid = next_id(s)
    s.expect_query = qid
    s.phase = phase
    out.append(
        (
            FAULT_QUERY,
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
                nearest_base_battery_pct=nearest_base(s, from_here=phase == "fault-mid")[1],
            ),
        )
    )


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
        progress.interrupted(s, s.chunk_total_m - s.chunk_left_m)
        start_return(s, f"fault detection (mid-route): {d.reason}", out, from_here=True)
        return
    s.phase = "acting"
    _send_piece(s, out)


def on_decision(s: MissionState, d: FaultDecision, now: float, out: Out) -> None:
    if d.query_id == s.expect_query and d.discharge_pct_s_est > 0.0:
        s.rate_est = d.discharge_pct_s_est
    if s.phase == "fault-mid" and d.query_id == s.expect_query:
        _on_mid_decision(s, d, out)
        return
    if s.phase != "fault" or d.query_id != s.expect_query:
        return
    if d.decision == "replan":
        out.append(log_msg("warning", f"fault detection: replan ({d.reason})"))
        request_replan(s, f"fault: {d.reason}", d.discharge_pct_s_est or None, out)
        return
    if d.decision == "return":
        start_return(s, f"fault detection: {d.reason}", out)
        return
    assert s.plan is not None and s.tel is not None
    action = s.plan.actions[s.index]
    out.append((MISSION_DISPATCH, ActionDispatch(plan_id=s.plan.plan_id, index=s.index, action=action)))
    out.append(status_msg(s, "flying"))
    s.steps = expand(action, airborne=s.tel.mode != "landed")
    s.step_i = 0
    s.phase = "acting"
    _run_step(s, now, out)


def _send(s: MissionState, out: Out) -> None:
    cmd = s.cmds.pop(0)
    s.expect_cmd = cmd.cmd_id  # type: ignore[attr-defined]
    out.append((VEHICLE_COMMAND, cmd))


def _run_step(s: MissionState, now: float, out: Out) -> None:
    if s.step_i >= len(s.steps):
        _action_done(s, now, out)
        return
    st = s.steps[s.step_i]
    p = s.profile
    if st.kind == "takeoff":
        s.cmds = [Arm(cmd_id=next_id(s)), Takeoff(cmd_id=next_id(s), alt_m=p.transit_alt_m)]
    elif st.kind == "route":
        rid = next_id(s)
        s.expect_req = rid
        battery = s.tel.battery_pct if s.tel else 100.0
        out.append(
            (
                PATHS_REQUEST,
                RouteRequest(
                    planner=s.path_planner,
                    req_id=rid,
                    origin=here_geo(s),
                    dest=geo(s, st.target),
                    battery_pct=battery,
                    seed=rid,
                ),
            )
        )
        return
    elif st.kind == "coverage":
        assert s.plan is not None
        rid = next_id(s)
        s.expect_req = rid
        _, key, ch = progress.action_goal(s, s.plan.actions[s.index])
        progress.begin(s, key, ch.from_m if ch is not None else 0.0)
        req = CoverageRequest.of(rid, key[0], ch.from_m if ch is not None else 0.0, ch.to_m if ch is not None else 0.0)
        out.append((PATHS_REQUEST, req))
        return
    elif st.kind == "land":
        s.cmds = [Land(cmd_id=next_id(s))]
    elif st.kind == "recharge":
        s.cmds = [Recharge(cmd_id=next_id(s), target_pct=100.0)]
    elif st.kind == "refill":
        s.cmds = [RefillTank(cmd_id=next_id(s), agent=st.target)]
    elif st.kind == "clean":
        s.cmds = [CleanCamera(cmd_id=next_id(s))]
    _send(s, out)


def on_path(s: MissionState, r: RouteReply | CoverageReply, out: Out) -> None:
    if r.req_id != s.expect_req:
        return
    s.expect_req = -1
    if isinstance(r, RouteReply):
        s.planners[r.planner] = s.planners.get(r.planner, 0) + 1
        s.path_time += r.wall_time_s
    if not r.ok:
        if s.phase == "returning":
            finish(s, "aborted", f"no route to base {s.return_base!r}: {r.reason}", out)
        else:
            _action_failed(s, f"no route: {r.reason}", out)
        return
    p = s.profile
    if s.phase == "returning":
        s.cmds = [
            ReturnToBase(cmd_id=next_id(s), base=s.return_base, waypoints=r.waypoints, speed_mps=p.cruise_speed_mps)
        ]
        if s.tel is not None and s.tel.mode == "landed":
            s.cmds = [Arm(cmd_id=next_id(s)), Takeoff(cmd_id=next_id(s), alt_m=p.transit_alt_m), *s.cmds]
        _send(s, out)
        return
    st = s.steps[s.step_i]
    # Every route flies piece by piece with a fault check in between (legs.py); a coverage
    # pattern's pieces keep its payload flags, speed and altitude.
    if isinstance(r, CoverageReply):
        s.cov_approach_m, s.cov_pattern_m = r.approach_m, r.pattern_m
        per_m = 0.0
        if st.task == "spray" and s.plan is not None:
            per_m = spray_geometry(p, progress.action_goal(s, s.plan.actions[s.index])[0]).litres_per_m
        s.chunks = [
            FlyRoute(
                cmd_id=next_id(s),
                waypoints=w,
                speed_mps=r.speed_mps or p.cruise_speed_mps,
                alt_m=r.alt_m or p.transit_alt_m,
                task=st.task,
                trigger_m=r.trigger_m,
                spray_l_per_m=per_m,
                working=f,
            )
            for w, f in split_flagged(s.fmap, r.waypoints, r.working)
        ]
    else:
        s.chunks = [
            FlyRoute(
                cmd_id=next_id(s), waypoints=w, speed_mps=p.cruise_speed_mps, alt_m=p.transit_alt_m, task="transit"
            )
            for w in split_route(s.fmap, r.waypoints)
        ]
    s.chunk_total_m = route_length(s.fmap, r.waypoints)
    s.chunk_left_m = s.chunk_total_m
    _send_piece(s, out)


def _send_piece(s: MissionState, out: Out) -> None:
    s.cmds = [s.chunks.pop(0)]
    s.cov_piece_m = route_length(s.fmap, s.cmds[0].waypoints)  # type: ignore[attr-defined]
    s.chunk_left_m -= s.cov_piece_m
    _send(s, out)


def on_vehicle(s: MissionState, m: CommandAck | CommandDone, now: float, out: Out) -> None:
    if m.cmd_id != s.expect_cmd:
        return  # e.g. the start ping's answers: the telemetry it brought is all we wanted
    if isinstance(m, CommandAck):
        if not m.accepted:
            s.expect_cmd = -1
            if s.phase == "returning":
                finish(s, "aborted", f"vehicle refused the return: {m.reason}", out)
            else:
                _action_failed(s, f"vehicle rejected command: {m.reason}", out)
        return
    s.expect_cmd = -1
    if not m.ok:
        if s.phase == "returning":
            finish(s, "aborted", f"return to base failed: {m.reason}", out)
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
        after_return(s, out)
        return
    s.step_i += 1
    _run_step(s, now, out)


def _action_done(s: MissionState, now: float, out: Out) -> None:
    assert s.plan is not None
    a = s.plan.actions[s.index]
    battery = s.tel.battery_pct if s.tel else 0.0
    out.append(
        (
            MISSION_DISPATCH,
            ActionFeedback(plan_id=s.plan.plan_id, index=s.index, status="succeeded", battery_pct=battery),
        )
    )
    if a.name in ("take_image", "pulverize_region"):
        key = covering.goal_key(progress.action_goal(s, a)[0])
        s.sorties[key] = s.sorties.get(key, 0) + 1
        g = progress.completed(s, a)
        if g is not None:
            _judge(s, g, out)
    s.here = destination(a, s.here)
    s.index += 1
    next_action(s, now, out)


def _judge(s: MissionState, g: Goal, out: Out) -> None:
    """The pattern is flown to its end: achieved if the photos / swath really cover the region,
    else dropped with what was covered (flying the same pattern again would cover no more)."""
    covered = covering.fraction(s, g)
    if covered >= covering.ACHIEVED_FRACTION:
        _achieve(s, g)
        return
    why = f"{goal_name(g)}: covered {100.0 * covered:.1f} % < {100.0 * covering.ACHIEVED_FRACTION:.0f} %"
    out.append(log_msg("warning", why))
    if g in s.goals:
        s.goals.remove(g)
        s.dropped.append(g)
        s.dropped_why.append(why)


def _achieve(s: MissionState, g: Goal) -> None:
    if g not in s.achieved:
        s.achieved.append(g)


def _action_failed(s: MissionState, reason: str, out: Out) -> None:
    assert s.plan is not None
    s.failures += 1
    s.chunks = []
    progress.interrupted(s, s.chunk_total_m - s.chunk_left_m - s.cov_piece_m)
    battery = s.tel.battery_pct if s.tel else 0.0
    out.append(
        (
            MISSION_DISPATCH,
            ActionFeedback(plan_id=s.plan.plan_id, index=s.index, status="failed", reason=reason, battery_pct=battery),
        )
    )
    out.append(log_msg("warning", f"action {s.index} failed: {reason}"))
    if s.failures >= MAX_FAILED_ACTIONS:
        start_return(s, f"{s.failures} actions failed (last: {reason})", out)
        return
    request_replan(s, f"action failed: {reason}", None, out)
