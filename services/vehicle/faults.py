"""Fault scenarios: their validation and the schedule the simulator fires.

Reading a scenario file is fault_file.py's (the shell's world): the core gets the parsed
scenario. File format (TOML or JSON, by extension):

    name = "weak battery over the field"
    [[faults]]
    kind = "health_drop"   # health_drop | capacity_loss | wind | gps_noise | telemetry_dropout | motor_out | link_loss
    t = 300.0              # simulated seconds
    health = 0.5

JSON: {"name": ..., "faults": [{"kind": ..., "t": ..., ...}]}.
"""

from __future__ import annotations

from typing import Any

import msgspec
from harpia.schemas.errors import InputError
from harpia.schemas.vehicle import Fault, FaultScenario


def parse_scenario(data: Any, source: str) -> FaultScenario:
    try:
        return msgspec.convert(data, FaultScenario)
    except msgspec.ValidationError as e:
        raise InputError(f"{source}: {e}") from None


def schedule(scenario: FaultScenario) -> list[Fault]:
    """Faults in firing order: by time, ties in file order."""
    return sorted(scenario.faults, key=lambda f: f.t)


def describe(f: Fault) -> str:
    fields = {k: getattr(f, k) for k in f.__struct_fields__ if k != "t"}
    args = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in fields.items())
    return f"{f.__struct_config__.tag} at t={f.t:g} s" + (f" ({args})" if args else "")
