"""Coverage goals beyond one battery or one tank: split into sorties that resume where they stop.

On the shipped farm, with its real route table and patterns (services/paths/patterns.py), and the
real planner (fast engine + unified-planning's validator through portfolio.solve).
"""

from __future__ import annotations

import functools
import itertools

import msgspec
import pytest
from harpia.schemas.drone import DEFAULT_PROFILE
from harpia.schemas.geo import FarmMap, load_map
from harpia.schemas.goals import Goal, MissionSpec
from harpia.schemas.planning import DroneState, Plan, PlanningProblem, Progress
from harpia.schemas.routing.collision import collision_model
from harpia.schemas.sensors import mission_patterns, pattern_spec, spray_geometry
from harpia.services.paths import patterns
from harpia.services.paths.table import MARGIN_M, distance_table
from harpia.services.planning import fast
from harpia.services.planning.engines import Engines, External
from harpia.services.planning.portfolio import solve
from harpia.services.planning.problem import instance, problem_from_mission

SURVEY_1 = Goal(action="take_image", region="region_1")  # 69 ha: about two batteries
SPRAY_6 = Goal(action="pulverize", region="region_6", agent="A")  # 3.1 ha: one battery, one tank
SPRAY_1 = Goal(action="pulverize", region="region_1", agent="A")  # 69 ha: many tanks


@functools.cache
def farm() -> FarmMap:
    return load_map("maps/farm.geojson")


def problem(goals: list[Goal], health: float = 1.0) -> PlanningProblem:
    fmap = farm()
    spec = MissionSpec(name="t", start="base_2", end="base_2", goals=goals)
    dists, cov = distance_table(fmap, DEFAULT_PROFILE)
    pats = patterns.costs(fmap, DEFAULT_PROFILE, collision_model(fmap, MARGIN_M), mission_patterns(spec))
    return problem_from_mission(fmap, DEFAULT_PROFILE, spec, health, dists, cov, patterns=pats)


def _no_external(problem: PlanningProblem, engine: str, time_cap_s: float, *, fallback: bool = False) -> External:
    raise AssertionError("the fast engine must plan sorties on its own")


ENGINES = Engines(fast=fast.solve, external=_no_external)


def plan_of(p: PlanningProblem) -> Plan:
    r = solve(p, ENGINES, "fast")
    assert isinstance(r, Plan), r
    assert r.validated
    return r


def test_a_survey_beyond_one_battery_flies_in_sorties_that_tile_the_pattern() -> None:
    p = problem([SURVEY_1, SPRAY_6])
    inst = instance(p)
    length = next(pc.length_m for pc in p.patterns if pc.spec == pattern_spec(SURVEY_1))
    chunks = inst.chunks
    assert len(chunks) >= 2
    assert chunks[0].from_m == 0.0 and chunks[-1].to_m == pytest.approx(length)
    assert all(a.to_m == b.from_m for a, b in itertools.pairwise(chunks))  # resume exactly there
    r = plan_of(p)
    assert [c.name for c in r.chunks] == [c.name for c in chunks]
    work = [a.args[0] for a in r.actions if a.name == "take_image"]
    assert work == [c.name for c in chunks]  # in pattern order
    for a in r.actions:
        if a.name == "go_to_base":
            assert a.battery_after_pct >= inst.base_margin - 1e-6
        if a.name in ("take_image", "pulverize_region"):
            assert a.battery_after_pct >= inst.region_margin - 1e-6
    # Between two sorties the drone lands and recharges.
    names = [a.name for a in r.actions]
    first, second = (names.index("take_image", k) for k in (0, names.index("take_image") + 1))
    assert "recharge_battery" in names[first:second]
    # The small spray region is one task at its own point, as always.
    assert ["region_6", "A"] in [a.args for a in r.actions if a.name == "pulverize_region"]


def test_a_spray_beyond_one_tank_gets_refills_where_the_tank_runs_dry() -> None:
    p = problem([SPRAY_1])
    inst = instance(p)
    pc = next(pc for pc in p.patterns if pc.spec == pattern_spec(SPRAY_1))
    per_m = spray_geometry(DEFAULT_PROFILE, SPRAY_1).litres_per_m
    cap = DEFAULT_PROFILE.tank.capacity_l
    assert pc.working_m * per_m > 3 * cap  # the field needs several tanks
    assert all(c.litres <= cap for c in inst.chunks)
    assert sum(c.litres for c in inst.chunks) == pytest.approx(pc.working_m * per_m, rel=1e-9)
    # Every cut but the last is where the tank (or the battery) says stop: no chunk is short.
    assert all(c.litres > 0.5 * cap for c in inst.chunks[:-1])
    r = plan_of(p)
    fills = [a for a in r.actions if a.name == "recharge_input"]
    sprays = [a for a in r.actions if a.name == "pulverize_region"]
    assert len(sprays) == len(inst.chunks) and len(fills) == len(sprays)


def test_progress_resumes_the_pattern_where_it_stopped() -> None:
    p = problem([SURVEY_1])
    full = instance(p).chunks
    half = full[0].to_m / 2.0
    resumed = msgspec.structs.replace(p, progress=[Progress(spec=pattern_spec(SURVEY_1), done_m=half)])
    chunks = instance(resumed).chunks
    assert chunks[0].from_m == half and chunks[-1].to_m == full[-1].to_m
    assert plan_of(resumed).chunks[0].from_m == half


def test_in_the_air_on_the_pattern_the_plan_starts_there() -> None:
    p = problem([SURVEY_1])
    cut = instance(p).chunks[0]
    lon, lat = cut.exit_lon, cut.exit_lat
    st = DroneState(at="", lon=lon, lat=lat, battery_pct=90.0, airborne=True)
    prog = [Progress(spec=pattern_spec(SURVEY_1), done_m=cut.to_m, drone_here=True)]
    here = msgspec.structs.replace(p, state=st, progress=prog)
    r = plan_of(here)
    assert r.chunks[0].from_m == cut.to_m
    # From "here", the first sortie's work comes first (its go_to is the few cm to itself).
    assert r.actions[0].name == "go_to" and r.actions[0].args == ["here", r.chunks[0].name]
    assert r.actions[0].duration_s < 0.1 and r.actions[1].name == "take_image"


def test_a_goal_no_sortie_can_reach_is_refused_naming_it() -> None:
    r = solve(problem([SURVEY_1], health=0.1), ENGINES, "fast")
    assert not isinstance(r, Plan)
    assert r.kind == "infeasible" and r.reason.startswith("region_1: take_image") and "needs" in r.reason
    assert r.goals == [SURVEY_1]


def test_a_goal_that_fits_stays_one_task() -> None:
    inst = instance(problem([SPRAY_6]))
    assert inst.chunks == () and [t.region for t in inst.tasks] == ["region_6"]


def test_a_replan_with_many_sorties_left_finds_a_plan() -> None:
    # Measured in flight (FARM6 at health 0.7, assumed 1.0): at region_8 with 73.6 % and the rate
    # found 1.5x worse, 17 tasks left (two fields in 6 sorties each); a beam of width 6 found no
    # plan and the mission aborted.
    goals = [
        Goal(action="take_image", region="region_1"),
        Goal(action="take_image", region="region_3"),
        Goal(action="pulverize", region="region_9", agent="A"),
        Goal(action="pulverize", region="region_8", agent="A"),
        Goal(action="take_image", region="region_10"),
        Goal(action="take_image", region="region_12"),
    ]
    p = problem(goals)
    lon, lat = farm().to_wgs84(*farm().location("region_8"))
    st = DroneState(at="region_8", lon=lon, lat=lat, battery_pct=73.6, airborne=True, tank_agent="A", tank_l=40.0)
    r = plan_of(msgspec.structs.replace(p, state=st, discharge_pct_s=0.0645))
    assert r.actions[0].name == "pulverize_region" and len(r.chunks) >= 12
