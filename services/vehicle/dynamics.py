"""Quadcopter kinematics: x(t+1) = A x(t) + B u(t) + w(t), with speed and acceleration limits.

State x = (px, py, pz, vx, vy, vz): ground-frame position (local ENU metres) and velocity.
A = [[I, dt I], [0, I]], B = [[dt^2/2 I], [dt I]]; u is the commanded acceleration (norm limited to
the profile's max_accel), w the gust the controller has not yet rejected (a share of the change of
the wind each tick). After each update the air-relative horizontal velocity is clamped to
max_speed: the drone holds the commanded ground speed whenever its airspeed allows it.

Guidance follows a `Reference`: a point moving along a 3-D polyline with per-segment speeds and an
acceleration-limited speed profile (it slows down for corners, to a crawl at sharp ones),
tracked by a PD law with feed-forward.
Written with plain floats: one tick costs a few microseconds, so a 40-minute flight is ~24k ticks.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from harpia.schemas.motion import corner_speed

KP = 9.0  # position gain (1/s^2): 3 rad/s
KD = 6.0  # velocity gain (1/s): critical damping for KP
GUST_COUPLING = 0.3  # share of each tick's wind change felt as a velocity kick before rejection
REF_ACCEL_SHARE = 0.5  # the reference uses half the acceleration budget, the rest is for feedback
CREEP_MPS = 0.05
LAG_SLOW_M = 2.0  # the reference waits for the drone when it lags further than this
LAG_STOP_M = 6.0


@dataclass(slots=True)
class Body:
    px: float
    py: float
    pz: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    vz: float = 0.0

    def speed(self) -> float:
        return math.sqrt(self.vx * self.vx + self.vy * self.vy + self.vz * self.vz)


def integrate(
    b: Body,
    ux: float,
    uy: float,
    uz: float,
    wind_e: float,
    wind_n: float,
    gust_e: float,
    gust_n: float,
    max_accel: float,
    max_speed: float,
    max_climb: float,
    dt: float,
) -> None:
    """One tick of the linear model plus the limits, in place."""
    a = math.sqrt(ux * ux + uy * uy + uz * uz)
    if a > max_accel:
        k = max_accel / a
        ux, uy, uz = ux * k, uy * k, uz * k
    h = 0.5 * dt * dt
    b.px += b.vx * dt + h * ux
    b.py += b.vy * dt + h * uy
    b.pz += b.vz * dt + h * uz
    b.vx += ux * dt + GUST_COUPLING * gust_e
    b.vy += uy * dt + GUST_COUPLING * gust_n
    b.vz += uz * dt
    ax, ay = b.vx - wind_e, b.vy - wind_n
    air = math.sqrt(ax * ax + ay * ay)
    if air > max_speed:
        k = max_speed / air
        b.vx, b.vy = wind_e + ax * k, wind_n + ay * k
    if b.vz > max_climb:
        b.vz = max_climb
    elif b.vz < -max_climb:
        b.vz = -max_climb


Point3 = tuple[float, float, float]


class Reference:
    """A point moving along a polyline: segment i runs from pts[i] to pts[i+1] at speeds[i]."""

    def __init__(self, pts: Sequence[Point3], speeds: Sequence[float], accel: float) -> None:
        if len(pts) < 1 or len(speeds) != max(len(pts) - 1, 0):
            raise ValueError("a reference needs n points and n-1 segment speeds")
        self.pts = list(pts)
        self.speeds = list(speeds)
        self.accel = accel
        self.lens: list[float] = []
        self.dirs: list[Point3] = []
        for (x0, y0, z0), (x1, y1, z1) in zip(self.pts, self.pts[1:], strict=False):
            d = math.dist((x0, y0, z0), (x1, y1, z1))
            self.lens.append(d)
            self.dirs.append(((x1 - x0) / d, (y1 - y0) / d, (z1 - z0) / d) if d > 0 else (0.0, 0.0, 0.0))
        # Speed allowed when passing the end of each segment: 0 at sharp corners and at the end,
        # then a backward pass so that every corner speed can be braked to in time.
        n = len(self.lens)
        vend = [0.0] * n
        for i in range(n - 1):
            d0, d1 = self.dirs[i], self.dirs[i + 1]
            cos = max(-1.0, min(1.0, d0[0] * d1[0] + d0[1] * d1[1] + d0[2] * d1[2]))
            # Turning by theta at speed v changes the velocity by 2 v sin(theta/2) at once; keeping
            # that jump below CORNER_DV keeps the overshoot at a corner to about a centimetre.
            vend[i] = corner_speed(self.speeds[i], self.speeds[i + 1], cos)
        for i in range(n - 2, -1, -1):
            vend[i] = min(vend[i], math.sqrt(vend[i + 1] ** 2 + 2.0 * accel * self.lens[i + 1]))
        self.vend = vend
        self.i = 0
        self.s = 0.0
        self.v = 0.0
        self.a = 0.0
        self.avec: Point3 = (0.0, 0.0, 0.0)
        self.done = n == 0
        self.passed: list[int] = []  # point indices reached since the last call of `reached()`

    def reached(self) -> list[int]:
        out, self.passed = self.passed, []
        return out

    def advance(self, dt: float, lag_m: float) -> None:
        if self.done:
            self.v = self.a = 0.0
            self.avec = (0.0, 0.0, 0.0)
            return
        vcmd = self.speeds[self.i]
        if lag_m > LAG_SLOW_M:  # the drone cannot keep up (wind): do not run away from it
            vcmd *= max(0.0, 1.0 - (lag_m - LAG_SLOW_M) / (LAG_STOP_M - LAG_SLOW_M))
        rem = self.lens[self.i] - self.s
        # The braking limit where this tick will end (not where it starts): the reference then
        # passes the corner at its corner speed instead of a tick's worth too fast.
        vb = math.sqrt(self.vend[self.i] ** 2 + 2.0 * self.accel * max(rem - self.v * dt, 0.0))
        if vcmd > 0.0:
            # Creep at the end so that the braking profile reaches the point in finite time.
            v1 = max(min(vcmd, self.v + self.accel * dt, vb), min(CREEP_MPS, vcmd))
        else:
            v1 = max(0.0, self.v - self.accel * dt)
        step = 0.5 * (self.v + v1) * dt
        self.a = (v1 - self.v) / dt
        dx, dy, dz = self.dirs[self.i]
        self.avec = (dx * self.a, dy * self.a, dz * self.a)  # along the segment this step runs on
        self.v = v1
        if step >= rem:
            self.i += 1
            self.passed.append(self.i)
            self.s = 0.0
            self.v = self.vend[self.i - 1]
            if self.i >= len(self.lens):
                self.done = True
                self.i = len(self.lens) - 1
                self.s = self.lens[self.i]
                self.v = self.a = 0.0
        else:
            self.s += step

    def accel_vector(self) -> Point3:
        """The acceleration of the last `advance`, along the segment it ran on."""
        return self.avec

    def point(self) -> tuple[Point3, Point3, Point3]:
        """(position, velocity, acceleration) of the reference now."""
        if not self.lens:
            return self.pts[0], (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        (x, y, z), (dx, dy, dz) = self.pts[self.i], self.dirs[self.i]
        s, v, a = self.s, self.v, self.a
        return (x + dx * s, y + dy * s, z + dz * s), (dx * v, dy * v, dz * v), (dx * a, dy * a, dz * a)


def track(b: Body, now: tuple[Point3, Point3], accel: Point3) -> tuple[float, float, float]:
    """PD on the reference's position and velocity *now*, plus its acceleration over the coming
    tick as feed-forward: on a straight segment the body then integrates exactly what the
    reference does (both advance by v dt + a dt^2 / 2), so tracking errors come only from
    corners, limits and gusts."""
    (rx, ry, rz), (rvx, rvy, rvz) = now
    rax, ray, raz = accel
    return (
        rax + KP * (rx - b.px) + KD * (rvx - b.vx),
        ray + KP * (ry - b.py) + KD * (rvy - b.vy),
        raz + KP * (rz - b.pz) + KD * (rvz - b.vz),
    )
