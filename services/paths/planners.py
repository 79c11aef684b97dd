"""The registry of route planners: name -> `plan(cmodel, origin_xy, dest_xy, rng) -> Route | NoRoute`.

Planner modules are imported when first asked for, so that a query for the visibility graph
does not pay for the others.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any, get_args

import numpy as np
from harpia.schemas.errors import InputError
from harpia.schemas.paths import PlannerName
from harpia.schemas.routing.collision import CollisionModel
from harpia.schemas.routing.route import XY, RouteResult

PlanFn = Callable[..., RouteResult]
MODULES = {
    "visgraph": "harpia.schemas.routing.visgraph",
    "rrt": "harpia.services.paths.rrt",
    "hga": "harpia.services.paths.hga",
    "pfp": "harpia.services.paths.pfp",
}
# The concrete planners: the schema's names but "auto" (the selector picks one of these).
NAMES = tuple(n for n in get_args(PlannerName) if n != "auto")


def available() -> list[str]:
    out = []
    for name in NAMES:
        try:
            get(name)
        except InputError:
            continue
        out.append(name)
    return out


def get(name: str) -> PlanFn:
    mod = MODULES.get(name)
    if mod is None:
        raise InputError(f"planner {name!r}: unknown (expected one of {', '.join(NAMES)} or auto)")
    try:
        m = importlib.import_module(mod)
    except ModuleNotFoundError:
        raise InputError(f"planner {name!r}: not available in this build") from None
    fn: PlanFn = m.plan
    return fn


def run(
    name: str, cmodel: CollisionModel, origin_xy: XY, dest_xy: XY, rng: np.random.Generator, **options: Any
) -> RouteResult:
    return get(name)(cmodel, origin_xy, dest_xy, rng, **options)
