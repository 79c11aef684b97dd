"""The UP model against the shipped PDDL file, and its actions on hand-made states."""

from __future__ import annotations

import re

from harpia.bench.synthetic import generated_problem, line_problem
from harpia.pddl import domain_text
from harpia.schemas.drone import DroneProfile, TankProfile
from harpia.schemas.goals import Goal
from harpia.schemas.planning import DroneState, PlanningProblem
from harpia.services.planning import fast
from harpia.services.planning.model import build
from harpia.services.planning.problem import instance
from harpia.services.planning.validate import check, exact_schedule, up_plan
from unified_planning.io import PDDLWriter

XS = {"base_1": 0.0, "region_1": 1000.0, "region_2": 2000.0, "base_2": 3000.0}
IMG = Goal(action="take_image", region="region_1")


def _norm(text: str) -> str:
    return " ".join(re.sub(r";[^\n]*", "", text).split())


def valid(p: PlanningProblem, seq: list[tuple[str, list[str]]]) -> tuple[bool, str]:
    inst = instance(p)
    m = build(inst)
    return check(m, up_plan(m, exact_schedule(inst, seq)))


def test_shipped_pddl_is_the_up_model() -> None:
    written = PDDLWriter(build(instance(generated_problem(1, 3))).problem).get_domain()
    assert _norm(domain_text()) == _norm(written)
    names = set(re.findall(r"\(:durative-action (\w+)", domain_text()))
    assert names == {
        "go_to",
        "go_to_base",
        "take_image",
        "pulverize_region",
        "recharge_battery",
        "recharge_input",
        "clean_camera",
    }
    for fluent in ("battery", "discharge_rate", "region_margin", "base_margin", "reserve", "distance"):
        assert f"({fluent}" in domain_text()


def test_a_leg_the_battery_cannot_make_is_not_applicable() -> None:
    far = Goal(action="take_image", region="region_2")
    low = DroneState(at="base_1", lon=0.0, lat=0.0, battery_pct=20.0)
    p = line_problem(XS, [far], state=low)
    ok, reason = valid(p, [("go_to", ["base_1", "region_2"])])
    assert not ok and "go_to" in reason
    d = fast.Domain(instance(p))
    assert d.go_to(fast.initial_state(instance(p)), "region_2") is None
    full = line_problem(XS, [far])
    seq = [("go_to", ["base_1", "region_2"]), ("take_image", ["region_2"]), ("go_to_base", ["region_2", "base_1"])]
    assert valid(full, seq) == (True, "")
    assert not valid(full, seq[:2])[0]  # not landed at the end base


def test_spraying_empties_the_tank() -> None:
    prof = DroneProfile(tank=TankProfile(capacity_l=7.0))  # one 300 m spray (6 l) per tank
    goals = [
        Goal(action="pulverize", region="region_1", agent="A"),
        Goal(action="pulverize", region="region_2", agent="A"),
    ]
    st = DroneState(at="base_1", lon=0.0, lat=0.0, battery_pct=100.0, tank_agent="A", tank_l=7.0)
    p = line_problem(XS, goals, state=st, profile=prof)
    no_refill = [
        ("go_to", ["base_1", "region_1"]),
        ("pulverize_region", ["region_1", "A"]),
        ("go_to", ["region_1", "region_2"]),
        ("pulverize_region", ["region_2", "A"]),
        ("go_to_base", ["region_2", "base_1"]),
    ]
    ok, reason = valid(p, no_refill)
    assert not ok and "pulverize_region(region_2, A)" in reason
    res = fast.solve(instance(p))
    assert res is not None
    names = [s.name for s in res.steps]
    assert names.count("recharge_input") == 1
    assert names.index("recharge_input") < max(i for i, n in enumerate(names) if n == "pulverize_region")


def test_the_wrong_agent_cannot_spray() -> None:
    st = DroneState(at="base_1", lon=0.0, lat=0.0, battery_pct=100.0, tank_agent="B", tank_l=40.0)
    p = line_problem(XS, [Goal(action="pulverize", region="region_1", agent="A")], state=st)
    seq = [
        ("go_to", ["base_1", "region_1"]),
        ("pulverize_region", ["region_1", "A"]),
        ("go_to_base", ["region_1", "base_1"]),
    ]
    assert not valid(p, seq)[0]
    assert valid(p, [("recharge_input", ["base_1", "A"]), *seq]) == (True, "")


def test_dirty_camera_blocks_take_image_until_cleaned() -> None:
    dirty = DroneState(at="base_1", lon=0.0, lat=0.0, battery_pct=100.0, camera_clean=False)
    p = line_problem(XS, [IMG], state=dirty)
    seq = [("go_to", ["base_1", "region_1"]), ("take_image", ["region_1"]), ("go_to_base", ["region_1", "base_1"])]
    ok, reason = valid(p, seq)
    assert not ok and "take_image" in reason
    assert valid(p, [("clean_camera", ["base_1"]), *seq]) == (True, "")
    # Spraying dirties it: spray-then-image needs a clean in between.
    st = DroneState(at="base_1", lon=0.0, lat=0.0, battery_pct=100.0, tank_agent="A", tank_l=40.0)
    p2 = line_problem(XS, [Goal(action="pulverize", region="region_1", agent="A"), IMG], state=st)
    bad = [
        ("go_to", ["base_1", "region_1"]),
        ("pulverize_region", ["region_1", "A"]),
        ("take_image", ["region_1"]),
        ("go_to_base", ["region_1", "base_1"]),
    ]
    assert not valid(p2, bad)[0]
    res = fast.solve(instance(p2))
    assert res is not None
    names = [s.name for s in res.steps]
    # The best order images first and needs no cleaning at all.
    assert names.index("take_image") < names.index("pulverize_region") and "clean_camera" not in names


def test_recharge_needs_the_ground_and_a_base() -> None:
    p = line_problem(XS, [IMG])
    seq = [("go_to", ["base_1", "region_1"]), ("recharge_battery", ["region_1"])]
    ok, reason = valid(p, seq)
    assert not ok and "recharge_battery" in reason
