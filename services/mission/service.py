"""Mission manager process: `python -m harpia.services.mission.service [common options]`."""

from __future__ import annotations

from typing import Any, get_args

from harpia.schemas.paths import PlannerName
from harpia.services.mesh.argparsing import ArgParser
from harpia.services.mesh.shell import ServiceContext, ShellDef, serve
from harpia.services.mission.core import make_core

INPUTS = (
    "planning/problem",
    "planning/plan",
    "fault/decision",
    "paths/reply",
    "vehicle/telemetry",
    "vehicle/reply",
    "goals/accepted",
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
