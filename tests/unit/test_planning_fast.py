"""The fast engine through the portfolio: validated plans, stops exactly when needed, replans."""

from __future__ import annotations

import pytest
from harpia.bench.synthetic import generated_problem, line_problem
from harpia.schemas.goals import Goal
from harpia.schemas.planning import Distance, DroneState, Plan, PlanFailure, PlanningProblem
from harpia.services.planning import fast
from harpia.services.planning.problem import instance, leg_m
from harpia.services.planning.runtime import solve

XS = {"base_1": 0.0, "region_1": 1000.0, "region_2": 2000.0, "region_3": 2600.0, "base_2": 3000.0}


def plan_of(p: PlanningProblem) -> Plan:
    r = solve(p, "fast")
    assert isinstance(r, Plan), r
    assert r.validated and r.planner == "fast"
    return r


def names(p: Plan) -> list[str]:
    return [a.name for a in p.actions]


def spray(region: str, agent: str) -> Goal:
    return Goal(action="pulverize", region=region, agent=agent)


def image(region: str) -> Goal:
    return Goal(action="take_image", region=region)


@pytest.mark.parametrize(("seed", "n", "health"), [(1, 2, 1.0), (2, 4, 0.7), (3, 5, 0.5), (2, 6, 0.3), (5, 6, 1.0)])
def test_every_plan_validates_and_ends_landed_at_the_end(seed: int, n: int, health: float) -> None:
    p = generated_problem(seed, n, health=health)
    r = solve(p, "auto")
    assert isinstance(r, Plan), r
    assert r.validated and r.planner == "fast"
    last = r.actions[-1]
    assert last.name == "go_to_base" and last.args[1] == p.mission.end
    assert all(a.battery_after_pct >= p.profile.base_margin_pct - 1e-6 for a in r.actions)
    for a, b in zip(r.actions, r.actions[1:], strict=False):
        assert b.start_s >= a.start_s + a.duration_s
    assert r.makespan_s == pytest.approx(last.start_s + last.duration_s, abs=1e-3)


def test_no_stop_when_the_battery_and_tank_suffice() -> None:
    p = line_problem(XS, [image("region_1"), image("region_2"), spray("region_3", "A")], end="base_2")
    assert names(plan_of(p)).count("recharge_battery") == 0
    assert names(plan_of(p)).count("recharge_input") == 1  # the tank starts empty: one fill


def test_recharge_appears_when_the_battery_does_not_suffice() -> None:
    goals = [image("region_1"), image("region_2"), image("region_3")]
    long_ = line_problem(XS, goals, end="base_2", survey_m=4000.0)  # 144 % of battery in surveys alone
    n = names(plan_of(long_))
    assert n.count("recharge_battery") >= 1
    short = line_problem(XS, goals, end="base_2", survey_m=400.0)
    assert names(plan_of(short)).count("recharge_battery") == 0


def test_refills_follow_agents_and_loads() -> None:
    same = [spray("region_1", "A"), spray("region_2", "A")]
    assert names(plan_of(line_problem(XS, same))).count("recharge_input") == 1
    two = [spray("region_1", "A"), spray("region_2", "B")]
    n = plan_of(line_problem(XS, two))
    fills = [a.args[1] for a in n.actions if a.name == "recharge_input"]
    assert sorted(fills) == ["A", "B"]
    four = [spray("region_1", "A"), spray("region_2", "A"), spray("region_3", "A"), spray("region_1", "B")]
    assert names(plan_of(line_problem(XS, four))).count("recharge_input") == 2
    loaded = DroneState(at="base_1", lon=0.0, lat=0.0, battery_pct=100.0, tank_agent="A", tank_l=40.0)
    assert names(plan_of(line_problem(XS, same, state=loaded))).count("recharge_input") == 0


def test_replan_from_a_region_in_the_air_with_part_of_the_battery() -> None:
    st = DroneState(at="region_2", lon=0.0, lat=0.0, battery_pct=40.0, airborne=True, camera_clean=True)
    goals = [image("region_1"), image("region_2"), image("region_3")]
    p = line_problem(XS, goals, state=st, achieved=[image("region_1")], end="base_2")
    r = plan_of(p)
    assert r.actions[0].name == "take_image" and r.actions[0].args == ["region_2"]
    assert r.actions[0].battery_before_pct == pytest.approx(40.0)
    assert not any(a.args[:1] == ["region_1"] for a in r.actions if a.name == "take_image")


def test_replan_from_here_mid_leg() -> None:
    xs = {**XS, "here": 1500.0}
    st = DroneState(at="", lon=0.0, lat=0.0, battery_pct=30.0, airborne=True)
    p = line_problem(xs, [image("region_1"), image("region_3")], state=st, end="base_2")
    r = plan_of(p)
    assert r.actions[0].args[0] == "here"
    assert r.actions[0].battery_before_pct == pytest.approx(30.0)


def test_replan_from_here_needs_distances_for_here() -> None:
    st = DroneState(at="", lon=0.0, lat=0.0, battery_pct=30.0, airborne=True)
    r = solve(line_problem(XS, [image("region_1")], state=st))
    assert isinstance(r, PlanFailure) and r.kind == "invalid_input" and "here" in r.reason


def test_all_goals_achieved_still_lands_at_the_end() -> None:
    st = DroneState(at="region_1", lon=0.0, lat=0.0, battery_pct=50.0, airborne=True)
    p = line_problem(XS, [image("region_1")], state=st, achieved=[image("region_1")], end="base_2")
    r = plan_of(p)
    assert names(r) == ["go_to_base"] and r.actions[0].args == ["region_1", "base_2"]


def test_infeasible_goal_is_named_with_the_battery_it_needs() -> None:
    p = line_problem(XS, [image("region_1"), image("region_3")], survey_m=30000.0)
    r = solve(p)
    assert isinstance(r, PlanFailure) and r.kind == "infeasible"
    assert (
        r.reason.startswith("region_1: take_image needs ")
        and "% battery from the nearest base at this health" in r.reason
    )


def test_region_beyond_range_even_from_the_nearest_base() -> None:
    xs = {"base_1": 0.0, "region_1": 1000.0, "region_far": 60000.0}
    r = solve(line_problem(xs, [image("region_far")]))
    assert isinstance(r, PlanFailure) and r.kind == "infeasible"
    assert r.reason == "region_far is beyond range even from the nearest base"


def test_lower_health_means_a_longer_or_equal_plan() -> None:
    goals = [image("region_1"), image("region_2"), spray("region_3", "A")]
    spans = [
        plan_of(line_problem(XS, goals, survey_m=1200.0, health=h, end="base_2")).makespan_s for h in (1.0, 0.7, 0.5)
    ]
    assert spans[0] <= spans[1] <= spans[2]
    assert spans[2] > spans[0]  # at half health it must stop to recharge


def test_unreachable_pairs_are_not_flown() -> None:
    # No route base_1 <-> region_2 (a missing row): the drone must go through region_1.
    p = line_problem(XS, [image("region_2")])
    dists = [d for d in p.distances if {d.a, d.b} != {"base_1", "region_2"}]
    p2 = PlanningProblem(**{**{f: getattr(p, f) for f in p.__struct_fields__}, "distances": dists})
    r = solve(p2, "fast")
    assert isinstance(r, Plan)
    legs = [(a.args[0], a.args[1]) for a in r.actions if a.name in ("go_to", "go_to_base")]
    assert ("base_1", "region_2") not in legs and ("region_2", "base_1") not in legs


def test_fast_is_exact_on_small_problems() -> None:
    inst = instance(generated_problem(7, 5, health=0.5))
    res = fast.solve(inst)
    assert res is not None and res.optimal and res.bound_s == res.makespan_s


def test_same_problem_same_plan() -> None:
    p = generated_problem(11, 8, health=0.7)
    a, b = solve(p), solve(p)
    assert isinstance(a, Plan) and isinstance(b, Plan)
    assert a.actions == b.actions and a.plan_id == b.plan_id


def test_distance_rows_are_symmetric_and_the_shorter_wins() -> None:
    p = line_problem(XS, [image("region_1")])
    p2 = PlanningProblem(
        **{
            **{f: getattr(p, f) for f in p.__struct_fields__},
            "distances": [*p.distances, Distance(a="region_1", b="base_1", m=800.0)],
        }
    )
    # As the model's distance: 800 m flown in two pieces, with a stop between (schemas/motion.py).
    assert instance(p2).d("base_1", "region_1") == leg_m(800.0, p.profile) > 800.0


def test_unknown_start_location_is_bad_input() -> None:
    st = DroneState(at="region_9", lon=0.0, lat=0.0, battery_pct=50.0, airborne=True)
    r = solve(line_problem(XS, [image("region_1")], state=st))
    assert isinstance(r, PlanFailure) and r.kind == "invalid_input" and "region_9" in r.reason


def test_start_at_an_uncovered_location_plans_from_it() -> None:
    # The drone hovers over a point that has routes but no coverage (neither base nor goal region).
    p = line_problem(XS, [image("region_1")])
    st = DroneState(at="region_2", lon=0.0, lat=0.0, battery_pct=60.0, airborne=True)
    cov = [c for c in p.coverage if c.region != "region_2"]
    p2 = PlanningProblem(**{**{f: getattr(p, f) for f in p.__struct_fields__}, "coverage": cov, "state": st})
    r = plan_of(p2)
    assert r.actions[0].name == "go_to" and r.actions[0].args == ["region_2", "region_1"]


def test_at_the_goal_region_with_a_wrong_tank_it_goes_to_refill_and_comes_back() -> None:
    st = DroneState(at="region_1", lon=0.0, lat=0.0, battery_pct=80.0, airborne=True, tank_agent="B", tank_l=40.0)
    r = plan_of(line_problem(XS, [spray("region_1", "A")], state=st))
    assert names(r)[:3] == ["go_to_base", "recharge_input", "go_to"]
    assert r.actions[1].args[1] == "A" and r.actions[2].args[1] == "region_1"


def test_nothing_left_and_landed_at_the_end_is_an_empty_valid_plan() -> None:
    p = line_problem(XS, [image("region_1")], achieved=[image("region_1")])
    r = plan_of(p)
    assert r.actions == [] and r.makespan_s == 0.0


def test_the_pre_check_agrees_with_the_search_at_the_threshold() -> None:
    from harpia.services.planning.feasibility import need_pct

    def need(survey: float) -> float:
        inst = instance(line_problem(XS, [image("region_1")], survey_m=survey))
        return need_pct(inst, inst.tasks[0])[0]

    a, b = need(0.0), (need(1000.0) - need(0.0)) / 1000.0
    for target, feasible in ((99.5, True), (100.5, False)):
        p = line_problem(XS, [image("region_1")], survey_m=(target - a) / b)
        r = solve(p, "fast")
        assert isinstance(r, Plan) == feasible, r
        assert (fast.solve(instance(p)) is not None) == feasible  # the search agrees
