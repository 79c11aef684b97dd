"""The environment a recording was made in: what `harpia replay --check` compares first.

A recording's payloads carry floats computed by numpy, shapely/GEOS, scipy, scikit-learn, pgmpy,
networkx and the task planners; a new release of any of them may change the last bit of a
result. The recorder stores this record as MCAP metadata `environment`, and the replay checker
compares floats exactly only when the replaying environment is the same.
"""

from __future__ import annotations

import platform
import sys
from importlib.metadata import PackageNotFoundError, version

RECORD = "environment"
# Distributions whose numerics reach the payloads (plus the project and its message codec).
PACKAGES: tuple[str, ...] = (
    "harpia",
    "numpy",
    "shapely",
    "scipy",
    "scikit-learn",
    "pgmpy",
    "pandas",
    "networkx",
    "unified-planning",
    "up-tamer",
    "up-kairos",
    "msgspec",
)
# Written for a reader, not compared: the kernel release differs between identical machines.
INFORMATIONAL = frozenset({"platform"})


def _version(dist: str) -> str:
    try:
        return version(dist)
    except PackageNotFoundError:
        return "absent"


def _geos() -> str:
    try:
        import shapely
    except ImportError:
        return "absent"
    return str(shapely.geos_version_string)


def _numpy_cpu() -> str:
    """The CPU features numpy dispatches to: its SIMD loops may round differently per feature set."""
    try:
        from numpy._core._multiarray_umath import __cpu_features__ as feats
    except ImportError:  # numpy 1.x keeps it in numpy.core
        try:
            from numpy.core._multiarray_umath import __cpu_features__ as feats  # type: ignore[no-redef]
        except ImportError:
            return "unknown"
    return " ".join(sorted(k for k, on in feats.items() if on))


def environment() -> dict[str, str]:
    """This process's environment record (strings only, as MCAP metadata wants)."""
    env = {
        "python": platform.python_version(),
        "implementation": sys.implementation.name,
        "system": platform.system(),
        "machine": platform.machine(),
        "platform": platform.platform(),
        "geos": _geos(),
        "numpy_cpu": _numpy_cpu(),
    }
    env.update({dist: _version(dist) for dist in PACKAGES})
    return env


def differences(recorded: dict[str, str], here: dict[str, str]) -> list[str]:
    """One line per compared key whose value differs ('numpy: recorded 2.4.6, here 2.2.6')."""
    lines = []
    for key in sorted((set(recorded) | set(here)) - INFORMATIONAL):
        a, b = recorded.get(key, "(not recorded)"), here.get(key, "(unknown here)")
        if a != b:
            lines.append(f"{key}: recorded {a}, here {b}")
    return lines
