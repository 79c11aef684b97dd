"""One interface over every engine: a PlanningProblem in, a validated Plan or a PlanFailure out.

auto = the fast engine, falling back to TAMER when the fast engine finds nothing in its macro
space or its plan does not validate. Infeasibility is found before any search (feasibility.py).
Every plan, whatever its engine, is re-timed with the model's exact durations and accepted
only if unified-planning's validator accepts it.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Literal

from harpia.schemas.errors import InputError
from harpia.schemas.goals import Goal
from harpia.schemas.planning import Plan, PlanFailure, PlanningProblem
from harpia.services.planning import fast, tamer
from harpia.services.planning.feasibility import infeasible_reason, infeasible_tasks
from harpia.services.planning.model import build
from harpia.services.planning.problem import Instance, Task, instance
from harpia.services.planning.validate import (
    Timed,
    check,
    exact_schedule,
    makespan,
    plan_actions,
    up_plan,
)

ENGINES = ("auto", "fast", "tamer", "kairos")
# Kairos and LPG round durations: agree within this many seconds, then re-time exactly.
EXTERNAL_TOLERANCE_S = 0.01


def plan_id_of(problem_id: str) -> str:
    return f"{problem_id}/plan"


def _accept(
    inst: Instance, seq: Sequence[tuple[str, Sequence[str]]], engine_s: Sequence[float], tol: float
) -> tuple[list[Timed], float, str]:
    """(schedule, makespan, '') when valid, else ([], 0, reason)."""
    sched = exact_schedule(inst, seq)
    if not all(abs(d - float(s.duration)) <= tol for d, s in zip(engine_s, sched, strict=True)):
        return [], 0.0, "engine durations disagree with the model"
    model = build(inst)
    ok, reason = check(model, up_plan(model, sched))
    if not ok:
        return [], 0.0, reason
    return list(sched), makespan(sched), ""


def _plan(
    p: PlanningProblem,
    inst: Instance,
    seq: Sequence[tuple[str, Sequence[str]]],
    engine_s: Sequence[float],
    planner: str,
    tol: float,
    t0: float,
) -> Plan | PlanFailure:
    sched, span, why = _accept(inst, seq, engine_s, tol)
    wall = time.perf_counter() - t0
    if why:
        return PlanFailure(
            problem_id=p.problem_id,
            kind="error",
            reason=f"{planner} plan rejected by the validator: {why}",
            planner=planner,
            wall_plan_time_s=wall,
        )
    return Plan(
        plan_id=plan_id_of(p.problem_id),
        problem_id=p.problem_id,
        actions=plan_actions(sched),
        makespan_s=span,
        planner=planner,
        validated=True,
        wall_plan_time_s=wall,
    )


def _external(p: PlanningProblem, inst: Instance, engine: str, cap: float, t0: float) -> Plan | PlanFailure:
    ext = tamer.run(p, engine, cap)
    if ext.status != "solved":
        kind: Literal["timeout", "no_plan", "error"] = (
            "timeout" if ext.status == "timeout" else ("no_plan" if ext.status == "no_plan" else "error")
        )
        return PlanFailure(
            problem_id=p.problem_id,
            kind=kind,
            reason=f"{engine}: {ext.detail or ext.status}",
            planner=engine,
            wall_plan_time_s=time.perf_counter() - t0,
        )
    seq = [(a[1], a[2]) for a in ext.actions]
    return _plan(p, inst, seq, [a[3] for a in ext.actions], engine, EXTERNAL_TOLERANCE_S, t0)


def task_goal(t: Task) -> Goal:
    """A task of the reduced instance as the operator's goal it came from."""
    if t.kind == "take_image":
        return Goal(action="take_image", region=t.region)
    return Goal(action="pulverize", region=t.region, agent=t.agent)


def solve(problem: PlanningProblem, engine: str = "auto", time_cap_s: float = 30.0) -> Plan | PlanFailure:
    """A validated plan for the goals left, from problem.state to landed at mission.end."""
    t0 = time.perf_counter()
    pid = problem.problem_id
    if engine not in ENGINES:
        return PlanFailure(problem_id=pid, kind="invalid_input", reason=f"unknown engine {engine!r}")
    try:
        inst = instance(problem)
    except InputError as e:
        return PlanFailure(problem_id=pid, kind="invalid_input", reason=str(e))
    why = infeasible_reason(inst)
    if why:
        return PlanFailure(
            problem_id=pid,
            kind="infeasible",
            reason=why,
            planner="feasibility",
            goals=[task_goal(t) for t in infeasible_tasks(inst)],
            wall_plan_time_s=time.perf_counter() - t0,
        )
    if engine in ("tamer", "kairos"):
        return _external(problem, inst, engine, time_cap_s, t0)
    res = fast.solve(inst)
    if res is not None:
        seq = [(s.name, s.args) for s in res.steps]
        out = _plan(problem, inst, seq, [s.duration_s for s in res.steps], "fast", 1e-3, t0)
        if isinstance(out, Plan) or engine == "fast":
            return out
    elif engine == "fast":
        return PlanFailure(
            problem_id=pid,
            kind="no_plan",
            reason="fast: no plan within its search space",
            planner="fast",
            wall_plan_time_s=time.perf_counter() - t0,
        )
    left = time_cap_s - (time.perf_counter() - t0)
    out = _external(problem, inst, "tamer", max(1.0, left), t0)
    return out


__all__ = ["ENGINES", "plan_id_of", "solve"]
