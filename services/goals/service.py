"""Goal manager process: `python -m harpia.services.goals.service [common options]`."""

from __future__ import annotations

from typing import Any

from harpia.schemas.topics import GOALS_REQUEST, MISSION_STATUS, PATHS_REPLY
from harpia.services.goals.core import make_core
from harpia.services.mesh.shell import ServiceContext, ShellDef, serve

INPUTS = (GOALS_REQUEST, PATHS_REPLY, MISSION_STATUS)


def build(ctx: ServiceContext) -> tuple[Any, Any]:
    return make_core(ctx.fmap, ctx.profile)


SHELL = ShellDef(name="goals", inputs=INPUTS, build=build)


def main(argv: list[str] | None = None) -> int:
    return serve(SHELL, argv)


if __name__ == "__main__":
    from harpia.services.mesh.shell import exit_fast

    exit_fast(main())
