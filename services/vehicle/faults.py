"""Fault scenarios: loading (TOML or JSON, by extension) and the schedule the simulator fires.

File format (TOML):

    name = "weak battery over the field"
    [[faults]]
    kind = "health_drop"   # health_drop | capacity_loss | wind | gps_noise | telemetry_dropout | motor_out | link_loss
    t = 300.0              # simulated seconds
    health = 0.5

JSON: {"name": ..., "faults": [{"kind": ..., "t": ..., ...}]}.
"""

from __future__ import annotations

import os
import tomllib
from typing import Any

import msgspec
from harpia.schemas.errors import InputError
from harpia.schemas.vehicle import Fault, FaultScenario

MAX_BYTES = 1_000_000


def parse_scenario(data: Any, source: str) -> FaultScenario:
    try:
        return msgspec.convert(data, FaultScenario)
    except msgspec.ValidationError as e:
        raise InputError(f"{source}: {e}") from None


def load_scenario(path: str | os.PathLike[str] | None) -> FaultScenario:
    """A scenario from a file; None gives the empty scenario."""
    if path is None:
        return FaultScenario()
    p = os.fspath(path)
    if not os.path.isfile(p):
        raise InputError(f"{p}: no such file" if not os.path.exists(p) else f"{p}: not a regular file")
    with open(p, "rb") as f:
        raw = f.read(MAX_BYTES + 1)
    if len(raw) > MAX_BYTES:
        raise InputError(f"{p}: file too large for a fault scenario")
    try:
        text = raw.decode("utf-8")
        data: Any
        if p.endswith(".toml"):
            data = tomllib.loads(text)
        else:
            from harpia.schemas.geo import parse_json

            data = parse_json(text, p)
    except UnicodeDecodeError:
        raise InputError(f"{p}: not UTF-8 text") from None
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"{p}: invalid TOML: {e}") from None
    return parse_scenario(data, p)


def schedule(scenario: FaultScenario) -> list[Fault]:
    """Faults in firing order: by time, ties in file order."""
    return sorted(scenario.faults, key=lambda f: f.t)


def describe(f: Fault) -> str:
    fields = {k: getattr(f, k) for k in f.__struct_fields__ if k != "t"}
    args = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in fields.items())
    return f"{f.__struct_config__.tag} at t={f.t:g} s" + (f" ({args})" if args else "")
