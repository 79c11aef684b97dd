"""The planner's speed-ups change nothing: the fused successors, the cached bound, the shared
UP domain and the memoised validator give exactly what the plain versions give."""

from __future__ import annotations

import math

import pytest
from harpia.bench.synthetic import generated_problem
from harpia.schemas.planning import Plan
from harpia.services.planning import fast, validate
from harpia.services.planning.fast import Domain, Op, SearchState, Successor
from harpia.services.planning.model import build
from harpia.services.planning.problem import Instance, instance
from harpia.services.planning.runtime import solve
from harpia.services.planning.validate import Timed, check, exact_schedule, up_plan
from unified_planning.engines.plan_validator import TimeTriggeredPlanValidator
from unified_planning.engines.results import ValidationResultStatus
from unified_planning.io import PDDLWriter

CASES = [(1, 3, 1.0), (2, 5, 0.7), (3, 6, 0.5), (7, 6, 1.0), (11, 4, 0.5)]


def reference_successors(d: Domain, s: SearchState) -> list[Successor]:
    """Domain.successors before the speed-up: every macro run op by op through Domain.apply."""
    out: list[Successor] = []
    if not s.left:
        d._finish(s, out)
        return out
    for k in sorted(s.left):
        r = d.tasks[k].region
        task: Op = ("task", str(k))
        if s.loc == r and not s.landed:
            d._add(s, (task,), out)
        else:
            d._add(s, (("go_to", r), task), out)
        for b in d.inst.bases:
            pres: list[tuple[Op, ...]] = [() if (s.loc == b and s.landed) else (("go_to_base", b),)]
            if s.landed and s.loc in d.inst.bases and s.loc != b and s.battery < 100.0:
                pres.append((("recharge",), ("go_to_base", b)))
            for pre in pres:
                r0 = d._run(s, pre)
                if r0 is None:
                    continue
                for opts in d._stops(r0[0], d.tasks[k]):
                    d._add(r0[0], (*opts, ("go_to", r), task), out, pre, r0[1])
    return out


def reference_h(d: Domain, s: SearchState) -> float:
    """Domain.h before its battery-free part was cached."""
    if not s.left:
        return d.h(s)
    work, entry, n_spray, need, images, _ = d._left_info(s.left)
    here = d.climb_s if s.landed else 0.0
    travel = 0.0
    for r, m in entry:
        if r == s.loc and not s.landed:
            continue
        tt = d.flight_s.get((s.loc, r))
        travel += m if tt is None else min(m, tt + here)
    fly = work + travel + d.end_entry_s + (d.climb_s if s.landed else 0.0)
    extra = max(0.0, d.discharge_pct_s * fly - (s.battery - d.inst.base_margin)) / d.inst.recharge
    if n_spray:
        usable = s.loads if s.agent in need else 0
        by_agents = len(need) - (1 if s.loads > 0 and s.agent in need else 0)
        by_loads = math.ceil(max(0, n_spray - usable) / d.tank_capacity)
        extra += max(by_agents, by_loads) * d.inst.refill_s
    if images and not s.clean:
        extra += d.inst.clean_s
    return float(fly + extra)


def states(inst: Instance, limit: int = 300) -> list[SearchState]:
    """States the search meets: breadth first from the start, through every macro."""
    d = Domain(inst)
    seen, todo = [fast.initial_state(inst)], [fast.initial_state(inst)]
    while todo and len(seen) < limit:
        for s2, _, _ in reference_successors(d, todo.pop(0)):
            seen.append(s2)
            todo.append(s2)
    return seen[:limit]


@pytest.mark.parametrize(("seed", "n", "health"), CASES)
def test_successors_and_bound_are_the_plain_ones_to_the_bit(seed: int, n: int, health: float) -> None:
    inst = instance(generated_problem(seed, n, health=health))
    fused, plain = Domain(inst), Domain(inst)
    for s in states(inst):
        assert fused.successors(s) == reference_successors(plain, s)
        h = fused.h(s)
        assert h == reference_h(plain, s) and h == fused.h(s)  # cached or not, the same float


def _sched(seed: int, n: int, health: float) -> tuple[Instance, list[Timed]]:
    p = generated_problem(seed, n, health=health)
    r = solve(p, "fast")
    assert isinstance(r, Plan)
    inst = instance(p)
    return inst, exact_schedule(inst, [(a.name, a.args) for a in r.actions])


def _stock(inst: Instance, sched: list[Timed]) -> tuple[bool, str]:
    m = build(inst)
    res = TimeTriggeredPlanValidator().validate(m.problem, up_plan(m, sched))
    if res.status == ValidationResultStatus.VALID:
        return True, ""
    reason = str(res.reason) if res.reason is not None else "invalid"
    return False, reason + (f": {res.inapplicable_action}" if res.inapplicable_action is not None else "")


@pytest.mark.parametrize(("seed", "n", "health"), CASES)
def test_the_memoised_validator_agrees_with_the_stock_one(seed: int, n: int, health: float) -> None:
    inst, sched = _sched(seed, n, health)
    broken = [
        sched,
        sched[:-1],  # not landed at the end
        [s for s in sched if s.name != "recharge_input"] or sched[1:],  # no refill: no spraying
        [*sched[:1], *sched[2:]],  # an action dropped
    ]
    for seq in broken:
        m = build(inst)
        assert check(m, up_plan(m, seq)) == _stock(inst, seq)
    m = build(inst)
    assert check(m, up_plan(m, sched)) == (True, "")


def test_the_shared_domain_is_not_changed_by_the_problems_built_on_it() -> None:
    first = PDDLWriter(build(instance(generated_problem(1, 3))).problem).get_domain()
    for seed in range(2, 6):
        m = build(instance(generated_problem(seed, 4)))
        m.actions.clear()  # a caller's copy: the next build still has every action
    again = build(instance(generated_problem(1, 3)))
    assert PDDLWriter(again.problem).get_domain() == first
    assert len(again.actions) == 7


def test_the_grounding_cache_stays_bounded(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(validate, "GROUND_CACHE_SIZE", 8)
    validate._ground_cache.clear()
    inst, sched = _sched(2, 5, 0.7)
    m = build(inst)
    assert check(m, up_plan(m, sched)) == (True, "")
    assert 0 < len(validate._ground_cache) <= 8
