"""The planning engines as the shell runs them, and the wall clock the core does not read.

The core is handed `live_engines(clock)`: the fast search and the TAMER/Kairos child process
(tamer.py). The shell times each step and writes the figure into wall_plan_time_s (`timed`);
`solve` does the same for one problem outside the mesh (`harpia plan`, the benchmarks).

Budgets. The fast search counts successors (fast.py), so it gives the same plan on every run,
and whether `auto` falls back to TAMER is decided the same way on replay. TAMER has no budget
of its own and ignores timeouts: its cap is wall time, kept by killing its child process, so
whether it answers within the cap depends on the machine's load. Kairos is given a wall-clock
timeout too, and its anytime plan depends on how far it got in that time.
"""

from __future__ import annotations

import time
from typing import TypeVar

import msgspec
from harpia.schemas.planning import Plan, PlanFailure, PlanningProblem
from harpia.services.mesh.runner import Out, StepFn
from harpia.services.planning import fast, portfolio, tamer
from harpia.services.planning.engines import Engines, External

S = TypeVar("S")
# A fallback to TAMER is given at least this long, whatever the fast search took.
MIN_FALLBACK_S = 1.0


class WallClock:
    """When the solve in progress started: the external engines' cap counts from there."""

    def __init__(self) -> None:
        self.t0 = time.perf_counter()

    def start(self) -> None:
        self.t0 = time.perf_counter()

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0


def live_engines(clock: WallClock) -> Engines:
    def external(problem: PlanningProblem, engine: str, time_cap_s: float, *, fallback: bool = False) -> External:
        # TAMER ignores timeouts, so its hard cap is wall time: tamer.run kills the child at it.
        # That cap lives here, in the shell's world, and never inside the core; a fallback gets
        # what the fast search left of the solve's cap.
        cap = max(MIN_FALLBACK_S, time_cap_s - clock.elapsed()) if fallback else time_cap_s
        return tamer.run(problem, engine, cap)

    return Engines(fast=fast.solve, external=external)


def _with_wall(msg: msgspec.Struct, wall: float) -> msgspec.Struct:
    if isinstance(msg, Plan | PlanFailure):
        stamped: msgspec.Struct = msgspec.structs.replace(msg, wall_plan_time_s=wall)
        return stamped
    return msg


def timed(step: StepFn[S], clock: WallClock) -> StepFn[S]:
    """The core's step, its plans stamped with the wall time the step took."""

    def wrapped(state: S, topic_name: str, msg: object, now: float) -> tuple[S, Out]:
        clock.start()
        state, out = step(state, topic_name, msg, now)
        wall = clock.elapsed()
        return state, [(name, _with_wall(m, wall)) for name, m in out]

    return wrapped


def solve(problem: PlanningProblem, engine: str = "auto", time_cap_s: float = 30.0) -> Plan | PlanFailure:
    """portfolio.solve with the live engines, wall_plan_time_s measured around it."""
    clock = WallClock()
    reply = portfolio.solve(problem, live_engines(clock), engine, time_cap_s)
    return msgspec.structs.replace(reply, wall_plan_time_s=clock.elapsed())


__all__ = ["WallClock", "live_engines", "solve", "timed"]
