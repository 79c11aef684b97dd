"""Fault detection against the vehicle simulator's battery (pure cores, in process)."""

from __future__ import annotations

import pytest
from harpia.bench.fault_loop import blind, fly
from harpia.services.vehicle.wind import WindConfig

WIND = WindConfig(mean_mps=3.0, dir_deg=45.0, gust_mps=1.0)


@pytest.mark.parametrize(
    ("map_name", "goals", "health"),
    [("campus", 6, 1.0), ("campus", 6, 0.5), ("farm", 4, 0.7), ("campus_field", 6, 0.3)],
)
def test_missions_land_with_the_reserve(map_name: str, goals: int, health: float) -> None:
    r = fly(map_name, health, 1, WIND, goals)
    replans = [d for d in r.decisions if d.decision == "replan"]
    assert r.safe and r.status == "completed", (r.status, r.reason, r.base_arrivals)
    assert len(replans) <= 1
    if health <= 0.7:  # the weak battery is noticed at the first action boundaries, not at 20 %
        # The estimate of the drain (the nominal 0.042 %/s over the health) is close from the
        # second boundary on; whether that calls for a replan depends on the plan's slack.
        early = [d for d in r.decisions if 1 <= d.next_index <= 2 and d.battery_pct > 75.0]
        assert early and all(0.042 / d.discharge_pct_s_est < health + 0.15 for d in early[1:] or early), early


def test_without_fault_detection_the_weak_battery_fails() -> None:
    r = fly("campus", 0.5, 1, WIND, 6, decide=blind)
    assert not r.safe
