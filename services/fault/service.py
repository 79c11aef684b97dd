"""Fault detection's shell: `python -m harpia.services.fault.service [common options]`.

Subscribes to vehicle/telemetry and fault/query, publishes fault/decision. The core is pure; the
shell only times each decision (wall_decision_time_s, excluded from replay comparison).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import msgspec
from harpia.schemas.topics import FAULT_DECISION, FAULT_QUERY, VEHICLE_TELEMETRY
from harpia.services.fault.core import FaultParams, FaultState, make_core
from harpia.services.fault.estimator import EstimatorParams
from harpia.services.mesh.runner import Out, StepFn
from harpia.services.mesh.shell import ServiceContext, ShellDef, serve

INPUTS = (VEHICLE_TELEMETRY, FAULT_QUERY)


def build(ctx: ServiceContext) -> tuple[StepFn[Any], Any]:
    # The estimator's prior is the profile's rate: what the drone should use at health 1.0.
    params = FaultParams(estimator=EstimatorParams(nominal_rate=ctx.profile.battery.discharge_pct_s))
    core_step, state = make_core(params)

    def timed(st: FaultState, topic_name: str, msg: Any, now: float) -> tuple[FaultState, Out]:
        t0 = time.perf_counter()
        st, out = core_step(st, topic_name, msg, now)
        if any(name == FAULT_DECISION for name, _ in out):
            wall = (time.perf_counter() - t0) / sum(1 for name, _ in out if name == FAULT_DECISION)
            out = [
                (n, msgspec.structs.replace(m, wall_decision_time_s=wall) if n == FAULT_DECISION else m) for n, m in out
            ]
        return st, out

    return timed, state


SHELL = ShellDef(name="fault", inputs=INPUTS, build=build)


def main(argv: Sequence[str] | None = None) -> int:
    return serve(SHELL, argv)


if __name__ == "__main__":
    from harpia.services.mesh.shell import exit_fast

    exit_fast(main())
