"""Flight time of a polyline for a drone with a cruise speed and a maximum acceleration.

The model (smooth, documented in docs/bench/coverage-analysis.md): the drone flies each segment
at `speed` with a trapezoidal (or, on a short segment, triangular) speed profile at `accel`, and
passes each vertex no faster than the vehicle's reference does (schemas/motion.py: the change of
velocity at a corner stays below a tenth of a m/s, so a lawnmower's right angles are near stops),
with `accel` the reference's acceleration (REFERENCE_ACCEL_FRACTION of the profile's maximum).
Each speed limit is then made reachable from its neighbours (a forward and a backward pass,
`u' <= sqrt(u^2 + 2 accel L)`), and each segment's time is the exact time of its profile.

The two ends are flown at cruise speed: a pattern's entry and exit join the approach and return
legs, whose own acceleration is the caller's business, so a pattern's turn time counts only its
own corners (a straight line costs nothing beyond length / speed).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from harpia.schemas import motion
from harpia.schemas.routing.route import XY

_SAME_POINT_M = 1e-9  # consecutive points closer than this are one point (no heading)


def corner_speed(speed: float, cos_turn: float) -> float:
    """The fastest a vertex with this cosine of heading change is passed: the vehicle's own
    rule (schemas/motion.py), so that planned times are flown times."""
    return motion.corner_speed(speed, speed, cos_turn)


def _check(speed: float, accel: float) -> None:
    if speed <= 0.0 or accel <= 0.0 or not (math.isfinite(speed) and math.isfinite(accel)):
        raise ValueError(f"speed {speed} and accel {accel} must be finite and > 0")


def _profile(points: Sequence[XY], speed: float, accel: float) -> tuple[list[int], np.ndarray, np.ndarray]:
    """(index of each kept segment's start point, length, extra seconds at start / end vertex).

    A segment's extra time over length / speed splits into its acceleration ramp's (charged to
    its start vertex) and its braking ramp's (charged to its end vertex)."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(p) < 2:
        return [], np.zeros(0), np.zeros((0, 2))
    d = np.diff(p, axis=0)
    seg_all = np.hypot(d[:, 0], d[:, 1])
    keep = np.flatnonzero(seg_all > _SAME_POINT_M)
    d, seg = d[keep], seg_all[keep]
    if len(seg) == 0:
        return [], np.zeros(0), np.zeros((0, 2))
    u = d / seg[:, None]
    cos_turn = np.einsum("ij,ij->i", u[:-1], u[1:])
    limit = [speed, *(corner_speed(speed, float(c)) for c in cos_turn), speed]
    lengths = [float(x) for x in seg]
    two_a = 2.0 * accel
    for i, length in enumerate(lengths):  # forward: no vertex faster than accelerating allows
        limit[i + 1] = min(limit[i + 1], math.sqrt(limit[i] ** 2 + two_a * length))
    for i in range(len(lengths) - 1, -1, -1):  # backward: ... than braking allows
        limit[i] = min(limit[i], math.sqrt(limit[i + 1] ** 2 + two_a * lengths[i]))
    u0 = np.asarray(limit[:-1])
    u1 = np.asarray(limit[1:])
    peak = np.minimum(speed, np.sqrt(accel * seg + (u0**2 + u1**2) / 2.0))
    ramp = (2.0 * peak**2 - u0**2 - u1**2) / two_a
    cruise = np.maximum(seg - ramp, 0.0)  # rounding can leave -1e-15 on a triangular profile
    slow = cruise * (1.0 / peak - 1.0 / speed) / 2.0  # > 0 only through rounding
    e0 = (peak - u0) / accel - (peak**2 - u0**2) / (two_a * speed) + slow
    e1 = (peak - u1) / accel - (peak**2 - u1**2) / (two_a * speed) + slow
    starts = [int(k) for k in keep]
    return starts, seg, np.stack([e0, e1], axis=1)


def polyline_time_s(points: Sequence[XY], speed: float, accel: float) -> float:
    """Seconds to fly `points` in order under the model above."""
    _check(speed, accel)
    _, seg, extra = _profile(points, speed, accel)
    return float(np.sum(seg) / speed + np.sum(extra))


def extra_time_s(points: Sequence[XY], speed: float, accel: float) -> float:
    """What the corners of `points` cost beyond length / speed (>= 0)."""
    _check(speed, accel)
    _, _, extra = _profile(points, speed, accel)
    return max(0.0, float(np.sum(extra)))


def vertex_extra_s(points: Sequence[XY], speed: float, accel: float) -> list[float]:
    """Per point, the seconds its corner costs (its braking in and its acceleration out): they
    add up to extra_time_s; a repeated point costs nothing."""
    _check(speed, accel)
    starts, _, extra = _profile(points, speed, accel)
    out = [0.0] * len(points)
    for k, i in enumerate(starts):
        out[i] += float(extra[k, 0])
        # The segment ends at the next point that differs from points[i]: i + 1 (repeats are
        # dropped segments, which start later).
        out[i + 1] += float(extra[k, 1])
    return out
