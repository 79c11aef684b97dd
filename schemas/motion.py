"""How the drone moves along a route, as both the vehicle and the planners must assume it.

The vehicle (services/vehicle/dynamics.py) follows a reference point that accelerates at
REFERENCE_ACCEL_FRACTION of the profile's maximum acceleration (the rest is the margin its
tracking needs against wind) and passes a corner no faster than keeps the instant change of
velocity below CORNER_DV: a near stop at a lawnmower's right angles. The coverage planner's
time model (services/paths/kinematics.py) uses the same two rules, so that a pattern's planned
duration is the one flown. Each FlyRoute also ends at rest: the mission flies long routes in
pieces of about PIECE_M (services/mission/legs.py), each ending with a stop.
"""

from __future__ import annotations

import math

CORNER_DV = 0.1  # m/s: the largest instant change of the reference's velocity at a corner
REFERENCE_ACCEL_FRACTION = 0.5
PIECE_M = 400.0  # ~2 min at the original's 3.5 m/s: ~5 % battery at health 1, ~10 % at 0.5


def corner_speed(speed_in: float, speed_out: float, cos_turn: float) -> float:
    """The fastest the reference passes a vertex whose heading changes by acos(cos_turn)."""
    half = math.sin(math.acos(max(-1.0, min(1.0, cos_turn))) / 2.0)
    turn = CORNER_DV / (2.0 * half) if half > 1e-9 else math.inf
    return min(speed_in, speed_out, turn)


def pieces(length_m: float) -> int:
    """How many pieces the mission flies a route of this length in (legs.split_route's rule)."""
    if length_m <= 1.5 * PIECE_M:
        return 1
    return math.ceil(length_m / PIECE_M)


def stop_s(speed: float, accel: float) -> float:
    """The seconds a full stop and restart cost beyond flying through at `speed`."""
    return speed / accel
