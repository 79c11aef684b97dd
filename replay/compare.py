"""Payload comparison for the replay check: exact, or floats within a tolerance.

Exact is the rule in the environment a recording was made in. Elsewhere (another numpy, shapely,
GEOS …) the last bit of a float may differ, so floats compare within a relative tolerance with
an absolute floor for values near zero:

    |recorded - replayed| <= max(rel * max(|recorded|, |replayed|), abs_floor)

while everything discrete stays exact: keys, list lengths (message counts, plan actions, goal
lists), strings (types, statuses, decisions, action names), integers, booleans, and the kind
of every value (an integer never equals a float; a float never equals a string).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

# Floats computed by another release of the same algorithm agree to ~1e-15 relative; 1e-9 leaves
# room for a few hundred steps of accumulated rounding in the simulator, and is still far below
# anything physical in the payloads (1e-9 of a 3 km route is 3 µm, of a latitude 0.1 mm).
DEFAULT_REL = 1e-9
# Values near zero (a velocity component, a heading error) have no meaningful relative error.
DEFAULT_ABS = 1e-9


@dataclass(frozen=True)
class Tolerance:
    """`None` as a Tolerance means exact; this means floats within `rel`, with an `abs_floor`."""

    rel: float = DEFAULT_REL
    abs_floor: float = DEFAULT_ABS

    def close(self, a: float, b: float) -> bool:
        if math.isnan(a) or math.isnan(b):
            return math.isnan(a) and math.isnan(b)
        if math.isinf(a) or math.isinf(b):
            return a == b
        return abs(a - b) <= max(self.rel * max(abs(a), abs(b)), self.abs_floor)


def _same_scalar(a: Any, b: Any, tol: Tolerance | None) -> bool:
    if type(a) is not type(b):  # bool vs int, int vs float: a discrete difference
        return False
    if tol is not None and type(a) is float:
        return tol.close(a, b)
    return bool(a == b)


def first_diff(a: Any, b: Any, tol: Tolerance | None = None, path: str = "$") -> tuple[str, Any, Any] | None:
    """The first place (JSON path, recorded, replayed) where two decoded payloads differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                return (f"{path}.{k}", a.get(k), b.get(k))
            d = first_diff(a[k], b[k], tol, f"{path}.{k}")
            if d:
                return d
        return None
    if isinstance(a, list) and isinstance(b, list):
        for i, (x, y) in enumerate(zip(a, b, strict=False)):
            d = first_diff(x, y, tol, f"{path}[{i}]")
            if d:
                return d
        if len(a) != len(b):
            return (f"{path} (length)", len(a), len(b))
        return None
    return None if _same_scalar(a, b, tol) else (path, a, b)
