"""The simulated vehicle: state, one tick of simulated time, and the activities it performs.

`Sim` is deterministic: it advances in fixed ticks (`DT`), draws randomness only from its seeded
generators (wind, GPS noise), and emits events as (topic, message) pairs stamped with simulated
time. Two front ends drive it: the discrete-event mesh core (core.py: one command simulated to
completion at once) and the MAVLink vehicle (mavlink_vehicle.py: ticks paced by the wall clock).

`Sim.copy` gives an independent simulator to mutate: the mesh core takes one per command so that
a command that fails halfway leaves the previous state whole.
"""

from __future__ import annotations

import abc
import copy
import math
import random
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import msgspec
from harpia.schemas.drone import DroneProfile
from harpia.schemas.geo import FarmMap
from harpia.schemas.telemetry import FlightMode, GeofenceViolation, Telemetry, VehicleEvent
from harpia.schemas.topics import VEHICLE_TELEMETRY
from harpia.schemas.vehicle import (
    CapacityLoss,
    Fault,
    GpsNoise,
    HealthDrop,
    LinkLoss,
    MotorOut,
    TelemetryDropout,
    WindChange,
)
from harpia.services.mesh.runner import Out
from harpia.services.vehicle import battery
from harpia.services.vehicle.dynamics import Body, Point3, Reference, integrate, track
from harpia.services.vehicle.failsafe import DEFAULT_LINK_TIMEOUT_S, BaseRoute, nearest_base_route
from harpia.services.vehicle.faults import describe
from harpia.services.vehicle.geofence import Geofence
from harpia.services.vehicle.payload import Payload
from harpia.services.vehicle.wgs84 import LocalToWgs84
from harpia.services.vehicle.wind import Wind, WindConfig

TICKS_PER_S = 10
DT = 1.0 / TICKS_PER_S
FAILSAFE_PCT = 3.0  # airborne at or below this: land where it is
BASE_RADIUS_M = 20.0  # landed within this of a base counts as at that base
SETTLE_M = 0.5
SETTLE_MPS = 0.3
SETTLE_MAX_TICKS = 60 * TICKS_PER_S
EMERGENCY_DESCENT_MPS = 3.0
LAND_BELOW_M = 0.5  # landing references end this far below the ground
LINK_ABORT = "link lost"  # prefix of the abort reason of the link-loss failsafe

Result = tuple[bool, str]
# The values of VehicleEvent.kind (schemas/telemetry.py).
EventKind = Literal["fault", "failsafe", "low_battery", "link_lost", "link_restored", "landed", "info"]


@dataclass(frozen=True)
class LinkReport:
    """What the vehicle tells the mesh when a lost link comes back."""

    lost_s: float  # how long the link was down
    failsafe: str  # what the link-loss failsafe did ("" if it did not fire), e.g. "return to base_1"
    dropped: int  # messages that could not be sent meanwhile


class Activity(abc.ABC):
    """What the vehicle is doing; `tick` returns None while busy, else (ok, reason)."""

    mode: FlightMode = "hold"

    @abc.abstractmethod
    def tick(self, sim: Sim, gust: tuple[float, float]) -> Result | None: ...


class Fly(Activity):
    """Follow a reference (route, climb, descent, hover) airborne."""

    def __init__(
        self,
        ref: Reference,
        mode: FlightMode,
        lands: bool = False,
        hold_ticks: int = 0,
        timeout_ticks: int = 10**9,
        on_done: Callable[[Sim], Result] | None = None,
        payload: Payload | None = None,
    ) -> None:
        self.ref = ref
        self.payload = payload
        self.mode = mode
        self.lands = lands
        self.hold_ticks = hold_ticks  # a hover: done after this many ticks, whatever the reference
        self.timeout_ticks = timeout_ticks
        self.on_done = on_done
        self.ticks = 0
        self.settle = 0

    def tick(self, sim: Sim, gust: tuple[float, float]) -> Result | None:
        b = sim.body
        pos, vel, _ = self.ref.point()
        self.ref.advance(DT, math.dist(pos, (b.px, b.py, b.pz)))
        ux, uy, uz = track(b, (pos, vel), self.ref.accel_vector())
        odo = sim.odometer_m
        sim.fly_tick(ux, uy, uz, gust)
        if self.payload is not None:
            if sim.activity is self:
                self.payload.tick(sim, self.ref.i, sim.odometer_m - odo, self.heading_deg())
            else:  # a failsafe took over: the payload stops with the route
                self.payload.stop(sim)
        sim.reached.extend(self.ref.reached())
        self.ticks += 1
        if self.hold_ticks:
            return self._finish(sim) if self.ticks >= self.hold_ticks else None
        if self.ticks >= self.timeout_ticks:
            if self.payload is not None:
                self.payload.stop(sim)
            return (False, f"timeout after {self.ticks * DT:.0f} s ({self.mode})")
        if self.lands:
            # The descent aims below the ground, so contact (clamped at 0) ends it at a firm pace.
            if b.pz <= 0.0:
                sim.touch_down()
                return self._finish(sim)
            return None
        if not self.ref.done:
            return None
        ex, ey, ez = self.ref.pts[-1]
        if math.dist((ex, ey, ez), (b.px, b.py, b.pz)) < SETTLE_M and b.speed() < SETTLE_MPS:
            return self._finish(sim)
        self.settle += 1
        if self.settle >= SETTLE_MAX_TICKS:
            return (False, "could not reach the last waypoint (wind beyond the drone's speed)")
        return None

    def heading_deg(self) -> float | None:
        """The heading of the reference's current segment (degrees clockwise from north), None
        on a vertical or empty one. A camera frames along the line it is flown on: the drone's
        velocity still points out of the last turn when a line's first photo is taken."""
        r = self.ref
        if not 0 <= r.i < len(r.dirs):
            return None
        dx, dy, _ = r.dirs[r.i]
        if math.hypot(dx, dy) < 0.5:
            return None
        return math.degrees(math.atan2(dx, dy)) % 360.0

    def _finish(self, sim: Sim) -> Result:
        if self.payload is not None:
            self.payload.stop(sim)
        return self.on_done(sim) if self.on_done is not None else (True, "")


class Ground(Activity):
    """Sit on the ground for a time, or until `until(sim)` holds; `each(sim)` runs every tick."""

    mode: FlightMode = "landed"

    def __init__(
        self,
        ticks: int,
        each: Callable[[Sim], None] | None = None,
        until: Callable[[Sim], bool] | None = None,
        on_done: Callable[[Sim], Result] | None = None,
    ) -> None:
        self.left = ticks
        self.each = each
        self.until = until
        self.on_done = on_done

    def tick(self, sim: Sim, gust: tuple[float, float]) -> Result | None:
        if self.until is not None and self.until(sim):
            return self.on_done(sim) if self.on_done else (True, "")
        if self.each is not None:
            self.each(sim)
        self.left -= 1
        if self.left <= 0 or (self.until is not None and self.until(sim)):
            return self.on_done(sim) if self.on_done else (True, "")
        return None


@dataclass
class Sim:
    fmap: FarmMap
    profile: DroneProfile
    health: float
    body: Body
    wind: Wind
    fence: Geofence
    faults: list[Fault]
    rng_gps: random.Random
    ticks: int = 0
    battery_pct: float = 100.0
    tank_l: float = 0.0
    tank_agent: str = ""
    sprayer_on: bool = False
    photos: int = 0  # photos taken so far (the next Photo's index)
    camera_clean: bool = True
    armed: bool = False
    airborne: bool = False
    motor_failed: bool = False
    odometer_m: float = 0.0
    activity: Activity | None = None
    abort: str = ""  # set when a failsafe took over the running activity
    next_fault: int = 0
    gps_sigma_m: float = 0.0
    gps_until: int = -1  # tick when GPS noise ends; -1: never
    dropout_until: int = 0
    link_timeout_ticks: int = round(DEFAULT_LINK_TIMEOUT_S * TICKS_PER_S)
    link_lost_at: int = -1  # tick the link went down; -1 while it is up
    link_until: int = 0  # tick it comes back
    link_failsafe: str = ""  # what the failsafe did during the current loss
    link_takeover: bool = False  # the running activity is the link failsafe (a battery failsafe may override it)
    link_dropped: int = 0  # messages not sent during the current loss
    link_commands_lost: int = 0  # commands that arrived while the link was down (never received)
    link_report: LinkReport | None = None  # set when the link comes back; the front end takes it
    violation: str = ""  # the zone the drone is in now ("" when clear)
    violations: int = 0
    low_battery: bool = False
    out: Out = field(default_factory=list)  # events since the front end last took them
    reached: list[int] = field(default_factory=list)  # reference point indices passed
    to_wgs84: LocalToWgs84 = field(init=False)

    def __post_init__(self) -> None:
        self.to_wgs84 = LocalToWgs84(self.fmap.to_wgs84)

    def copy(self) -> Sim:
        """A simulator that evolves independently of this one, at a fraction of deepcopy's cost.

        Scalars and immutable parts (map, profile, link report) are shared by the shallow copy;
        what a tick mutates, and the lists, are copied. Shared on purpose: the geofence's geometry
        and the WGS84 cell cache, whose contents depend only on the map, never on the flight. Most
        of the cost is the two generators' states (~40 us each)."""
        new = copy.copy(self)
        new.body = copy.copy(self.body)
        new.wind = copy.copy(self.wind)
        new.wind.rng = _copy_rng(self.wind.rng)
        new.rng_gps = _copy_rng(self.rng_gps)
        new.fence = copy.copy(self.fence)  # its exact-test budget and last answer are per flight
        new.faults = list(self.faults)
        new.out = list(self.out)
        new.reached = list(self.reached)
        if self.activity is not None:
            # Its callbacks are functions of the Sim they are given: they are shared, as deepcopy
            # shares functions; the memo keeps any reference back to this Sim on the copy.
            new.activity = copy.deepcopy(self.activity, {id(self): new})
        return new

    # ---- time and reporting ----

    @property
    def t(self) -> float:
        return self.ticks / TICKS_PER_S

    def emit(self, topic: str, msg: msgspec.Struct) -> None:
        if self.link_lost_at >= 0:  # nothing gets through a dead link
            self.link_dropped += 1
            return
        self.out.append((topic, msgspec.structs.replace(msg, t=self.t)))

    def event(self, kind: EventKind, text: str) -> None:
        self.emit(VEHICLE_TELEMETRY, VehicleEvent(kind=kind, text=text))

    def take(self) -> Out:
        out, self.out = self.out, []
        return out

    def telemetry_blocked(self) -> bool:
        return self.ticks < self.dropout_until or self.link_down()

    def link_down(self) -> bool:
        return self.link_lost_at >= 0

    def take_link_report(self) -> LinkReport | None:
        r, self.link_report = self.link_report, None
        return r

    def at_base(self) -> str:
        if self.airborne:
            return ""
        best, bd = "", BASE_RADIUS_M
        for name, (x, y) in self.fmap.bases.items():
            d = math.hypot(self.body.px - x, self.body.py - y)
            if d <= bd:
                best, bd = name, d
        return best

    def mode(self) -> FlightMode:
        if self.activity is not None:
            return self.activity.mode
        return "hold" if self.airborne else "landed"

    def telemetry(self) -> Telemetry:
        b = self.body
        x, y = b.px, b.py
        if self.gps_sigma_m > 0.0:
            x += self.rng_gps.gauss(0.0, self.gps_sigma_m)
            y += self.rng_gps.gauss(0.0, self.gps_sigma_m)
        lon, lat = self.to_wgs84(x, y)
        return Telemetry(
            t=self.t,
            lon=lon,
            lat=lat,
            alt_m=round(b.pz, 3),
            vx_mps=round(b.vx, 3),
            vy_mps=round(b.vy, 3),
            vz_mps=round(b.vz, 3),
            battery_pct=min(100.0, max(0.0, self.battery_pct)),
            voltage_v=round(battery.voltage(self.battery_pct, self.profile.battery.cells), 4),
            tank_l=round(self.tank_l, 6),
            tank_agent=self.tank_agent,
            sprayer_on=self.sprayer_on,
            camera_clean=self.camera_clean,
            mode=self.mode(),
            armed=self.armed,
            at_base=self.at_base(),
            distance_m=round(self.odometer_m, 3),
            wind_east_mps=round(self.wind.east, 3),
            wind_north_mps=round(self.wind.north, 3),
        )

    # ---- one tick ----

    def tick(self) -> Result | None:
        """Advance one tick with the current activity (or idle); returns its result when it ends."""
        gust = self.wind.step(DT)
        res: Result | None = None
        act = self.activity
        if act is not None:
            res = act.tick(self, gust)
        self.ticks += 1
        # Faults due at the new time fire before anything is reported at that time.
        self.fire_faults()
        if self.link_lost_at >= 0:
            if self.ticks >= self.link_until:
                self.restore_link()
            elif not self.link_failsafe and self.ticks - self.link_lost_at >= self.link_timeout_ticks:
                self.link_timeout()
        if act is not None and self.activity is not act:  # a failsafe took over: it goes on
            res = None
        if self.dropout_until and self.ticks == self.dropout_until:
            self.event("link_restored", "telemetry restored")
        if self.gps_until >= 0 and self.ticks >= self.gps_until:
            self.gps_sigma_m, self.gps_until = 0.0, -1
        if res is not None:
            self.activity = None
            if self.abort:
                res = (False, self.abort)
        return res

    def fly_tick(self, ux: float, uy: float, uz: float, gust: tuple[float, float]) -> None:
        b, p, w = self.body, self.profile, self.wind
        x0, y0 = b.px, b.py
        integrate(
            b,
            ux,
            uy,
            uz,
            w.east,
            w.north,
            gust[0],
            gust[1],
            p.max_accel_mps2,
            p.max_speed_mps,
            p.climb_speed_mps * 1.5,
            DT,
        )
        if b.pz < 0.0:  # the ground
            b.pz, b.vz = 0.0, max(b.vz, 0.0)
        moved = math.hypot(b.px - x0, b.py - y0)
        self.odometer_m += moved
        air = math.hypot(b.vx - w.east, b.vy - w.north)
        self.battery_pct = max(0.0, self.battery_pct - battery.drain(p, self.health, air, b.vz, DT))
        zone = self.fence.check(b.px, b.py, moved)
        if zone and zone != self.violation:
            self.violations += 1
            lon, lat = self.fmap.to_wgs84(b.px, b.py)
            self.emit(VEHICLE_TELEMETRY, GeofenceViolation(lon=lon, lat=lat, zone=zone))
        self.violation = zone
        if not self.low_battery and self.battery_pct <= p.abort_pct:
            self.low_battery = True
            self.event("low_battery", f"battery {self.battery_pct:.1f} % <= {p.abort_pct:g} %")
        if self.battery_pct <= FAILSAFE_PCT and (not self.abort or self.link_takeover):
            self.event("failsafe", f"battery {self.battery_pct:.1f} % <= {FAILSAFE_PCT:g} %: landing here")
            self.emergency_land(
                f"failsafe: battery {self.battery_pct:.1f} %, landed where it was", self.profile.climb_speed_mps
            )

    def touch_down(self) -> None:
        b = self.body
        b.pz = b.vx = b.vy = b.vz = 0.0
        self.airborne = False
        self.violation = ""
        where = self.at_base()
        self.event("landed", f"landed at {where}" if where else "landed away from any base")

    def emergency_land(self, reason: str, speed: float) -> None:
        b = self.body
        ref = Reference([(b.px, b.py, b.pz), (b.px, b.py, -LAND_BELOW_M)], [speed], self.profile.max_accel_mps2 * 0.5)
        self.activity = Fly(ref, "failsafe", lands=True)
        self.abort = reason
        self.link_takeover = False

    # ---- the link to the mesh ----

    def link_timeout(self) -> None:
        """The link has been down for the timeout: airborne, abort and return to the nearest base
        (land here if there is no route); on the ground, or already in a failsafe, stay as is."""
        if not self.airborne:
            self.link_failsafe = "none (on the ground)"
            return
        if self.abort:
            self.link_failsafe = "none (already in a failsafe)"
            return
        b, p = self.body, self.profile
        found = nearest_base_route(self.fmap, self.fence, (b.px, b.py))
        if isinstance(found, BaseRoute):
            ref = self.route_reference(found.points[1:], p.cruise_speed_mps, max(b.pz, p.transit_alt_m), land=True)
            self.activity = Fly(ref, "rtl", lands=True)
            self.link_failsafe = f"return to {found.base}"
        else:
            ref = Reference(
                [(b.px, b.py, b.pz), (b.px, b.py, -LAND_BELOW_M)], [p.climb_speed_mps], p.max_accel_mps2 * 0.5
            )
            self.activity = Fly(ref, "failsafe", lands=True)
            self.link_failsafe = f"landing in place (no route to a base: {found})"
        self.abort = f"{LINK_ABORT}: failsafe {self.link_failsafe}"
        self.link_takeover = True

    def restore_link(self) -> None:
        lost_s = (self.ticks - self.link_lost_at) / TICKS_PER_S
        fs = self.link_failsafe if self.link_failsafe.startswith(("return", "landing")) else ""
        self.link_report = LinkReport(lost_s, fs, self.link_dropped)
        self.link_lost_at, self.link_failsafe, self.link_dropped = -1, "", 0
        self.event("link_restored", f"link restored after {lost_s:g} s ({self.link_report.dropped} messages lost)")
        if fs:
            base = self.at_base()
            where = "" if self.airborne else f", landed {'at ' + base if base else 'away from any base'}"
            self.event("failsafe", f"link lost for {lost_s:g} s: failsafe {fs}{where}")
        if self.link_takeover:
            self.abort = f"{LINK_ABORT} for {lost_s:g} s: failsafe {fs}"

    # ---- faults ----

    def fire_faults(self) -> None:
        while self.next_fault < len(self.faults) and self.faults[self.next_fault].t <= self.t:
            f = self.faults[self.next_fault]
            self.next_fault += 1
            self.event("fault", describe(f))
            self.apply(f)

    def apply(self, f: Fault) -> None:
        if isinstance(f, HealthDrop):
            self.health = f.health
        elif isinstance(f, CapacityLoss):
            self.battery_pct = max(0.0, self.battery_pct - f.pct)
        elif isinstance(f, WindChange):
            self.wind.set_config(WindConfig(f.mean_mps, f.dir_deg, f.gust_mps))
        elif isinstance(f, GpsNoise):
            self.gps_sigma_m = f.sigma_m
            self.gps_until = self.ticks + round(f.duration_s * TICKS_PER_S) if f.duration_s > 0 else -1
        elif isinstance(f, TelemetryDropout):
            self.dropout_until = self.ticks + max(1, round(f.duration_s * TICKS_PER_S))
            self.event("link_lost", f"telemetry lost for {f.duration_s:g} s")
        elif isinstance(f, LinkLoss):
            until = self.ticks + max(1, round(f.duration_s * TICKS_PER_S))
            if self.link_lost_at < 0:
                self.link_lost_at, self.link_dropped = self.ticks, 0
            self.link_until = max(self.link_until, until)  # overlapping losses merge
        elif isinstance(f, MotorOut):
            self.motor_failed = True
            if self.airborne:
                self.emergency_land("motor out: forced landing", EMERGENCY_DESCENT_MPS)

    # ---- activities the front ends start ----

    def start(self, activity: Activity) -> None:
        self.activity = activity
        self.abort = ""
        self.link_takeover = False
        self.reached.clear()
        self.fire_faults()

    def route_reference(self, xy: list[tuple[float, float]], speed: float, alt: float, land: bool) -> Reference:
        """From here: climb or descend to `alt`, fly the points at `speed`, optionally descend to 0."""
        b, p = self.body, self.profile
        pts: list[Point3] = [(b.px, b.py, b.pz)]
        speeds: list[float] = []
        if abs(b.pz - alt) > 0.01:
            pts.append((b.px, b.py, alt))
            speeds.append(p.climb_speed_mps)
        for x, y in xy:
            lx, ly, _ = pts[-1]
            if math.hypot(x - lx, y - ly) > 1e-6:
                pts.append((x, y, alt))
                speeds.append(speed)
        if land:
            lx, ly, _ = pts[-1]
            pts.append((lx, ly, -LAND_BELOW_M))
            speeds.append(p.climb_speed_mps)
        return Reference(pts, speeds, p.max_accel_mps2 * 0.5)

    def climbs_to(self, alt: float) -> bool:
        """Whether route_reference(.., alt, ..) starts with a climb or descent segment."""
        return abs(self.body.pz - alt) > 0.01


def _copy_rng(rng: random.Random) -> random.Random:
    r = random.Random()
    r.setstate(rng.getstate())
    return r


def make_sim(
    fmap: FarmMap,
    profile: DroneProfile,
    health: float,
    seed: int,
    start_base: str,
    wind: WindConfig,
    faults: list[Fault],
) -> Sim:
    x, y = fmap.bases[start_base]
    # Separate streams, so that a GPS-noise fault does not change the wind a seed gives.
    return Sim(
        fmap=fmap,
        profile=profile,
        health=health,
        body=Body(x, y),
        wind=Wind(wind, random.Random(f"harpia-wind-{seed}")),
        fence=Geofence(fmap),
        faults=faults,
        rng_gps=random.Random(f"harpia-gps-{seed}"),
        battery_pct=profile.battery.capacity_pct,
    )
