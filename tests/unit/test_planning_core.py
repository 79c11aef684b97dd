"""The planning core: pure step, deterministic ids, same_as_previous on an unchanged replan."""

from __future__ import annotations

import msgspec
from harpia.bench.synthetic import generated_problem, line_problem
from harpia.schemas.goals import Goal
from harpia.schemas.planning import DroneState, Plan, PlanFailure, PlanningProblem
from harpia.schemas.topics import decoder, encode, topic
from harpia.services.mesh.memory import MemoryBus, MemoryHub
from harpia.services.mesh.runner import Service
from harpia.services.planning.core import make_core
from harpia.services.planning.engines import Engines, External
from harpia.services.planning.runtime import WallClock, live_engines, timed

ENGINES = live_engines(WallClock())
XS = {"base_1": 0.0, "region_1": 1000.0, "region_2": 2000.0}


def test_plan_then_same_replan_then_changed_replan() -> None:
    step, st = make_core(ENGINES)
    p = generated_problem(3, 4)
    st, out = step(st, "planning/problem", p, 12.0)
    [(name, plan)] = out
    assert name == "planning/plan" and isinstance(plan, Plan)
    assert plan.plan_id == f"{p.problem_id}/plan" and plan.problem_id == p.problem_id
    assert plan.t == 12.0 and not plan.same_as_previous
    p2 = msgspec.structs.replace(p, problem_id="gen-3-4-r1", reason="fault")
    st, [(_, again)] = step(st, "planning/problem", p2, 50.0)
    assert isinstance(again, Plan) and again.same_as_previous and again.plan_id == "gen-3-4-r1/plan"
    fewer = msgspec.structs.replace(p2, problem_id="gen-3-4-r2", achieved=[p.mission.goals[0]])
    st, [(_, changed)] = step(st, "planning/problem", fewer, 60.0)
    assert isinstance(changed, Plan) and not changed.same_as_previous
    assert st.plans == 3 and st.failures == 0


def test_failures_are_published_and_other_topics_ignored() -> None:
    step, st = make_core(ENGINES)
    far = line_problem({"base_1": 0.0, "region_1": 90000.0}, [Goal(action="take_image", region="region_1")])
    st, [(name, fail)] = step(st, "planning/problem", far, 1.0)
    assert name == "planning/plan" and isinstance(fail, PlanFailure) and fail.kind == "infeasible"
    assert "region_1" in fail.reason and st.failures == 1
    st2, out = step(st, "mission/status", far, 2.0)
    assert out == [] and st2 == st


def test_replan_results_survive_the_wire_and_replay_equal() -> None:
    """The reply decodes from its topic, and the same inputs give the same payloads but wall_*."""
    st_run = DroneState(at="region_1", lon=0.0, lat=0.0, battery_pct=55.0, airborne=True)
    p = line_problem(XS, [Goal(action="take_image", region="region_2")], state=st_run)
    runs = []
    for _ in range(2):
        step, st = make_core(ENGINES)
        _, [(_, plan)] = step(st, "planning/problem", p, 3.0)
        back = decoder(topic("planning/plan")).decode(encode(plan))
        assert back == plan
        runs.append(msgspec.structs.replace(plan, wall_plan_time_s=0.0))
    assert runs[0] == runs[1]


def test_core_runs_in_the_service_runner_on_a_memory_bus() -> None:
    hub = MemoryHub()
    bus = MemoryBus(hub)
    bus.subscribe(topic("planning/plan"))
    step, st = make_core(ENGINES)
    svc = Service(name="planning", inputs=["planning/problem"], step=step, state=st)
    svc.handle(bus, "planning/problem", generated_problem(4, 2))
    assert svc.stats.published == 1 and svc.stats.errors == 0
    env = bus.recv(0.1)
    assert env is not None
    assert isinstance(decoder(topic("planning/plan")).decode(env.payload), Plan)


def test_the_core_calls_only_the_engines_it_is_given() -> None:
    """A fast search that finds nothing sends auto to the external engine, flagged as a fallback
    (the adapter, not the core, turns that into what is left of the wall-clock cap)."""
    calls: list[tuple[str, float, bool]] = []

    def external(problem: PlanningProblem, engine: str, time_cap_s: float, *, fallback: bool = False) -> External:
        calls.append((engine, time_cap_s, fallback))
        return External("no_plan", [], "stand-in")

    step, st = make_core(Engines(fast=lambda inst: None, external=external), time_cap_s=7.0)
    st, [(_, fail)] = step(st, "planning/problem", generated_problem(3, 2), 1.0)
    assert isinstance(fail, PlanFailure) and fail.kind == "no_plan" and fail.reason == "tamer: stand-in"
    assert calls == [("tamer", 7.0, True)] and fail.wall_plan_time_s == 0.0
    st, [(_, fail)] = step(
        st, "planning/problem", msgspec.structs.replace(generated_problem(3, 2), engine="kairos"), 2.0
    )
    assert isinstance(fail, PlanFailure) and calls[-1] == ("kairos", 7.0, False)


def test_the_shell_stamps_the_wall_time_of_the_step() -> None:
    clock = WallClock()
    step, st = make_core(live_engines(clock))
    _, [(_, plan)] = timed(step, clock)(st, "planning/problem", generated_problem(3, 2), 1.0)
    _, [(_, bare)] = step(st, "planning/problem", generated_problem(3, 2), 1.0)
    assert isinstance(plan, Plan) and plan.wall_plan_time_s > 0.0 and bare.wall_plan_time_s == 0.0
    assert msgspec.structs.replace(plan, wall_plan_time_s=0.0) == bare
