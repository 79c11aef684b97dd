"""The mission manager's state machine, driven message by message with hand-made answers."""

from __future__ import annotations

import copy
from typing import Any

import msgspec
import pytest
from harpia.schemas.base import GeoPoint
from harpia.schemas.drone import DEFAULT_PROFILE
from harpia.schemas.fault import FaultDecision, FaultQuery
from harpia.schemas.geo import resolve_map
from harpia.schemas.goals import Goal, GoalAdd, GoalEvent, MissionSpec
from harpia.schemas.mission import ActionDispatch, ActionFeedback, LogMessage, MissionSummary
from harpia.schemas.paths import CoverageReply, CoverageRequest, RouteReply, RouteRequest
from harpia.schemas.planning import DroneState, Plan, PlanAction, PlanFailure, PlanningProblem
from harpia.schemas.telemetry import GeofenceViolation, Photo, Telemetry
from harpia.schemas.vehicle import Arm, CommandAck, CommandDone, FlyRoute, Hold, Land, Takeoff
from harpia.services.mesh.capture import CaptureBus
from harpia.services.mesh.runner import Service
from harpia.services.mission import dispatch
from harpia.services.mission.core import MissionState, make_core

FMAP = resolve_map("campus")
GOAL_2 = Goal(action="take_image", region="region_2")


def _tel(t: float, battery: float, mode: str = "landed", at_base: str = "base_1", seq: int = 0) -> Telemetry:
    lon, lat = FMAP.to_wgs84(*FMAP.location(at_base or "region_1"))
    return Telemetry(t=t, seq=seq, lon=lon, lat=lat, alt_m=0.0, battery_pct=battery, mode=mode, at_base=at_base)  # type: ignore[arg-type]


def _problem(goals: list[Goal], events: list[GoalEvent] | None = None) -> PlanningProblem:
    lon, lat = FMAP.to_wgs84(*FMAP.bases["base_1"])
    return PlanningProblem(
        problem_id="m.p0",
        map_name=FMAP.name,
        mission=MissionSpec(name="m", start="base_1", end="base_1", goals=goals, events=events or []),
        profile=DEFAULT_PROFILE,
        state=DroneState(at="base_1", lon=lon, lat=lat, battery_pct=100.0),
    )


def _plan(pid: str, problem_id: str, *actions: tuple[str, list[str]]) -> Plan:
    acts = [PlanAction(name=n, args=a, start_s=10.0 * i, duration_s=10.0) for i, (n, a) in enumerate(actions)]  # type: ignore[arg-type]
    return Plan(
        plan_id=pid, problem_id=problem_id, actions=acts, makespan_s=10.0 * len(acts), planner="fast", validated=True
    )


def _photos_over(region: str, alt: float, step_m: float = 60.0) -> list[Photo]:
    """Photos on a grid over the region's bounds, close enough for their footprints to tile it."""
    x0, y0, x1, y1 = FMAP.regions[region].bounds
    out: list[Photo] = []
    y = y0
    while y <= y1 + step_m:
        x = x0
        while x <= x1 + step_m:
            lon, lat = FMAP.to_wgs84(x, y)
            out.append(Photo(t=200.0, index=len(out), lon=lon, lat=lat, alt_m=alt, heading_deg=0.0))
            x += step_m
        y += step_m
    return out


def test_a_pattern_flown_without_proof_of_coverage_is_not_achieved() -> None:
    d = Driver()
    g = Goal(action="take_image", region="region_1")
    _start(d, [g])
    plan = _plan("P1", "m.p0", ("take_image", ["region_1"]))
    d.feed("vehicle/telemetry", _tel(1.0, 99.0, mode="hold", at_base=""))
    d.s.plan, d.s.index, d.s.phase = plan, 0, "acting"
    out: list[tuple[str, Any]] = []
    dispatch._action_done(d.s, 10.0, out)
    assert g not in d.s.achieved and g in d.s.dropped
    assert "covered 0.0 % < 99 %" in d.s.dropped_why[0]


def test_each_dropped_goal_keeps_its_own_reason_and_nothing_left_flies_home() -> None:
    d = Driver()
    goals = [Goal(action="take_image", region="region_1"), Goal(action="take_image", region="region_5")]
    _start(d, goals)
    plan = _plan("P1", "m.p0", ("go_to", ["base_1", "region_1"]), ("take_image", ["region_1"]))
    q = _only(d.feed("planning/plan", plan), FaultQuery)
    out = d.feed("fault/decision", _decision(q, "replan", reason="x", p_next=0.6, p_plan=0.1, battery_pct=100.0))
    prob = _only(out, PlanningProblem)
    why = ["region_1: take_image needs 130 %", "region_5 is beyond range even from the nearest base"]
    bad = PlanFailure(problem_id=prob.problem_id, kind="infeasible", reason=why[0], goals=goals, reasons=why)
    prob2 = _only(d.feed("planning/plan", bad), PlanningProblem)
    assert d.s.dropped_why == why
    # Every goal gone: the next problem asks only for the way to the end base (nothing to plan),
    # not for the original goals again.
    assert set(prob2.mission.goals) == set(goals) and set(prob2.achieved) == set(goals)


class Driver:
    def __init__(self) -> None:
        self.step, self.state = make_core(FMAP, DEFAULT_PROFILE)
        self.now = 0.0

    def feed(self, topic: str, msg: Any) -> list[tuple[str, Any]]:
        self.now = max(self.now, getattr(msg, "t", 0.0))
        self.state, out = self.step(self.state, topic, msg, self.now)
        return out

    @property
    def s(self) -> MissionState:
        return self.state  # type: ignore[no-any-return]


def _only(out: list[tuple[str, Any]], tp: type) -> Any:
    got = [m for _, m in out if isinstance(m, tp)]
    assert len(got) == 1, f"expected one {tp.__name__} in {[type(m).__name__ for _, m in out]}"
    return got[0]


def _decision(q: FaultQuery, decision: str, **kw: Any) -> FaultDecision:
    """Fault detection's answer to `q` (ids from the query; probabilities and battery given)."""
    kw.setdefault("reason", "")
    return FaultDecision(query_id=q.query_id, plan_id=q.plan_id, next_index=q.next_index, decision=decision, **kw)


def _start(d: Driver, goals: list[Goal], events: list[GoalEvent] | None = None) -> None:
    out = d.feed("planning/problem", _problem(goals, events))
    ping = _only(out, Hold)  # the ping for the vehicle's state
    d.feed("vehicle/telemetry", _tel(0.0, 100.0))
    d.feed("vehicle/reply", CommandDone(cmd_id=ping.cmd_id, ok=True))


def _image_mission(d: Driver) -> tuple[FaultQuery, Plan]:
    """One photo of region_1 from base_1 started, its 3-action plan in: the first fault query."""
    _start(d, [Goal(action="take_image", region="region_1")])
    plan = _plan(
        "P1",
        "m.p0",
        ("go_to", ["base_1", "region_1"]),
        ("take_image", ["region_1"]),
        ("go_to_base", ["region_1", "base_1"]),
    )
    q: FaultQuery = _only(d.feed("planning/plan", plan), FaultQuery)
    return q, plan


def test_full_action_cycle_take_image_then_home() -> None:
    d = Driver()
    q, plan = _image_mission(d)
    assert q.next_index == 0 and len(q.remaining) == 3 and q.battery_pct == 100.0
    out = d.feed(
        "fault/decision",
        _decision(q, "continue", p_next=0.95, p_plan=0.9, battery_pct=100.0),
    )
    assert _only(out, ActionDispatch).index == 0
    arm = _only(out, Arm)
    # arm -> takeoff -> route request -> fly
    out = d.feed("vehicle/reply", CommandAck(cmd_id=arm.cmd_id, accepted=True))
    assert out == []
    out = d.feed("vehicle/reply", CommandDone(t=1.0, cmd_id=arm.cmd_id, ok=True))
    tk = _only(out, Takeoff)
    d.feed("vehicle/telemetry", _tel(15.0, 99.0, mode="hold", at_base=""))
    out = d.feed("vehicle/reply", CommandDone(t=15.0, cmd_id=tk.cmd_id, ok=True))
    rr = _only(out, RouteRequest)
    wp = [rr.origin, rr.dest]
    out = d.feed("paths/reply", RouteReply(req_id=rr.req_id, ok=True, planner="visgraph", waypoints=wp, length_m=300.0))
    fly = _only(out, FlyRoute)
    assert fly.task == "transit" and fly.waypoints == wp
    out = d.feed("vehicle/reply", CommandDone(t=100.0, cmd_id=fly.cmd_id, ok=True))
    assert _only(out, ActionFeedback).status == "succeeded"
    q2 = _only(out, FaultQuery)
    assert q2.next_index == 1 and d.s.here == "region_1"
    out = d.feed(
        "fault/decision",
        _decision(q2, "continue", p_next=0.9, p_plan=0.9, battery_pct=95.0),
    )
    cr = _only(out, CoverageRequest)
    assert cr.region == "region_1" and cr.task == "survey"
    out = d.feed(
        "paths/reply",
        CoverageReply(
            req_id=cr.req_id,
            ok=True,
            region="region_1",
            task="survey",
            waypoints=wp,
            working=[True],
            length_m=500.0,
            alt_m=110.0,
            speed_mps=3.0,
            trigger_m=25.0,
        ),
    )
    fly = _only(out, FlyRoute)
    # The pattern's own altitude, speed, camera trigger distance and working segments.
    assert (fly.task, fly.alt_m, fly.speed_mps, fly.trigger_m, fly.working) == ("survey", 110.0, 3.0, 25.0, [True])
    for p in _photos_over("region_1", 110.0):  # the camera's photos, as the vehicle reports them
        d.feed("vehicle/telemetry", p)
    out = d.feed("vehicle/reply", CommandDone(t=300.0, cmd_id=fly.cmd_id, ok=True))
    assert d.s.achieved == [Goal(action="take_image", region="region_1")]
    q3 = _only(out, FaultQuery)
    out = d.feed(
        "fault/decision",
        _decision(q3, "continue", p_next=0.9, p_plan=0.9, battery_pct=90.0),
    )
    rr = _only(out, RouteRequest)
    out = d.feed("paths/reply", RouteReply(req_id=rr.req_id, ok=True, planner="rrt", waypoints=wp, length_m=300.0))
    fly = _only(out, FlyRoute)
    out = d.feed("vehicle/reply", CommandDone(t=400.0, cmd_id=fly.cmd_id, ok=True))
    land = _only(out, Land)
    d.feed("vehicle/telemetry", _tel(420.0, 80.0, mode="landed", at_base="base_1"))
    out = d.feed("vehicle/reply", CommandDone(t=420.0, cmd_id=land.cmd_id, ok=True))
    summary = _only(out, MissionSummary)
    assert summary.status == "completed" and summary.goals_achieved == 1 and summary.replans == 0
    assert summary.battery_min_pct == 80.0 and summary.landed_at == "base_1"
    assert {p.planner: p.count for p in summary.path_planners} == {"rrt": 1, "visgraph": 1}
    # once done, nothing more comes out of it
    assert d.feed("planning/plan", plan) == []


def test_replan_uses_the_fault_estimate_and_same_plan_twice_returns() -> None:
    d = Driver()
    q, plan = _image_mission(d)
    out = d.feed(
        "fault/decision",
        _decision(
            q, "replan", reason="drains fast", p_next=0.4, p_plan=0.3, battery_pct=100.0, discharge_pct_s_est=0.084
        ),
    )
    prob = _only(out, PlanningProblem)
    assert prob.discharge_pct_s == pytest.approx(0.084) and prob.reason.startswith("fault")
    assert prob.state.at == "base_1" and prob.previous_plan_id == "P1"
    same = msgspec.structs.replace(plan, plan_id="P2", problem_id=prob.problem_id, same_as_previous=True)
    q = _only(d.feed("planning/plan", same), FaultQuery)
    out = d.feed(
        "fault/decision",
        _decision(
            q, "replan", reason="drains fast", p_next=0.4, p_plan=0.3, battery_pct=100.0, discharge_pct_s_est=0.084
        ),
    )
    prob2 = _only(out, PlanningProblem)
    same2 = msgspec.structs.replace(plan, plan_id="P3", problem_id=prob2.problem_id, same_as_previous=True)
    out = d.feed("planning/plan", same2)
    # landed at a base already: the mission ends there, aborted, naming why
    summary = _only(out, MissionSummary)
    assert summary.status == "aborted" and "same plan" in summary.reason and summary.replans == 2


def test_plan_before_the_pings_answer_waits_for_it() -> None:
    d = Driver()
    ping = _only(d.feed("planning/problem", _problem([Goal(action="take_image", region="region_1")])), Hold)
    plan = _plan("P1", "m.p0", ("go_to", ["base_1", "region_1"]))
    assert [m for _, m in d.feed("planning/plan", plan) if not isinstance(m, LogMessage)] == []
    assert d.s.phase == "ready"
    assert d.feed("vehicle/telemetry", _tel(0.0, 100.0)) == []
    q = _only(d.feed("vehicle/reply", CommandDone(cmd_id=ping.cmd_id, ok=True)), FaultQuery)
    assert q.battery_pct == 100.0 and q.next_index == 0


def test_a_refused_ping_is_asked_again_when_the_vehicle_speaks() -> None:
    """Seen through the MAVLink bridge: the vehicle refused the first ping (no link yet) and the
    mission, waiting for a CommandDone that never comes, hung."""
    d = Driver()
    ping = _only(d.feed("planning/problem", _problem([Goal(action="take_image", region="region_1")])), Hold)
    out = d.feed("vehicle/reply", CommandAck(cmd_id=ping.cmd_id, accepted=False, reason="no link to the vehicle"))
    assert "refused the start ping (1/5): no link to the vehicle" in _only(out, LogMessage).text
    plan = _plan("P1", "m.p0", ("go_to", ["base_1", "region_1"]))
    assert [m for _, m in d.feed("planning/plan", plan) if not isinstance(m, LogMessage)] == []
    assert d.s.phase == "ready"  # no state from the vehicle yet: nothing is dispatched
    again = _only(d.feed("vehicle/telemetry", _tel(0.0, 100.0)), Hold)
    assert again.cmd_id != ping.cmd_id
    assert d.feed("vehicle/telemetry", _tel(0.1, 100.0)) == []  # one new ping, not one per sample
    q = _only(d.feed("vehicle/reply", CommandDone(cmd_id=again.cmd_id, ok=True)), FaultQuery)
    assert q.battery_pct == 100.0 and q.next_index == 0


def test_a_vehicle_that_keeps_refusing_the_ping_ends_the_mission() -> None:
    d = Driver()
    ping = _only(d.feed("planning/problem", _problem([Goal(action="take_image", region="region_1")])), Hold)
    out: list[tuple[str, Any]] = []
    for i in range(5):
        out = d.feed("vehicle/reply", CommandAck(cmd_id=ping.cmd_id, accepted=False, reason="motor failure"))
        if i < 4:
            ping = _only(d.feed("vehicle/telemetry", _tel(float(i), 100.0)), Hold)
    summary = _only(out, MissionSummary)
    assert summary.status == "aborted" and summary.reason == "vehicle refused the start 5 times: motor failure"
    assert d.s.phase == "done" and d.feed("vehicle/telemetry", _tel(9.0, 100.0)) == []


def test_infeasible_initial_problem_is_reported_not_flown() -> None:
    d = Driver()
    _start(d, [Goal(action="take_image", region="region_1")])
    out = d.feed("planning/plan", PlanFailure(problem_id="m.p0", kind="infeasible", reason="region_1 is beyond range"))
    summary = _only(out, MissionSummary)
    assert summary.status == "infeasible" and "beyond range" in summary.reason


def test_goal_changes_apply_at_the_next_boundary_and_timed_events_fire() -> None:
    d = Driver()
    ev = GoalEvent(at_s=50.0, op="add", goal=Goal(action="take_image", region="region_2"))
    _start(d, [Goal(action="take_image", region="region_1")], [ev])
    plan = _plan("P1", "m.p0", ("clean_camera", ["base_1"]), ("go_to", ["base_1", "region_1"]))
    q = _only(d.feed("planning/plan", plan), FaultQuery)
    # an operator's change arrives while the fault question is open: queued, not applied yet
    out = d.feed("goals/accepted", GoalAdd(goal=Goal(action="take_image", region="region_3")))
    assert not any(isinstance(m, PlanningProblem) for _, m in out)
    out = d.feed(
        "fault/decision",
        _decision(q, "continue", p_next=0.9, p_plan=0.9, battery_pct=100.0),
    )
    from harpia.schemas.vehicle import CleanCamera

    clean = _only(out, CleanCamera)
    out = d.feed("vehicle/reply", CommandDone(t=60.0, cmd_id=clean.cmd_id, ok=True))
    prob = _only(out, PlanningProblem)
    regions = [g.region for g in prob.mission.goals]
    assert regions == ["region_1", "region_2", "region_3"] and prob.reason.startswith("goals changed")


def test_rejected_command_fails_the_action_and_replans_and_violations_are_counted() -> None:
    d = Driver()
    _start(d, [Goal(action="take_image", region="region_1")])
    plan = _plan("P1", "m.p0", ("go_to", ["base_1", "region_1"]))
    q = _only(d.feed("planning/plan", plan), FaultQuery)
    out = d.feed(
        "fault/decision",
        _decision(q, "continue", p_next=0.9, p_plan=0.9, battery_pct=100.0),
    )
    arm = _only(out, Arm)
    out = d.feed("vehicle/reply", CommandAck(cmd_id=arm.cmd_id, accepted=False, reason="motor out"))
    assert _only(out, ActionFeedback).status == "failed"
    assert "motor out" in _only(out, PlanningProblem).reason
    lon, lat = FMAP.to_wgs84(0.0, 0.0)
    d.feed("vehicle/telemetry", GeofenceViolation(lon=lon, lat=lat, zone="cidade"))
    assert d.s.violations == 1


def test_return_decision_flies_to_the_nearest_base() -> None:
    d = Driver()
    _start(d, [Goal(action="take_image", region="region_1")])
    plan = _plan("P1", "m.p0", ("go_to", ["base_1", "region_1"]), ("take_image", ["region_1"]))
    q = _only(d.feed("planning/plan", plan), FaultQuery)
    out = d.feed(
        "fault/decision",
        _decision(q, "continue", p_next=0.9, p_plan=0.9, battery_pct=100.0),
    )
    arm = _only(out, Arm)
    tk = _only(d.feed("vehicle/reply", CommandDone(cmd_id=arm.cmd_id, ok=True)), Takeoff)
    d.feed("vehicle/telemetry", _tel(20.0, 99.0, mode="hold", at_base=""))
    rr = _only(d.feed("vehicle/reply", CommandDone(t=20.0, cmd_id=tk.cmd_id, ok=True)), RouteRequest)
    wp = [rr.origin, GeoPoint(lon=rr.dest.lon, lat=rr.dest.lat)]
    fly = _only(
        d.feed("paths/reply", RouteReply(req_id=rr.req_id, ok=True, planner="visgraph", waypoints=wp, length_m=9.0)),
        FlyRoute,
    )
    d.feed("vehicle/telemetry", _tel(200.0, 19.0, mode="hold", at_base=""))
    q = _only(d.feed("vehicle/reply", CommandDone(t=200.0, cmd_id=fly.cmd_id, ok=True)), FaultQuery)
    assert q.nearest_base_battery_pct > 0.0
    out = d.feed(
        "fault/decision",
        _decision(q, "return", reason="battery 19 % <= 20 %", p_next=0.2, p_plan=0.1, battery_pct=19.0),
    )
    rr = _only(out, RouteRequest)
    assert d.s.phase == "returning" and d.s.return_base in FMAP.bases
    from harpia.schemas.vehicle import ReturnToBase

    rtb = _only(
        d.feed("paths/reply", RouteReply(req_id=rr.req_id, ok=True, planner="visgraph", waypoints=wp, length_m=9.0)),
        ReturnToBase,
    )
    d.feed("vehicle/telemetry", _tel(300.0, 15.0, mode="landed", at_base=d.s.return_base))
    # landed at the base: plan the rest from there, with the battery's real rate
    prob = _only(d.feed("vehicle/reply", CommandDone(t=300.0, cmd_id=rtb.cmd_id, ok=True)), PlanningProblem)
    assert prob.state.at == d.s.return_base and prob.reason.startswith("after returning")
    failed = PlanFailure(problem_id=prob.problem_id, kind="no_plan", reason="no plan")
    summary = _only(d.feed("planning/plan", failed), MissionSummary)
    assert summary.status == "aborted" and "no plan" in summary.reason and summary.landed_at == d.s.return_base


def test_goals_beyond_the_battery_are_dropped_and_the_rest_flown() -> None:
    d = Driver()
    goals = [Goal(action="take_image", region="region_1"), Goal(action="take_image", region="region_5")]
    _start(d, goals)
    plan = _plan("P1", "m.p0", ("go_to", ["base_1", "region_1"]), ("take_image", ["region_1"]))
    q = _only(d.feed("planning/plan", plan), FaultQuery)
    out = d.feed(
        "fault/decision",
        _decision(q, "replan", reason="x", p_next=0.6, p_plan=0.1, battery_pct=100.0, discharge_pct_s_est=0.14),
    )
    prob = _only(out, PlanningProblem)
    bad = PlanFailure(
        problem_id=prob.problem_id, kind="infeasible", reason="region_5: take_image needs 130 %", goals=[goals[1]]
    )
    prob2 = _only(d.feed("planning/plan", bad), PlanningProblem)
    assert [g.region for g in prob2.mission.goals] == ["region_1"] and prob2.discharge_pct_s == pytest.approx(0.14)
    home = _plan("P3", prob2.problem_id, ("go_to_base", ["base_1", "base_1"]))
    home = msgspec.structs.replace(home, actions=[])
    d.feed("vehicle/telemetry", _tel(10.0, 99.0, mode="landed", at_base="base_1"))
    summary = _only(d.feed("planning/plan", home), MissionSummary)
    # Landed safely at the end without a goal: partial, not aborted, with the goal and its reason.
    assert summary.status == "partial" and "region_5" in summary.reason and summary.goals_total == 2
    assert [(d.goal, d.reason) for d in summary.dropped_goals] == [(goals[1], "region_5: take_image needs 130 %")]


def test_a_step_returns_a_new_state_and_leaves_the_old_one_as_it_was() -> None:
    d = Driver()
    _start(d, [Goal(action="take_image", region="region_1")])
    before = d.state
    snapshot = copy.deepcopy(before)
    d.feed("planning/plan", _plan("P1", "m.p0", ("go_to", ["base_1", "region_1"])))
    assert d.state is not before and d.s.plan is not None and d.s.plan_times == [0.0]
    assert before == snapshot


def test_a_step_that_raises_halfway_leaves_the_runners_state_unchanged(monkeypatch: pytest.MonkeyPatch) -> None:
    d = Driver()
    _start(d, [Goal(action="take_image", region="region_1")], [GoalEvent(at_s=0.0, op="add", goal=GOAL_2)])
    svc: Service[MissionState] = Service(name="mission", inputs=[], step=d.step, state=d.s)
    before = svc.state
    snapshot = copy.deepcopy(before)
    seen: list[MissionState] = []

    def fail(s: MissionState, *args: Any) -> None:
        seen.append(s)
        raise RuntimeError("replanning broke")

    # The plan is taken in, the timed goal event applied, and the replan fails: the step raises
    # with the plan, the plan times, the goals and the events already changed on its copy.
    monkeypatch.setattr(dispatch, "request_replan", fail)
    svc.handle(CaptureBus(uav="uav1"), "planning/plan", _plan("P1", "m.p0", ("go_to", ["base_1", "region_1"])))
    assert svc.stats.errors == 1
    assert seen[0].plan is not None and GOAL_2 in seen[0].goals and not seen[0].events  # halfway indeed
    assert svc.state is before and before == snapshot
    assert before.plan is None and before.plan_times == [] and len(before.events) == 1


def test_a_goal_added_in_flight_gets_its_pattern_before_the_replan() -> None:
    from harpia.schemas.paths import DistanceReply, DistanceRequest
    from harpia.schemas.planning import PatternCost, PatternSpec, Station

    d = Driver()
    g1 = Goal(action="take_image", region="region_1")
    spec1 = PatternSpec(region="region_1", task="survey")
    lon, lat = FMAP.to_wgs84(*FMAP.location("region_1"))
    st = Station(at_m=0.0, working_m=0.0, lon=lon, lat=lat, routes=[])
    pc1 = PatternCost(spec=spec1, tour_m=10.0, length_m=0.0, working_m=0.0, alt_m=100.0, speed_mps=3.0, stations=[st])
    out = d.feed("planning/problem", msgspec.structs.replace(_problem([g1]), patterns=[pc1]))
    ping = _only(out, Hold)
    d.feed("vehicle/telemetry", _tel(0.0, 100.0))
    d.feed("vehicle/reply", CommandDone(cmd_id=ping.cmd_id, ok=True))
    plan = _plan("P1", "m.p0", ("clean_camera", ["base_1"]), ("go_to", ["base_1", "region_1"]))
    q = _only(d.feed("planning/plan", plan), FaultQuery)
    g5 = Goal(action="pulverize", region="region_5", agent="A", rate_l_ha=15.0)
    d.feed("goals/accepted", GoalAdd(goal=g5))
    from harpia.schemas.vehicle import CleanCamera

    clean = _only(
        d.feed("fault/decision", _decision(q, "continue", p_next=0.9, p_plan=0.9, battery_pct=100.0)), CleanCamera
    )
    out = d.feed("vehicle/reply", CommandDone(t=60.0, cmd_id=clean.cmd_id, ok=True))
    # The new goal has no pattern yet: path planning is asked for it (with its own rate) first.
    req = _only(out, DistanceRequest)
    assert not any(isinstance(m, PlanningProblem) for _, m in out)
    spec5 = PatternSpec(region="region_5", task="spray", rate_l_ha=15.0)
    assert req.patterns == [spec5] and req.names == ["region_5"] and d.s.phase == "patterns"
    pc5 = msgspec.structs.replace(pc1, spec=spec5)
    out = d.feed("paths/reply", DistanceReply(req_id=req.req_id, ok=True, patterns=[pc5]))
    prob = _only(out, PlanningProblem)
    assert [pc.spec for pc in prob.patterns] == [spec1, spec5] and g5 in prob.mission.goals
