"""bench/sorties.py's pure helpers: the mission generators and the per-mission target checks."""

from __future__ import annotations

from typing import Any

from harpia.bench import sorties
from harpia.schemas.drone import DroneProfile
from harpia.schemas.geo import resolve_map
from harpia.schemas.missionfile import parse_mission


def test_nearest_base_takes_the_shortest_route_and_breaks_ties_by_name() -> None:
    d = {("b2", "r"): 10.0, ("b1", "r"): 10.0, ("b3", "r"): 5.0}
    assert sorties.nearest_base(["b1", "b2", "b3"], "r", d) == "b3"
    assert sorties.nearest_base(["b2", "b1"], "r", {k: 10.0 for k in d}) == "b1"


def test_farm6_is_a_valid_mission_with_a_large_survey_and_a_spray() -> None:
    fmap = resolve_map("farm")
    spec = parse_mission(sorties.FARM6, fmap, DroneProfile(), "FARM6")
    assert len(spec.goals) == 6
    assert any(g.action == "pulverize" for g in spec.goals)
    assert max(fmap.regions[g.region].area for g in spec.goals if g.action == "take_image") > 50e4  # > 50 ha


def test_draw_six_is_seeded_and_keeps_only_missions_with_a_split_goal() -> None:
    pool = sorties.farm_goal_pool()
    assert len(pool) == 24
    split = {"take_image region_5"}
    a = sorties.draw_six(pool, split, ["base_2", "base_1"], 3)
    assert a == sorties.draw_six(pool, split, ["base_1", "base_2"], 3)
    assert len(a) == 3
    for m in a:
        assert len(m["goals"]) == 6 and len({sorties.goal_text(g) for g in m["goals"]}) == 6
        assert any(sorties.goal_text(g) in split for g in m["goals"])
        assert m["start"] == m["end"] in ("base_1", "base_2")
    assert sorties.draw_six(pool, set(), ["base_1"], 2) == []  # bounded: no split goal, no mission


def test_table3_flights_draw_from_every_region() -> None:
    fl = sorties.table3_flights(1)
    assert len(fl) == 21
    farm = {g["region"] for f in fl if f.map_name == "farm" for g in f.mission["goals"]}
    assert farm & {"region_1", "region_2", "region_3", "region_4", "region_5"}  # beyond one battery
    assert all(f.health in sorties.HEALTHS for f in fl)


def _summary(**kw: Any) -> dict[str, Any]:
    s: dict[str, Any] = {
        "battery_min_pct": 12.0,
        "nfz_violations": 0,
        "goals": [
            {"achieved": True, "covered_pct": 99.5},
            {"achieved": True, "covered_pct": 100.0},
            {"achieved": False, "covered_pct": 10.0},
        ],
    }
    s.update(kw)
    return s


def test_checks_apply_the_issue_targets() -> None:
    c = sorties.checks(_summary(), [False])
    assert (c.coverage_min_pct, c.coverage_ok, c.battery_ok, c.nfz_ok, c.wrongly_dropped) == (99.5, True, True, True, 0)
    drops = [{"goal": {}, "reason": f"region_{i}: needs 120 % battery"} for i in range(3)]
    c = sorties.checks(_summary(battery_min_pct=4.9, nfz_violations=1, dropped_goals=drops), [True, False, True])
    assert (c.battery_ok, c.nfz_ok, c.wrongly_dropped) == (False, False, 2)
    c = sorties.checks(_summary(goals=[{"achieved": True, "covered_pct": 98.6}]), [])
    assert not c.coverage_ok
    c = sorties.checks(_summary(goals=[]), [])
    assert c.coverage_min_pct is None and c.coverage_ok


def test_a_drop_under_the_coverage_threshold_is_not_a_battery_drop() -> None:
    assert sorties.coverage_short("take_image region_12: covered 98.6 % < 99 %")
    assert not sorties.coverage_short("region_1: take_image: even a sortie to its pattern's point needs 103 % battery")
    s = _summary(
        dropped_goals=[
            {"goal": {}, "reason": "take_image region_12: covered 98.6 % < 99 %"},
            {"goal": {}, "reason": "region_1: take_image: needs 103 % battery"},
        ]
    )
    c = sorties.checks(s, [True, True])
    assert (c.short_dropped, c.wrongly_dropped) == (1, 1)
