"""Goal manager process: `python -m harpia.services.goals.service [common options]`."""

from __future__ import annotations

from typing import Any

from harpia.services.goals.core import make_core
from harpia.services.mesh.shell import ServiceContext, serve

INPUTS = ["goals/request", "paths/reply", "mission/status"]


def build(ctx: ServiceContext) -> tuple[Any, Any]:
    return make_core(ctx.fmap, ctx.profile)


def main(argv: list[str] | None = None) -> int:
    return serve("goals", INPUTS, build, argv)


if __name__ == "__main__":
    from harpia.services.mesh.shell import exit_fast

    exit_fast(main())
