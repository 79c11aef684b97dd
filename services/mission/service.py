"""Mission manager process: `python -m harpia.services.mission.service [common options]`."""

from __future__ import annotations

from typing import Any, get_args

from harpia.schemas.paths import PlannerName
from harpia.schemas.topics import (
    FAULT_DECISION,
    GOALS_ACCEPTED,
    PATHS_REPLY,
    PLANNING_PLAN,
    PLANNING_PROBLEM,
    VEHICLE_REPLY,
    VEHICLE_TELEMETRY,
)
from harpia.services.mesh.argparsing import ArgParser
from harpia.services.mesh.shell import ServiceContext, ShellDef, serve
from harpia.services.mission.core import make_core

INPUTS = (
    PLANNING_PROBLEM,
    PLANNING_PLAN,
    FAULT_DECISION,
    PATHS_REPLY,
    VEHICLE_TELEMETRY,
    VEHICLE_REPLY,
    GOALS_ACCEPTED,
)


def add_arguments(ap: ArgParser) -> None:
    ap.add_argument(
        "--path-planner",
        choices=get_args(PlannerName),
        default="auto",
        help="planner asked for every route (auto: the KNN selector)",
    )


def build(ctx: ServiceContext) -> tuple[Any, Any]:
    return make_core(ctx.fmap, ctx.profile, ctx.args.path_planner)


SHELL = ShellDef(name="mission", inputs=INPUTS, build=build, add_arguments=add_arguments)


def main(argv: list[str] | None = None) -> int:
    return serve(SHELL, argv)


if __name__ == "__main__":
    from harpia.services.mesh.shell import exit_fast

    exit_fast(main())
