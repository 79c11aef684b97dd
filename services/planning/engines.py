"""What the planning core is given to plan with: the engines, as plain callables.

The core and the portfolio call only what they are handed, so that everything with a clock or
a process (the TAMER/Kairos child process and its wall-clock cap) stays in the shell's world
(runtime.py). A test can hand in stand-ins.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from harpia.schemas.planning import PlanningProblem
from harpia.services.planning.fast import FastResult
from harpia.services.planning.problem import Instance


@dataclass(frozen=True)
class External:
    """What a general temporal engine answered: its action sequence with its own durations."""

    status: str  # "solved", "no_plan", "timeout", "error"
    actions: list[tuple[float, str, list[str], float]]  # (start, name, args, duration)
    detail: str = ""


# The domain-specific search: bounded by a count of successors, never by a clock (fast.py).
FastSearch = Callable[[Instance], FastResult | None]


class ExternalEngine(Protocol):
    def __call__(self, problem: PlanningProblem, engine: str, time_cap_s: float, *, fallback: bool = False) -> External:
        """Solve with TAMER or Kairos within time_cap_s of wall time. fallback: the call comes
        after a fast search in the same solve, so a wall-clock adapter gives it only what is
        left of the cap (at least 1 s); the core cannot know that figure itself."""
        ...


@dataclass(frozen=True)
class Engines:
    fast: FastSearch
    external: ExternalEngine


__all__ = ["Engines", "External", "ExternalEngine", "FastSearch"]
