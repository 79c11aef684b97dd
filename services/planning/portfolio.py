"""One interface over every engine: a PlanningProblem in, a validated Plan or a PlanFailure out.

auto = the fast engine, falling back to TAMER when the fast engine finds nothing in its macro
space or its plan does not validate. Infeasibility is found before any search (feasibility.py).
Every plan, whatever its engine, is re-timed with the model's exact durations and accepted
only if unified-planning's validator accepts it.

The engines are given (engines.py), and nothing here reads a clock: a reply's
wall_plan_time_s is left at 0 for the caller to measure around solve() (runtime.py).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal, get_args

from harpia.schemas.base import EngineName
from harpia.schemas.errors import InputError
from harpia.schemas.goals import Goal
from harpia.schemas.planning import Plan, PlanFailure, PlanningProblem
from harpia.services.planning.engines import Engines
from harpia.services.planning.feasibility import infeasible_reason, infeasible_tasks
from harpia.services.planning.model import build
from harpia.services.planning.problem import Instance, Task, goal_task, instance
from harpia.services.planning.validate import (
    Timed,
    check,
    exact_schedule,
    makespan,
    plan_actions,
    up_plan,
)

ENGINES: tuple[EngineName, ...] = get_args(EngineName)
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
) -> Plan | PlanFailure:
    sched, span, why = _accept(inst, seq, engine_s, tol)
    if why:
        return PlanFailure(
            problem_id=p.problem_id,
            kind="error",
            reason=f"{planner} plan rejected by the validator: {why}",
            planner=planner,
        )
    return Plan(
        plan_id=plan_id_of(p.problem_id),
        problem_id=p.problem_id,
        actions=plan_actions(sched),
        makespan_s=span,
        planner=planner,
        validated=True,
        chunks=list(inst.chunks),
    )


def _external(
    p: PlanningProblem, inst: Instance, engines: Engines, engine: str, cap: float, fallback: bool
) -> Plan | PlanFailure:
    ext = engines.external(p, engine, cap, fallback=fallback)
    if ext.status != "solved":
        kind: Literal["timeout", "no_plan", "error"] = (
            "timeout" if ext.status == "timeout" else ("no_plan" if ext.status == "no_plan" else "error")
        )
        return PlanFailure(
            problem_id=p.problem_id,
            kind=kind,
            reason=f"{engine}: {ext.detail or ext.status}",
            planner=engine,
        )
    seq = [(a[1], a[2]) for a in ext.actions]
    return _plan(p, inst, seq, [a[3] for a in ext.actions], engine, EXTERNAL_TOLERANCE_S)


def task_goal(t: Task, inst: Instance) -> Goal:
    """A task of the reduced instance (or a sortie of one) as the operator's goal it came from."""
    g = t.goal
    for goal in inst.problem.mission.goals:
        if goal_task(goal, inst.problem.profile) == g:
            return goal
    if g.kind == "take_image":
        return Goal(action="take_image", region=g.region)
    return Goal(action="pulverize", region=g.region, agent=g.agent)


def solve(
    problem: PlanningProblem, engines: Engines, engine: str = "auto", time_cap_s: float = 30.0
) -> Plan | PlanFailure:
    """A validated plan for the goals left, from problem.state to landed at mission.end.

    The fast search keeps to its successor budget, so whether auto falls back to TAMER is the
    same on every run of a problem; TAMER's own answer is not (its cap is wall time, kept by
    the engine adapter, outside this function)."""
    pid = problem.problem_id
    if engine not in ENGINES:
        return PlanFailure(problem_id=pid, kind="invalid_input", reason=f"unknown engine {engine!r}")
    try:
        inst = instance(problem)
    except InputError as e:
        return PlanFailure(problem_id=pid, kind="invalid_input", reason=str(e))
    why = infeasible_reason(inst)
    if why:
        bad = infeasible_tasks(inst)
        return PlanFailure(
            problem_id=pid,
            kind="infeasible",
            reason=why,
            planner="feasibility",
            goals=[task_goal(t, inst) for t, _ in bad],
            reasons=[why for _, why in bad],
        )
    if engine in ("tamer", "kairos"):
        return _external(problem, inst, engines, engine, time_cap_s, fallback=False)
    res = engines.fast(inst)
    if res is not None:
        seq = [(s.name, s.args) for s in res.steps]
        out = _plan(problem, inst, seq, [s.duration_s for s in res.steps], "fast", 1e-3)
        if isinstance(out, Plan) or engine == "fast":
            return out
    elif engine == "fast":
        return PlanFailure(
            problem_id=pid,
            kind="no_plan",
            reason="fast: no plan within its search space",
            planner="fast",
        )
    return _external(problem, inst, engines, "tamer", time_cap_s, fallback=True)


__all__ = ["ENGINES", "plan_id_of", "solve"]
