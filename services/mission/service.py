"""Mission manager process: `python -m harpia.services.mission.service [common options]`."""

from __future__ import annotations

import sys
from typing import Any

from harpia.services.mesh.shell import ServiceContext, serve
from harpia.services.mission.core import make_core

INPUTS = [
    "planning/problem",
    "planning/plan",
    "fault/decision",
    "paths/reply",
    "vehicle/telemetry",
    "vehicle/reply",
    "goals/accepted",
]


def build(ctx: ServiceContext) -> tuple[Any, Any]:
    return make_core(ctx.fmap, ctx.profile)


def main(argv: list[str] | None = None) -> int:
    return serve("mission", INPUTS, build, argv)


if __name__ == "__main__":
    sys.exit(main())
