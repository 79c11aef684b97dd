"""`python -m harpia.services.paths.service [common options]`: the paths service on the mesh.

Answers `paths/request` (route, coverage and distance-table requests) on `paths/reply`.
"""

from __future__ import annotations

import time
from typing import Any

import msgspec
from harpia.schemas.paths import DistanceReply, RouteReply
from harpia.schemas.topics import PATHS_REQUEST
from harpia.services.mesh.runner import Out, StepFn
from harpia.services.mesh.shell import ServiceContext, ShellDef, serve
from harpia.services.paths.core import PathsState, make_core
from harpia.services.paths.selector_file import load_selector


def build(ctx: ServiceContext) -> tuple[StepFn[Any], Any]:
    # The selector model is read now, at start-up, so the core never reads a file.
    core_step, state = make_core(ctx.fmap, ctx.profile, ctx.seed, selector=load_selector())

    def timed(st: PathsState, topic_name: str, msg: Any, now: float) -> tuple[PathsState, Out]:
        # wall_time_s (excluded from replay comparison) is the step's wall time, read out here.
        t0 = time.perf_counter()
        st, out = core_step(st, topic_name, msg, now)
        wall = time.perf_counter() - t0
        return st, [
            (n, msgspec.structs.replace(m, wall_time_s=wall) if isinstance(m, RouteReply | DistanceReply) else m)
            for n, m in out
        ]

    return timed, state


SHELL = ShellDef(name="paths", inputs=(PATHS_REQUEST,), build=build)


def main(argv: list[str] | None = None) -> int:
    return serve(SHELL, argv)


if __name__ == "__main__":
    from harpia.services.mesh.shell import exit_fast

    exit_fast(main())
