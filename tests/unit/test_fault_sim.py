"""Fault detection in the loop of sim.py's missions: health 1.0 .. 0.3, wind, seeded."""

from __future__ import annotations

import numpy as np
import pytest
from harpia.bench import fault_sim as sim


def missions(health: float, wind: float, n: int = 3) -> list[tuple[sim.World, sim.Truth, int]]:
    out = []
    for k in range(n):
        seed = 7919 * k + int(100 * health) + int(1000 * wind)
        rng = np.random.default_rng(seed)
        out.append((sim.make_world(rng, 6, 800.0), sim.make_truth(rng, health, wind), seed))
    return out


@pytest.mark.parametrize("health", [1.0, 0.7, 0.5, 0.3])
def test_no_mission_lands_below_the_reserve(health: float) -> None:
    for world, truth, seed in missions(health, 0.15):
        o = sim.fly_mission(world, truth, sim.bn_rule(), seed=seed)
        assert o.min_pct > 0.0 and o.final_pct >= 5.0, (health, seed, o.status, o.final_pct)
        assert o.replans <= 3, [d.reason for d in o.decisions if d.decision != "continue"]
        if health >= 0.7:
            assert o.status == "completed", [d.reason for d in o.decisions if d.decision != "continue"]


def test_the_original_rule_does_run_out_here() -> None:
    # The same missions flown with Table 2 alone: the sweep is hard enough to tell them apart.
    bad = 0
    for world, truth, seed in missions(0.5, 0.15):
        o = sim.fly_mission(world, truth, sim.table2_rule(), seed=seed)
        bad += o.min_pct <= 0.0 or o.final_pct < 5.0
    assert bad >= 2
