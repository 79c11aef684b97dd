"""`python -m harpia.services.planning.service [common options] [--time-cap S] [--engine E]`.

Subscribes to planning/problem and publishes a Plan or a PlanFailure on planning/plan.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from harpia.schemas.topics import PLANNING_PROBLEM
from harpia.services.mesh.argparsing import ArgParser
from harpia.services.mesh.runner import StepFn
from harpia.services.mesh.shell import ServiceContext, ShellDef, serve
from harpia.services.planning.core import make_core
from harpia.services.planning.portfolio import ENGINES
from harpia.services.planning.runtime import WallClock, live_engines, timed


def add_arguments(ap: ArgParser) -> None:
    ap.add_argument("--time-cap", type=float, default=30.0, help="hard cap per plan for TAMER/Kairos (s)")
    ap.add_argument("--engine", choices=["", *ENGINES], default="", help="force one engine (default: the problem's)")


def warm_up() -> None:
    """One small plan, fast engine and validator, before the service shows as live: the first
    use of UP's expression manager, the shared domain (model.py) and the validator's code then
    happens here and not inside the first mission's plan. Every cache this fills is a pure memo
    (same plans whether warmed or not); the core's state is not touched."""
    from harpia.schemas.planning import Plan
    from harpia.services.planning.runtime import solve
    from harpia.services.planning.warmup import warmup_problem

    # The fixed problem has a validated plan; anything else is a bug to see at start-up.
    got = solve(warmup_problem(), "fast")
    if not isinstance(got, Plan):
        raise RuntimeError(f"planning warm-up found no plan: {got}")


def build(ctx: ServiceContext) -> tuple[StepFn[Any], Any]:
    # One clock for the engines' wall cap and for wall_plan_time_s: both count from the step.
    clock = WallClock()
    step, state = make_core(live_engines(clock), time_cap_s=float(ctx.args.time_cap), engine=str(ctx.args.engine))
    warm_up()
    return timed(step, clock), state


SHELL = ShellDef(name="planning", inputs=(PLANNING_PROBLEM,), build=build, add_arguments=add_arguments)


def main(argv: Sequence[str] | None = None) -> int:
    return serve(SHELL, argv)


if __name__ == "__main__":
    from harpia.services.mesh.shell import exit_fast

    exit_fast(main())
