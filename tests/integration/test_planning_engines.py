"""TAMER and Kairos in their killable subprocesses: plans validate, and the fast engine is never
worse than TAMER by more than 1 % on seeded generated farms."""

from __future__ import annotations

import os

import pytest
from harpia.bench.synthetic import generated_problem
from harpia.schemas.planning import Plan, PlanFailure
from harpia.services.planning import tamer
from harpia.services.planning.runtime import solve
from harpia.testing import children_of

pytestmark = pytest.mark.integration

# Seeded farms on which TAMER answers within seconds here (it takes minutes on some 3-4 goal ones).
CASES = [(2, 2, 1.0), (4, 2, 1.0), (2, 3, 1.0), (3, 2, 0.5)]


@pytest.mark.parametrize(("seed", "n", "health"), CASES)
def test_fast_is_never_worse_than_tamer(seed: int, n: int, health: float) -> None:
    p = generated_problem(seed, n, health=health)
    ref = solve(p, "tamer", time_cap_s=25.0)
    mine = solve(p, "fast")
    assert isinstance(ref, Plan) and ref.validated and ref.planner == "tamer", ref
    assert isinstance(mine, Plan) and mine.validated
    assert mine.makespan_s <= ref.makespan_s * 1.01


def test_kairos_anytime_plan_validates() -> None:
    p = generated_problem(2, 2)
    r = solve(p, "kairos", time_cap_s=5.0)
    assert isinstance(r, Plan) and r.validated and r.planner == "kairos", r
    assert r.actions[-1].name == "go_to_base" and r.actions[-1].args[1] == p.mission.end


def test_the_time_cap_kills_the_engine() -> None:
    p = generated_problem(1, 6, health=0.5)  # TAMER needs far longer than this cap
    before = set(children_of(os.getpid()))
    r = solve(p, "tamer", time_cap_s=2.0)
    # A "timeout" failure for TAMER comes only from the hard cap firing (its child never reports
    # one), and the child is gone: killed, not left running. How soon after the cap solve()
    # returns is subprocess.run's timeout, not a figure to time on a loaded machine.
    assert isinstance(r, PlanFailure) and r.kind == "timeout" and "2 s" in r.reason
    assert set(children_of(os.getpid())) <= before, "the engine's process outlived the cap"


def test_child_reports_unknown_engine() -> None:
    with pytest.raises(ValueError, match="unknown engine"):
        tamer.run(generated_problem(1, 1), "popf", 1.0)
