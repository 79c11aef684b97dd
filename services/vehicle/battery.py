"""Battery model: state of charge (% of the real battery), effort-dependent drain, Li-ion voltage.

Drain happens only airborne. The base rate is the profile's `discharge_pct_s` (hover or cruise in
still air at health 1.0) divided by health: health 0.5 halves the endurance (0.042 -> 0.084 %/s).
Effort scales the base rate: airspeed above cruise costs `speed_drag_coeff` x (excess m/s)^2 more,
climbing costs up to `CLIMB_EFFORT` more at the profile's climb speed; flying slower than cruise
costs the same as cruise (a multirotor's hover power is close to its cruise power), so that the
original's constant rate is matched exactly in still air at or below cruise.

The voltage is the open-circuit voltage of `cells` Li-ion cells in series, from a monotonic
per-cell curve (3.0 V empty .. 4.2 V full); `soc_from_voltage` inverts it, so that the voltage an
autopilot reports maps back to a state of charge (the MAVLink bridge uses it).
"""

from __future__ import annotations

from bisect import bisect_left

from harpia.schemas.drone import DroneProfile

CLIMB_EFFORT = 0.25  # +25 % of the base rate while climbing at the profile's climb speed

# Per-cell open-circuit voltage against state of charge (%): a typical Li-ion (NMC) curve.
# Strictly increasing in both columns, so piecewise-linear interpolation inverts exactly.
_SOC = (0.0, 5.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0)
_OCV = (3.00, 3.30, 3.50, 3.60, 3.68, 3.74, 3.79, 3.85, 3.92, 4.00, 4.09, 4.20)
CELL_EMPTY_V = _OCV[0]
CELL_FULL_V = _OCV[-1]


def _interp(x: float, xs: tuple[float, ...], ys: tuple[float, ...]) -> float:
    if x <= xs[0]:
        return ys[0]
    if x >= xs[-1]:
        return ys[-1]
    i = bisect_left(xs, x)
    x0, x1, y0, y1 = xs[i - 1], xs[i], ys[i - 1], ys[i]
    return y0 + (y1 - y0) * (x - x0) / (x1 - x0)


def cell_voltage(soc_pct: float) -> float:
    """Open-circuit voltage of one cell at a state of charge in % (clamped to 0..100)."""
    return _interp(soc_pct, _SOC, _OCV)


def voltage(soc_pct: float, cells: int) -> float:
    return cells * cell_voltage(soc_pct)


def soc_from_voltage(volts: float, cells: int) -> float:
    """The inverse of `voltage`: state of charge in % for a pack voltage (clamped to 0..100)."""
    return _interp(volts / cells, _OCV, _SOC)


def effort(profile: DroneProfile, airspeed_mps: float, climb_mps: float) -> float:
    """Drain multiplier relative to the base rate (1.0 = hover or cruise in still air)."""
    excess = airspeed_mps - profile.cruise_speed_mps
    f = 1.0
    if excess > 0.0:
        f += profile.battery.speed_drag_coeff * excess * excess
    if climb_mps > 0.0:
        f += CLIMB_EFFORT * min(climb_mps / profile.climb_speed_mps, 2.0)
    return f


def base_rate(profile: DroneProfile, health: float) -> float:
    """%/s of the real battery drained airborne at effort 1.0."""
    return float(profile.battery.discharge_pct_s) / health


def drain(profile: DroneProfile, health: float, airspeed_mps: float, climb_mps: float, dt: float) -> float:
    """Percentage points drained over dt seconds airborne."""
    return float(base_rate(profile, health) * effort(profile, airspeed_mps, climb_mps) * dt)
