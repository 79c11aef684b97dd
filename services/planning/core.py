"""The planning service's pure core: a PlanningProblem in, a Plan or a PlanFailure out.

It remembers the previous plan's action sequence: a replan that yields the same sequence is
published with same_as_previous=True (the mission manager stops after two of those instead of
looping). Ids derive from problem_id. The engines are handed to make_core (engines.py); the
wall-clock figure Plan.wall_plan_time_s is the shell's to measure around step (left at 0 here).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import msgspec
from harpia.schemas.planning import Plan, PlanFailure, PlanningProblem
from harpia.schemas.topics import PLANNING_PLAN, PLANNING_PROBLEM
from harpia.services.mesh.runner import Out, StepFn
from harpia.services.planning.engines import Engines
from harpia.services.planning.portfolio import solve


@dataclass(frozen=True)
class PlanningState:
    time_cap_s: float = 30.0
    engine: str = ""  # "" = each problem's own engine field
    previous: tuple[tuple[str, tuple[str, ...]], ...] | None = None
    plans: int = 0
    failures: int = 0


def signature(plan: Plan) -> tuple[tuple[str, tuple[str, ...]], ...]:
    return tuple((a.name, tuple(a.args)) for a in plan.actions)


def step(engines: Engines, state: PlanningState, topic_name: str, msg: object, now: float) -> tuple[PlanningState, Out]:
    if topic_name != PLANNING_PROBLEM or not isinstance(msg, PlanningProblem):
        return state, []
    reply = solve(msg, engines, state.engine or msg.engine, state.time_cap_s)
    if isinstance(reply, PlanFailure):
        out = msgspec.structs.replace(reply, uav=msg.uav, t=now)
        return replace(state, failures=state.failures + 1), [(PLANNING_PLAN, out)]
    sig = signature(reply)
    plan = msgspec.structs.replace(reply, uav=msg.uav, t=now, same_as_previous=sig == state.previous)
    return replace(state, previous=sig, plans=state.plans + 1), [(PLANNING_PLAN, plan)]


def make_core(
    engines: Engines, time_cap_s: float = 30.0, engine: str = ""
) -> tuple[StepFn[PlanningState], PlanningState]:
    """(step, initial state); engine forces one engine for every problem ("" = the problem's)."""

    def bound(state: PlanningState, topic_name: str, msg: object, now: float) -> tuple[PlanningState, Out]:
        return step(engines, state, topic_name, msg, now)

    return bound, PlanningState(time_cap_s=time_cap_s, engine=engine)
