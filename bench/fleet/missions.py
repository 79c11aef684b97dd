"""The fleet's missions: one per drone, drawn reproducibly from the seed."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from harpia.schemas.errors import InputError

MAPS = ("campus", "farm")


@dataclass(frozen=True)
class DroneMission:
    uav: str
    map: str
    mission: dict[str, Any]  # the mission file's JSON document
    seed: int


def fleet_missions(
    n: int, seed: int, maps: Sequence[str] = MAPS, goals: tuple[int, int] = (2, 4)
) -> list[DroneMission]:
    """N missions, one per drone uav1..uavN, reproducible from `seed`: maps in turn, 2-4
    take_image goals drawn from the regions a full battery can survey (table3.feasible_regions)."""
    from harpia.bench.table3 import feasible_regions
    from harpia.schemas.geo import resolve_map

    if n < 1:
        raise InputError(f"--drones {n}: must be at least 1")
    if not maps:
        raise InputError("--maps: no map given")
    regions = {m: feasible_regions(m) for m in dict.fromkeys(maps)}
    out = []
    for i in range(n):
        m = maps[i % len(maps)]
        if len(regions[m]) < goals[0]:
            raise InputError(f"map {m}: only {len(regions[m])} regions a full battery can survey")
        rng = np.random.default_rng([seed, i])
        k = min(int(rng.integers(goals[0], goals[1] + 1)), len(regions[m]))
        picked = sorted(rng.choice(regions[m], size=k, replace=False).tolist())
        bases = sorted(resolve_map(m).bases)
        start = bases[int(rng.integers(len(bases)))]
        uav = f"uav{i + 1}"
        doc = {
            "name": f"fleet-{uav}-{m}-g{k}-s{seed}",
            "start": start,
            "end": start,
            "goals": [{"action": "take_image", "region": r} for r in picked],
        }
        out.append(DroneMission(uav=uav, map=m, mission=doc, seed=seed + i))
    return out
