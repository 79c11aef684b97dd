"""Reading a fault scenario file (TOML or JSON, by extension; format in faults.py).

The vehicle core never opens a file: its shell (and `harpia sim`) read the scenario here and
hand the parsed FaultScenario to the core.
"""

from __future__ import annotations

import os
import tomllib
from typing import Any

from harpia.schemas.errors import InputError
from harpia.schemas.vehicle import FaultScenario
from harpia.services.vehicle.faults import parse_scenario

# A scenario is a few lines; anything this large is the wrong file.
MAX_BYTES = 1_000_000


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


__all__ = ["MAX_BYTES", "load_scenario"]
