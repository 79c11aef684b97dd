"""The paper's Table 2: chance of finishing the next action without replanning, by battery %.

The original looked this up with strict inequalities on both sides, so 5, 15, 30, 60, 80 and 100 %
(and anything below 5 %) fell through to 0. Here the bands are half-open [lo, hi) and the last
one is closed, so every value in [0, 100] has exactly one band.
"""

from __future__ import annotations

from harpia.schemas.errors import InputError

# (lower bound inclusive, probability); the band runs to the next lower bound.
BANDS: tuple[tuple[float, float], ...] = (
    (0.0, 0.0),
    (5.0, 0.20),
    (15.0, 0.50),
    (30.0, 0.75),
    (60.0, 0.85),
    (80.0, 0.95),
)
LABELS: tuple[str, ...] = ("0-5", "5-15", "15-30", "30-60", "60-80", "80-100")


def band(pct: float) -> int:
    """Index into BANDS of a battery percentage in [0, 100]."""
    if not 0.0 <= pct <= 100.0:  # also rejects NaN
        raise InputError(f"battery_pct {pct}: must be in [0, 100]")
    i = 0
    for j, (lo, _) in enumerate(BANDS):
        if pct >= lo:
            i = j
    return i


def table2(pct: float) -> float:
    """P(next action completes without replanning | battery available = pct)."""
    return BANDS[band(pct)][1]
