"""`python -m harpia.services.paths.service [common options]`: the paths service on the mesh.

Answers `paths/request` (route, coverage and distance-table requests) on `paths/reply`.
"""

from __future__ import annotations

from typing import Any

from harpia.services.mesh.runner import StepFn
from harpia.services.mesh.shell import ServiceContext, serve
from harpia.services.paths.core import make_core


def build(ctx: ServiceContext) -> tuple[StepFn[Any], Any]:
    step, state = make_core(ctx.fmap, ctx.profile, ctx.seed)
    return step, state


def main(argv: list[str] | None = None) -> int:
    return int(serve(name="paths", inputs=["paths/request"], build=build, argv=argv))


if __name__ == "__main__":
    from harpia.services.mesh.shell import exit_fast

    exit_fast(main())
