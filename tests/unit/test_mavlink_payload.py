"""The payload over MAVLink, without sockets: `harpia sim`'s camera trigger and pump, tick by tick
(MavVehicle's step loop on a recording connection), the bridge's mission items for a coverage
route, and what the bridge reads back (CAMERA_FEEDBACK, SERVO_OUTPUT_RAW, TANK_L)."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any

import msgspec
from harpia.schemas.base import GeoPoint
from harpia.schemas.drone import DroneProfile
from harpia.schemas.geo import FarmMap, resolve_map
from harpia.schemas.telemetry import Photo, Telemetry
from harpia.schemas.vehicle import FlyRoute, MotorOut
from harpia.services.vehicle.bridge import Bridge
from harpia.services.vehicle.bridge_autopilot import VehicleLink
from harpia.services.vehicle.mavlink_common import SPRAY_SERVO, TANK_VALUE
from harpia.services.vehicle.mavlink_vehicle import Item, MavVehicle
from harpia.services.vehicle.simulator import Sim, make_sim
from harpia.services.vehicle.wind import WindConfig
from pymavlink.dialects.v20 import common as mav

REL = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


class Recorder:
    """Stands for pymavlink's MAVLink object: every `x_send(...)` is kept as ("x", args)."""

    def __init__(self) -> None:
        self.sent: list[tuple[str, tuple[Any, ...]]] = []

    def __getattr__(self, name: str) -> Any:
        if not name.endswith("_send"):
            raise AttributeError(name)
        return lambda *a, **_: self.sent.append((name[: -len("_send")], a))


class FakeConn:
    def __init__(self) -> None:
        self.mav = Recorder()

    def recv_msg(self) -> None:
        return None


def quiet(level: str, text: str) -> None:
    pass


def farm_sim() -> Sim:
    return make_sim(resolve_map("farm"), DroneProfile(), 1.0, 1, "base_1", WindConfig(), [])


def points(fm: FarmMap) -> list[tuple[float, float]]:
    """A, B, C, D: north of base_1 and clear of its no-fly zone; A-B 110 m east, B-C 80 m north."""
    x, y = fm.bases["base_1"]
    return [(x, y + 60), (x + 110, y + 60), (x + 110, y + 140), (x + 40, y + 140)]


def nav(seq: int, fm: FarmMap, xy: tuple[float, float], alt: float = 20.0) -> Item:
    lon, lat = fm.to_wgs84(*xy)
    return Item(seq, REL, mav.MAV_CMD_NAV_WAYPOINT, (0.0, 0.0, 0.0, 0.0), lat, lon, alt)


def do(seq: int, cmd: int, *p: float) -> Item:
    prm = (*p, *[0.0] * (4 - len(p)))
    return Item(seq, REL, cmd, (prm[0], prm[1], prm[2], prm[3]), 0.0, 0.0, 0.0)


def fly_mission(v: MavVehicle, items: list[Item]) -> None:
    v.sim.armed = True
    v.mission, v.current, v.running = items, 0, True
    v.next_item()
    for i in range(20_000):
        if not v.running and not v.sim.airborne:
            return
        v.step()
        if i % 10 == 0:  # the periodic streams, once a simulated second
            v.streams()
    raise AssertionError("the mission did not end")


def seg_dist(p: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
    (px, py), (ax, ay), (bx, by) = p, a, b
    t = max(0.0, min(1.0, ((px - ax) * (bx - ax) + (py - ay) * (by - ay)) / ((bx - ax) ** 2 + (by - ay) ** 2)))
    return math.hypot(px - ax - t * (bx - ax), py - ay - t * (by - ay))


def test_harpia_sim_fires_the_camera_every_trigger_distance_and_pumps_only_when_told() -> None:
    sim = farm_sim()
    fm = sim.fmap
    a, b, c, d = points(fm)
    assert not sim.fence.route_problem([fm.bases["base_1"], a, b, c, d])
    sim.tank_l = 40.0
    conn = FakeConn()
    v = MavVehicle(sim, conn, quiet)
    items = [
        Item(0, REL, mav.MAV_CMD_NAV_TAKEOFF, (0.0, 0.0, 0.0, 0.0), 0.0, 0.0, 20.0),
        do(1, mav.MAV_CMD_DO_CHANGE_SPEED, 1, 5, -1),
        nav(2, fm, a),
        do(3, mav.MAV_CMD_DO_SET_CAM_TRIGG_DIST, 20.0, 0.0, 1.0),
        nav(4, fm, b),
        do(5, mav.MAV_CMD_DO_SET_CAM_TRIGG_DIST, 0.0),
        do(6, mav.MAV_CMD_DO_SET_SERVO, SPRAY_SERVO, 1900),
        nav(7, fm, c),
        do(8, mav.MAV_CMD_DO_SET_SERVO, SPRAY_SERVO, 1100),
        nav(9, fm, d),
        Item(10, REL, mav.MAV_CMD_NAV_LAND, (0.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0),
    ]
    fly_mission(v, items)
    sent = conn.mav.sent

    # The camera: one photo at A at once, then one every 20 m of A-B (110 m: at 0, 20, ..., 100).
    shots = [args for name, args in sent if name == "camera_feedback"]
    assert [s[3] for s in shots] == list(range(6))  # img_idx
    assert [s[13] for s in shots] == list(range(1, 7))  # completed_captures
    xy = [fm.to_local(s[5] / 1e7, s[4] / 1e7) for s in shots]
    assert math.dist(xy[0], a) < 0.6
    assert all(seg_dist(p, a, b) < 0.6 for p in xy)
    gaps = [math.dist(p, q) for p, q in itertools.pairwise(xy)]
    assert all(abs(g - 20.0) < 0.6 for g in gaps), gaps
    assert all(abs(s[7] - 20.0) < 0.3 and abs(s[6] - s[7]) < 1e-9 for s in shots)  # alt_rel = alt_msl (home 0)
    assert all(abs(s[10] - 90.0) < 2.0 for s in shots[1:])  # yaw: flying east
    assert [args[1] for name, args in sent if name == "camera_trigger"] == list(range(6))
    assert sim.photos == 6

    # The pump: SERVO_OUTPUT_RAW shows it on (servo 9 at 1900) only along B-C, with a report at
    # each switch from where it happened; the tank lost the dose of 80 m.
    samples = []  # (servo 9 PWM, position of the GLOBAL_POSITION_INT sent before it)
    pos = fm.bases["base_1"]
    for name, args in sent:
        if name == "global_position_int":
            pos = fm.to_local(args[2] / 1e7, args[1] / 1e7)
        elif name == "servo_output_raw":
            samples.append((args[2 + SPRAY_SERVO - 1], pos))
    on = [i for i, (pwm, _) in enumerate(samples) if pwm == 1900]
    assert len(on) > 5 and on == list(range(on[0], on[-1] + 1))  # one stretch
    assert all(seg_dist(samples[i][1], b, c) < 0.6 for i in on)
    assert math.dist(samples[on[0]][1], b) < 0.6  # the switch-on report, at B
    assert samples[on[-1] + 1][0] == 1100 and math.dist(samples[on[-1] + 1][1], c) < 0.6  # off at C
    assert {pwm for pwm, _ in samples} == {1100, 1900}
    dose = sim.profile.tank.rate_l_ha * sim.profile.tank.swath_m / 10_000.0
    assert abs((40.0 - sim.tank_l) - dose * 80.0) < dose * 1.0, sim.tank_l
    tanks = [args[2] for name, args in sent if name == "named_value_float" and args[1] == TANK_VALUE.encode()]
    assert tanks[0] == 40.0 and abs(tanks[-1] - sim.tank_l) < 1e-6
    assert not sim.camera_clean  # spray drift on the lens
    assert not sim.airborne and not sim.sprayer_on


def test_a_failsafe_stops_the_payload_and_a_dirty_lens_takes_no_photos() -> None:
    sim = farm_sim()
    fm = sim.fmap
    b = points(fm)[1]
    sim.tank_l = 40.0
    v = MavVehicle(sim, FakeConn(), quiet)
    sim.armed = True
    assert v.takeoff(20.0) == ""
    for _ in range(200):
        v.step()
    alon, alat = fm.to_wgs84(*b)
    assert v.goto(alat, alon, 20.0, "mission") == ""
    v.set_trigger(10.0, 1.0)
    v.set_spraying(True)
    for _ in range(50):
        v.step()
    assert sim.sprayer_on and sim.photos >= 1
    sim.faults = [MotorOut(t=sim.t + 0.05)]  # the next tick: a forced landing takes over
    v.step()
    assert sim.abort
    assert v.trigger_m == 0.0 and not v.spraying and not sim.sprayer_on
    photos = sim.photos
    sim.camera_clean = False
    v.set_trigger(1.0, 1.0)
    for _ in range(30):
        v.step()
    assert sim.photos == photos


# ---- the bridge ----


@dataclass
class FakeLink:
    """What Bridge.route and Bridge.crew use of a VehicleLink."""

    autopilot: int = mav.MAV_AUTOPILOT_GENERIC
    t: float = 0.0
    tank_reported: bool = False
    spray_l_per_m: float = 0.0
    uploaded: list[Any] = field(default_factory=list)
    commands: list[tuple[int, tuple[float, ...]]] = field(default_factory=list)
    reached: list[int] = field(default_factory=list)
    on_status: Any = None
    on_photo: Any = None
    on_sprayer: Any = None

    def upload(self, items: list[Any]) -> str:
        self.uploaded = items
        return "stop here"  # the test looks at the items only

    def command(self, cmd: int, *p: float) -> int:
        self.commands.append((cmd, p))
        return int(mav.MAV_RESULT_ACCEPTED)


class FakeBus:
    uav = "uav1"

    def __init__(self) -> None:
        self.published: list[msgspec.Struct] = []

    def publish(self, key: str, msg: msgspec.Struct) -> None:
        self.published.append(msg)


def geo(fm: FarmMap, x: float, y: float) -> GeoPoint:
    lon, lat = fm.to_wgs84(x, y)
    return GeoPoint(lon=lon, lat=lat)


def test_the_bridge_switches_the_payload_around_each_working_stretch() -> None:
    sim = farm_sim()
    fm = sim.fmap
    link = FakeLink()
    bridge = Bridge(FakeBus(), link, sim, 1.0)  # type: ignore[arg-type]
    wps = [geo(fm, *p) for p in [*points(fm), points(fm)[0]]]
    survey = FlyRoute(
        cmd_id=1, waypoints=wps, speed_mps=5.0, alt_m=40.0, task="survey", trigger_m=25.0,
        working=[False, True, True, False],
    )  # fmt: skip
    assert bridge.route(survey) == (False, "stop here")
    kinds = [(c, p[0], p[2]) if c == mav.MAV_CMD_DO_SET_CAM_TRIGG_DIST else (c,) for c, _, p, *_ in link.uploaded]
    nav_ = (mav.MAV_CMD_NAV_WAYPOINT,)
    on, off = (mav.MAV_CMD_DO_SET_CAM_TRIGG_DIST, 25.0, 1.0), (mav.MAV_CMD_DO_SET_CAM_TRIGG_DIST, 0.0, 0.0)
    assert kinds == [(mav.MAV_CMD_DO_CHANGE_SPEED,), nav_, nav_, on, nav_, nav_, off, nav_]
    assert all(it[5] == 40.0 for it in link.uploaded if it[0] == mav.MAV_CMD_NAV_WAYPOINT)

    spray = msgspec.structs.replace(survey, task="spray", trigger_m=0.0, spray_l_per_m=0.02, working=[])
    bridge.route(spray)
    servo = [(it[2][0], it[2][1]) for it in link.uploaded if it[0] == mav.MAV_CMD_DO_SET_SERVO]
    kinds = [it[0] for it in link.uploaded]
    assert servo == [(SPRAY_SERVO, 1900.0), (SPRAY_SERVO, 1100.0)]
    # on after the first waypoint (the leg to it never works), off after the last
    assert kinds.index(mav.MAV_CMD_DO_SET_SERVO) == 2 and kinds[-1] == mav.MAV_CMD_DO_SET_SERVO
    assert link.spray_l_per_m == 0.02

    transit = msgspec.structs.replace(survey, task="transit")
    bridge.route(transit)
    assert {it[0] for it in link.uploaded} == {mav.MAV_CMD_DO_CHANGE_SPEED, mav.MAV_CMD_NAV_WAYPOINT}


@dataclass
class Msg:
    """A decoded MAVLink message as VehicleLink.take reads it."""

    type_: str
    fields: dict[str, Any]
    src: int = 1

    def get_type(self) -> str:
        return self.type_

    def get_srcSystem(self) -> int:  # pymavlink's name
        return self.src

    def __getattr__(self, name: str) -> Any:
        try:
            return self.__dict__["fields"][name]
        except KeyError:
            raise AttributeError(name) from None


def test_the_bridge_reads_photos_the_pump_and_the_tank_back() -> None:
    sim = farm_sim()
    fm = sim.fmap
    bus = FakeBus()
    link = VehicleLink(FakeConn(), sim, quiet, target_system=1)
    Bridge(bus, link, sim, 1.0)  # type: ignore[arg-type]
    x, y = points(fm)[0]
    lon, lat = fm.to_wgs84(x, y)
    pos = {"time_boot_ms": 5000, "lat": round(lat * 1e7), "lon": round(lon * 1e7), "relative_alt": 40000}
    link.take(Msg("GLOBAL_POSITION_INT", {**pos, "vx": 0, "vy": 300, "vz": 0}))
    sim.tank_l, sim.tank_agent = 40.0, "A"
    link.take(Msg("NAMED_VALUE_FLOAT", {"name": TANK_VALUE, "value": 39.5}))
    assert link.tank_reported and sim.tank_l == 39.5
    servos = {f"servo{i}_raw": 0 for i in range(1, 17)}
    link.take(Msg("SERVO_OUTPUT_RAW", {**servos, "port": 0, f"servo{SPRAY_SERVO}_raw": 1900}))
    link.take(Msg("SERVO_OUTPUT_RAW", {**servos, "port": 0, f"servo{SPRAY_SERVO}_raw": 1900}))  # no switch
    link.take(Msg("NAMED_VALUE_FLOAT", {"name": TANK_VALUE, "value": 38.0}))
    link.take(Msg("SERVO_OUTPUT_RAW", {**servos, "port": 0, f"servo{SPRAY_SERVO}_raw": 1100}))
    tels = [m for m in bus.published if isinstance(m, Telemetry)]
    assert [(t.sprayer_on, t.tank_l) for t in tels] == [(True, 39.5), (True, 38.0)]  # the sprayed side
    assert not sim.sprayer_on
    feedback = {"img_idx": 4, "lat": pos["lat"], "lng": pos["lon"], "alt_rel": 40.0, "yaw": -90.0}
    link.take(Msg("CAMERA_FEEDBACK", feedback))
    link.take(Msg("CAMERA_TRIGGER", {"seq": 4}))  # the same shot, PX4's way: not a second photo
    photos = [m for m in bus.published if isinstance(m, Photo)]
    assert len(photos) == 1 and photos[0].index == 4 and photos[0].heading_deg == 270.0
    assert abs(photos[0].lon - lon) < 1e-7 and photos[0].alt_m == 40.0 and sim.photos == 5
    link.take(Msg("NAMED_VALUE_FLOAT", {"name": TANK_VALUE, "value": 0.0}))
    assert sim.tank_l == 0.0 and sim.tank_agent == ""
