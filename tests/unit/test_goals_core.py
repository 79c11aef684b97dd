"""The goal manager's core: a mission accepted, route lengths asked once, goal changes validated;
its state is frozen, so a step that raises leaves the runner's state as it was."""

from __future__ import annotations

import copy
from typing import Any

import pytest
from harpia.schemas.drone import DEFAULT_PROFILE
from harpia.schemas.geo import resolve_map
from harpia.schemas.goals import Goal, GoalAck, GoalAdd, GoalRemove, MissionSpec, MissionStart
from harpia.schemas.paths import DistanceReply, DistanceRequest
from harpia.schemas.planning import PlanningProblem
from harpia.services.goals import core as gcore
from harpia.services.goals.core import GoalsState, make_core
from harpia.services.mesh.capture import CaptureBus
from harpia.services.mesh.runner import Service

FMAP = resolve_map("campus")
G1 = Goal(action="take_image", region="region_1")
G2 = Goal(action="take_image", region="region_2")
START = MissionStart(mission=MissionSpec(name="m", start="base_1", end="base_1", goals=[G1]))


def _flying() -> tuple[Any, GoalsState]:
    step, s = make_core(FMAP, DEFAULT_PROFILE)
    s, out = step(s, "goals/request", START, 0.0)
    req = next(m for _, m in out if isinstance(m, DistanceRequest))
    s, out = step(s, "paths/reply", DistanceReply(req_id=req.req_id, ok=True), 0.0)
    assert any(isinstance(m, PlanningProblem) for _, m in out)
    return step, s


def test_goal_changes_return_new_states_and_leave_the_old_ones_as_they_were() -> None:
    step, s0 = _flying()
    s1, out = step(s0, "goals/request", GoalAdd(goal=G2), 0.0)
    assert s0.goals == (G1,) and s1.goals == (G1, G2)
    assert [type(m) for _, m in out] == [GoalAdd, GoalAck] and out[1][1].goals == [G1, G2]
    s2, out = step(s1, "goals/request", GoalRemove(goal=G1), 0.0)
    assert s1.goals == (G1, G2) and s2.goals == (G2,) and out[1][1].accepted
    _, out = step(s2, "goals/request", GoalRemove(goal=G1), 0.0)
    assert not out[0][1].accepted and "not in the mission" in out[0][1].reason


def test_a_step_that_raises_halfway_leaves_the_runners_state_unchanged(monkeypatch: pytest.MonkeyPatch) -> None:
    step, s = make_core(FMAP, DEFAULT_PROFILE)
    svc: Service[GoalsState] = Service(name="goals", inputs=["goals/request"], step=step, state=s)
    before = svc.state
    snapshot = copy.deepcopy(before)

    def fail(level: str, text: str) -> Any:
        raise RuntimeError("logging broke")

    # The mission is accepted and the route lengths asked for before the log line that fails.
    monkeypatch.setattr(gcore, "_log", fail)
    svc.handle(CaptureBus(uav="uav1"), "goals/request", START)
    assert svc.stats.errors == 1
    assert svc.state is before and before == snapshot and before.spec is None and before.requests == 0
    monkeypatch.undo()
    svc.handle(CaptureBus(uav="uav1"), "goals/request", START)  # the same message again: accepted now
    assert svc.state.spec is not None and svc.state.requests == 1


def test_the_first_problem_names_the_maps_bases() -> None:
    # The distance reply's region costs cover the goals' regions only: the planner must be told
    # the bases, not infer them as "names without a region cost" (every other region would pass).
    from harpia.schemas.planning import Distance, RegionCost

    step, s = make_core(FMAP, DEFAULT_PROFILE)
    s, out = step(s, "goals/request", START, 0.0)
    req = next(m for _, m in out if isinstance(m, DistanceRequest))
    rows = [Distance(a="base_1", b=r, m=100.0) for r in FMAP.regions]
    reply = DistanceReply(
        req_id=req.req_id, ok=True, distances=rows, coverage=[RegionCost(region=G1.region, survey_m=1.0, spray_m=1.0)]
    )
    s, out = step(s, "paths/reply", reply, 0.0)
    prob = next(m for _, m in out if isinstance(m, PlanningProblem))
    assert prob.bases == sorted(FMAP.bases)
