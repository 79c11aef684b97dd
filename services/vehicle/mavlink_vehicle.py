"""The simulator as a MAVLink 2 vehicle: heartbeat, telemetry streams, the command and mission
microservices. Ticks of the same `Sim` the mesh core uses, paced by the wall clock / speedup.

Supported: HEARTBEAT, SYS_STATUS, BATTERY_STATUS, GLOBAL_POSITION_INT, EXTENDED_SYS_STATE,
HOME_POSITION, MISSION_CURRENT, SERVO_OUTPUT_RAW (the pump on SPRAY_SERVO), NAMED_VALUE_FLOAT
TANK_L (litres in the tank), MISSION_ITEM_REACHED, STATUSTEXT (events), CAMERA_FEEDBACK and
CAMERA_TRIGGER (each photo); mission upload and download with MISSION_ITEM_INT (MISSION_ITEM
accepted too), MISSION_CLEAR_ALL, MISSION_SET_CURRENT; COMMAND_LONG / COMMAND_INT:
COMPONENT_ARM_DISARM, NAV_TAKEOFF, NAV_LAND, NAV_RETURN_TO_LAUNCH, MISSION_START, DO_CHANGE_SPEED,
DO_REPOSITION (guided go-to), DO_SPRAYER, DO_SET_SERVO (sprayer), DO_SET_CAM_TRIGG_DIST, and
MAV_CMD_GROUND_CREW (mavlink_common: refilled tank, cleaned lens). Mission items: NAV_WAYPOINT,
NAV_TAKEOFF, NAV_LAND, NAV_RETURN_TO_LAUNCH, NAV_LOITER_TIME, DO_CHANGE_SPEED, DO_SPRAYER,
DO_SET_SERVO, DO_SET_CAM_TRIGG_DIST. Commands for another system id are ignored and logged.

The payload, per tick of the step loop (the mesh simulator's `Payload` is per FlyRoute and does
not fit a mission of single go-tos): with a trigger distance set and airborne, the camera fires
every trigger distance flown (a dirty lens takes none, as in payload.py); the pump runs while the
sprayer is commanded on, the vehicle airborne and the tank not empty. A pump switch sends the
streams at once, position first, so that a ground station sees where the swath starts and ends.
A failsafe or a failed mission item stops the payload, as the mesh simulator's route does.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

from harpia.schemas.telemetry import GeofenceViolation, VehicleEvent
from harpia.services.mesh.signals import StopOnSignal
from harpia.services.vehicle.dynamics import Reference
from harpia.services.vehicle.mavlink_common import (
    FRAMES,
    HOME_ALT_M,
    MAV_CMD_DO_SPRAYER,
    MAV_CMD_GROUND_CREW,
    PUMP_OFF_PWM,
    PUMP_ON_PWM,
    SPRAY_SERVO,
    TANK_VALUE,
    Log,
    Reader,
)
from harpia.services.vehicle.simulator import FAILSAFE_PCT, TICKS_PER_S, Activity, Fly, Result, Sim
from pymavlink.dialects.v20 import common as mav

MODES = ("landed", "takeoff", "hold", "mission", "guided", "rtl", "land", "failsafe")  # custom_mode index
UPLOAD_RETRY_S = 1.0
UPLOAD_RETRIES = 5
YAW_MIN_MPS = 0.5  # below this ground speed the heading keeps its last value (hovering, settling)
NAV_CMDS = (
    mav.MAV_CMD_NAV_WAYPOINT,
    mav.MAV_CMD_NAV_TAKEOFF,
    mav.MAV_CMD_NAV_LAND,
    mav.MAV_CMD_NAV_RETURN_TO_LAUNCH,
    mav.MAV_CMD_NAV_LOITER_TIME,
)


@dataclass(frozen=True)
class Item:
    seq: int
    frame: int
    command: int
    params: tuple[float, float, float, float]
    lat: float  # degrees
    lon: float
    alt: float
    autocontinue: int = 1


@dataclass
class Upload:
    count: int
    src: tuple[int, int]
    items: list[Item]
    last_request: float
    retries: int = 0


class MavVehicle:
    def __init__(
        self,
        sim: Sim,
        conn: Any,
        log: Log,
        sysid: int = 1,
        compid: int = 1,
        speedup: float = 1.0,
        stream_hz: float = 10.0,
    ) -> None:
        self.sim, self.conn, self.log = sim, conn, log
        self.m = conn.mav
        self.reader = Reader(conn, log)
        self.sysid, self.compid = sysid, compid
        self.speedup, self.stream_hz = speedup, stream_hz
        self.mission: list[Item] = []
        self.upload: Upload | None = None
        self.current = 0
        self.running = False  # executing the mission
        self.item_running: int | None = None
        self.speed = sim.profile.cruise_speed_mps
        self.spraying = False  # commanded (DO_SPRAYER / DO_SET_SERVO); the pump is sim.sprayer_on
        tank = sim.profile.tank
        # Like ArduPilot's sprayer, whose pump rate follows the ground speed to keep the dose per
        # area: the litres per metre flown are the profile's rate over the boom's swath (l/ha x m /
        # 10 000 m^2/ha). A goal's own rate_l_ha is not told to the vehicle (MAVLink has no command
        # for it; ArduPilot sets it by parameter), so the mesh's litres may differ by that ratio.
        self.dose_l_per_m = tank.rate_l_ha * tank.swath_m / 10_000.0
        self.trigger_m = 0.0  # DO_SET_CAM_TRIGG_DIST; 0: not triggered by distance
        self.since_m = 0.0  # flown since the last photo
        self.yaw_deg = 0.0  # heading of the camera's top edge: of the ground velocity, kept when slow
        self.home = (sim.body.px, sim.body.py)
        self.ignored = 0

    # ---- the loop ----

    def run(self, max_seconds: float = math.inf, stop: StopOnSignal | None = None) -> None:
        t0 = time.monotonic()
        tick0 = self.sim.ticks
        next_stream = next_beat = t0
        while (stop is None or not stop.is_set()) and time.monotonic() - t0 < max_seconds:
            for msg in self.reader.read():
                if self.sim.link_down():  # an injected link loss: nothing is received
                    self.sim.link_commands_lost += 1
                    continue
                self.handle(msg)
            now = time.monotonic()
            target = tick0 + int((now - t0) * self.speedup * TICKS_PER_S)
            n = 0
            while self.sim.ticks < target and n < 5000:
                self.step()
                n += 1
            if n == 5000:  # the machine cannot keep the pace: slip instead of catching up
                t0, tick0 = now, self.sim.ticks
            silent = self.sim.telemetry_blocked()  # an injected telemetry dropout: the link is mute
            if now >= next_beat:
                if not silent:
                    self.heartbeat()
                next_beat += 1.0
            if now >= next_stream:
                if not silent:
                    self.streams()
                next_stream = max(next_stream + 1.0 / self.stream_hz, now - 1.0)
            self.upload_timer(now)
            self.reader.wait(0.002)

    def step(self) -> None:
        sim = self.sim
        if sim.activity is None and sim.airborne:
            b = sim.body
            sim.start(
                Fly(Reference([(b.px, b.py, b.pz)], [], sim.profile.max_accel_mps2 * 0.5), "hold", hold_ticks=10**12)
            )
        odo, aborted = sim.odometer_m, sim.abort
        res = sim.tick()
        if sim.abort and not aborted:  # a failsafe took over: the payload stops with the route
            self.payload_off()
        self.payload_tick(sim.odometer_m - odo)
        for _, msg in sim.take():
            if isinstance(msg, VehicleEvent):
                sev = mav.MAV_SEVERITY_CRITICAL if msg.kind in ("failsafe", "fault") else mav.MAV_SEVERITY_INFO
                self.statustext(sev, f"{msg.kind}: {msg.text}")
            elif isinstance(msg, GeofenceViolation):
                self.statustext(mav.MAV_SEVERITY_EMERGENCY, f"geofence violation: {msg.zone}")
        if not sim.airborne and sim.at_base():  # the charging pad of a base
            cap = sim.profile.battery.capacity_pct
            sim.battery_pct = min(cap, sim.battery_pct + sim.profile.battery.recharge_pct_s / TICKS_PER_S)
        if res is not None:
            self.activity_done(res)

    def start(self, activity: Activity) -> None:
        self.sim.start(activity)

    # ---- payload ----

    def payload_tick(self, moved_m: float) -> None:
        """The metres of this tick: the tank spent by the pump, the camera's distance trigger."""
        sim, b = self.sim, self.sim.body
        line = sim.activity.heading_deg() if isinstance(sim.activity, Fly) else None
        if line is not None:
            self.yaw_deg = line  # the leg being flown: see Fly.heading_deg
        elif math.hypot(b.vx, b.vy) > YAW_MIN_MPS:
            self.yaw_deg = math.degrees(math.atan2(b.vx, b.vy)) % 360.0
        if sim.sprayer_on:
            sim.tank_l = max(0.0, sim.tank_l - self.dose_l_per_m * moved_m)
            sim.camera_clean = False  # spray drift on the lens, as on the mesh simulator
        self.update_pump()
        if self.trigger_m > 0.0 and sim.airborne:
            self.since_m += moved_m
            if self.since_m >= self.trigger_m:
                self.shoot()

    def set_trigger(self, dist_m: float, now: float) -> bool:
        """DO_SET_CAM_TRIGG_DIST: param1 the distance (0 stops), param3 = 1 fires once at once."""
        if not (math.isfinite(dist_m) and dist_m >= 0.0):
            return False
        self.trigger_m, self.since_m = dist_m, 0.0
        if now >= 0.5 and self.sim.airborne:
            self.shoot()
        return True

    def shoot(self) -> None:
        sim, b = self.sim, self.sim.body
        self.since_m = 0.0
        if not sim.camera_clean:  # a dirty lens: the image would be unusable, none is counted
            return
        index = sim.photos
        sim.photos += 1
        if sim.link_down():
            return
        lon, lat = sim.to_wgs84(b.px, b.py)  # where the camera was, as the mesh simulator's Photo
        t_us = int(sim.t * 1e6)
        alt = max(0.0, b.pz)
        focal = sim.profile.camera.focal_mm
        lat7, lon7 = round(lat * 1e7), round(lon * 1e7)
        # target_system 0 (a broadcast, as ArduPilot sends it), camera 0, no roll/pitch (a gimbal
        # holds it nadir), flags 0 (CAMERA_FEEDBACK_PHOTO); completed_captures counts every photo.
        self.m.camera_feedback_send(
            t_us, 0, 0, index, lat7, lon7, HOME_ALT_M + alt, alt, 0.0, 0.0, self.yaw_deg, focal, 0, sim.photos
        )
        self.m.camera_trigger_send(t_us, index)  # PX4's report of the same shot

    def set_spraying(self, on: bool) -> None:
        self.spraying = on
        self.update_pump()

    def update_pump(self) -> None:
        sim = self.sim
        if sim.sprayer_on and sim.tank_l <= 0.0:
            self.statustext(mav.MAV_SEVERITY_INFO, "tank empty: sprayer off")
        on = self.spraying and sim.airborne and sim.tank_l > 0.0
        if on != sim.sprayer_on:
            sim.sprayer_on = on
            if not sim.telemetry_blocked():
                self.streams()  # the position, then the pump: where the swath starts or ends

    def payload_off(self) -> None:
        self.trigger_m = 0.0
        self.set_spraying(False)

    # ---- outgoing ----

    def statustext(self, severity: int, text: str) -> None:
        self.log("info", text)
        if not self.sim.link_down():
            self.m.statustext_send(severity, text[:50].encode())

    def mode_index(self) -> int:
        return MODES.index(self.sim.mode())

    def heartbeat(self) -> None:
        sim = self.sim
        base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_GUIDED_ENABLED
        if sim.armed:
            base |= mav.MAV_MODE_FLAG_SAFETY_ARMED
        if self.running:
            base |= mav.MAV_MODE_FLAG_AUTO_ENABLED
        status = mav.MAV_STATE_ACTIVE if sim.airborne else mav.MAV_STATE_STANDBY
        if sim.abort:
            status = mav.MAV_STATE_CRITICAL
        self.m.heartbeat_send(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_GENERIC, base, self.mode_index(), status)
        hlon, hlat = self.sim.fmap.to_wgs84(*self.home)
        self.m.home_position_send(
            int(hlat * 1e7), int(hlon * 1e7), 0, 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0
        )

    def streams(self) -> None:
        sim, b = self.sim, self.sim.body
        tel = sim.telemetry()  # with GPS noise, if a fault injected it
        tboot = int(sim.t * 1000)
        hdg = int((math.degrees(math.atan2(b.vx, b.vy)) % 360.0) * 100) if math.hypot(b.vx, b.vy) > 0.2 else 65535
        # The tank first, the pump last: a ground station that samples on a position (the bridge,
        # which may read a burst in two halves) has the litres of that moment, and one that
        # samples on a pump switch has the position and litres of the switch.
        self.m.named_value_float_send(tboot, TANK_VALUE.encode(), sim.tank_l)
        self.m.global_position_int_send(
            tboot,
            round(tel.lat * 1e7),
            round(tel.lon * 1e7),
            int(b.pz * 1000),
            int(b.pz * 1000),
            int(b.vy * 100),
            int(b.vx * 100),
            int(-b.vz * 100),
            hdg,
        )
        cells = sim.profile.battery.cells
        mv = int(tel.voltage_v * 1000)
        rem = round(sim.battery_pct)
        sensors = mav.MAV_SYS_STATUS_SENSOR_BATTERY | mav.MAV_SYS_STATUS_SENSOR_GPS
        self.m.sys_status_send(sensors, sensors, sensors, 100, mv, -1, rem, 0, 0, 0, 0, 0, 0)
        per_cell = [mv // cells] * min(cells, 10) + [65535] * (10 - min(cells, 10))
        self.m.battery_status_send(
            0, mav.MAV_BATTERY_FUNCTION_ALL, mav.MAV_BATTERY_TYPE_LION, 32767, per_cell, -1, -1, -1, rem
        )
        mode = sim.mode()
        landed = (
            mav.MAV_LANDED_STATE_ON_GROUND
            if not sim.airborne
            else mav.MAV_LANDED_STATE_TAKEOFF
            if mode == "takeoff"
            else mav.MAV_LANDED_STATE_LANDING
            if mode in ("land", "failsafe")
            else mav.MAV_LANDED_STATE_IN_AIR
        )
        self.m.extended_sys_state_send(mav.MAV_VTOL_STATE_UNDEFINED, landed)
        state = (
            mav.MISSION_STATE_NO_MISSION
            if not self.mission
            else mav.MISSION_STATE_ACTIVE
            if self.running
            else mav.MISSION_STATE_COMPLETE
            if self.current >= len(self.mission)
            else mav.MISSION_STATE_NOT_STARTED
        )
        self.m.mission_current_send(min(self.current, max(len(self.mission) - 1, 0)), len(self.mission), state)
        servos = [0] * 16  # 0: channel not used
        servos[SPRAY_SERVO - 1] = PUMP_ON_PWM if sim.sprayer_on else PUMP_OFF_PWM
        self.m.servo_output_raw_send((tboot * 1000) % 2**32, 0, *servos)

    # ---- incoming ----

    def for_me(self, msg: Any) -> bool:
        ts = getattr(msg, "target_system", 0)
        tc = getattr(msg, "target_component", 0)
        if ts not in (0, self.sysid) or tc not in (0, self.compid, mav.MAV_COMP_ID_ALL):
            self.ignored += 1
            self.log("warning", f"ignored {msg.get_type()} for system {ts} component {tc} (I am {self.sysid})")
            return False
        return True

    def handle(self, msg: Any) -> None:
        t = msg.get_type()
        if t in ("HEARTBEAT", "RADIO_STATUS", "STATUSTEXT", "MISSION_CURRENT"):
            return
        if not self.for_me(msg):
            return
        try:
            if t in ("COMMAND_LONG", "COMMAND_INT"):
                self.command(msg)
            elif t == "MISSION_COUNT":
                self.on_count(msg)
            elif t in ("MISSION_ITEM_INT", "MISSION_ITEM"):
                self.on_item(msg)
            elif t == "MISSION_REQUEST_LIST":
                self.m.mission_count_send(msg.get_srcSystem(), msg.get_srcComponent(), len(self.mission))
            elif t in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
                self.send_item(msg)
            elif t == "MISSION_CLEAR_ALL":
                self.mission, self.current, self.running = [], 0, False
                self.m.mission_ack_send(msg.get_srcSystem(), msg.get_srcComponent(), mav.MAV_MISSION_ACCEPTED)
            elif t == "MISSION_SET_CURRENT" and 0 <= msg.seq < len(self.mission):
                self.current = msg.seq
                self.streams()
        except (ValueError, OverflowError, TypeError) as e:  # nonsense field values must not crash
            self.log("warning", f"ignored {t}: {e}")

    def ack(self, msg: Any, result: int, why: str = "") -> None:
        self.m.command_ack_send(msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())
        if why:
            self.statustext(mav.MAV_SEVERITY_WARNING, f"cmd {msg.command} denied: {why}")

    def command(self, msg: Any) -> None:
        c, sim = msg.command, self.sim
        p = [msg.param1, msg.param2, msg.param3, msg.param4]
        if msg.get_type() == "COMMAND_INT":
            lat, lon, alt = msg.x / 1e7, msg.y / 1e7, msg.z
        else:
            lat, lon, alt = msg.param5, msg.param6, msg.param7
        ok, denied = mav.MAV_RESULT_ACCEPTED, mav.MAV_RESULT_DENIED
        if c == mav.MAV_CMD_COMPONENT_ARM_DISARM:
            if p[0] >= 0.5:
                if sim.motor_failed or sim.battery_pct <= FAILSAFE_PCT:
                    return self.ack(msg, denied, "motor failure" if sim.motor_failed else "battery low")
                sim.armed = True
            else:
                if sim.airborne and int(p[1]) != 21196:
                    return self.ack(msg, denied, "airborne")
                sim.armed = False
            return self.ack(msg, ok)
        if c == mav.MAV_CMD_NAV_TAKEOFF:
            why = self.takeoff(alt if alt > 0 else sim.profile.transit_alt_m)
            self.running = False
            return self.ack(msg, denied if why else ok, why)
        if c == mav.MAV_CMD_NAV_LAND:
            if not sim.airborne:
                return self.ack(msg, denied, "not airborne")
            self.running = False
            self.land_here()
            return self.ack(msg, ok)
        if c == mav.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            why = self.rtl()
            if not why:
                self.running = False
            return self.ack(msg, denied if why else ok, why)
        if c == mav.MAV_CMD_MISSION_START:
            first = int(p[0]) if 0 < p[0] < len(self.mission) else 0
            if not self.mission:
                return self.ack(msg, denied, "no mission")
            if not sim.armed:
                return self.ack(msg, denied, "not armed")
            self.running, self.current = True, first
            self.ack(msg, ok)
            self.next_item()
            return None
        if c == mav.MAV_CMD_DO_CHANGE_SPEED:
            return self.ack(msg, ok if self.set_speed(p[1]) else denied, "" if p[1] > 0 else "bad speed")
        if c in (MAV_CMD_DO_SPRAYER, mav.MAV_CMD_DO_SET_SERVO):
            if c == mav.MAV_CMD_DO_SET_SERVO and int(p[0]) != SPRAY_SERVO:
                return self.ack(msg, mav.MAV_RESULT_UNSUPPORTED)
            self.set_spraying(p[0] >= 0.5 if c == MAV_CMD_DO_SPRAYER else p[1] > 1500)
            return self.ack(msg, ok)
        if c == mav.MAV_CMD_DO_SET_CAM_TRIGG_DIST:
            if not self.set_trigger(p[0], p[2]):
                return self.ack(msg, denied, f"bad trigger distance {p[0]}")
            return self.ack(msg, ok)
        if c == MAV_CMD_GROUND_CREW:
            if sim.airborne:
                return self.ack(msg, denied, "airborne")
            if p[0] >= 0.0:  # NaN compares False: no refill
                sim.tank_l = min(p[0], sim.profile.tank.capacity_l)
            if p[1] >= 0.5:
                sim.camera_clean = True
            if not sim.telemetry_blocked():
                self.streams()  # the new level goes out before the ack
            return self.ack(msg, ok)
        if c == mav.MAV_CMD_DO_REPOSITION:
            if p[0] > 0:
                self.set_speed(p[0])
            why = self.goto(lat, lon, alt if alt > 0 else sim.body.pz, "guided")
            if not why:
                self.running = False
            return self.ack(msg, denied if why else ok, why)
        return self.ack(msg, mav.MAV_RESULT_UNSUPPORTED)

    def set_speed(self, v: float) -> bool:
        if 0 < v <= self.sim.profile.max_speed_mps:
            self.speed = v
            return True
        return False

    # ---- actions ----

    def takeoff(self, alt: float) -> str:
        sim = self.sim
        if sim.motor_failed:
            return "motor failure"
        if not sim.armed:
            return "not armed"
        if sim.airborne:
            return "already airborne"
        sim.airborne = True
        self.start(Fly(sim.route_reference([], sim.profile.climb_speed_mps, alt, land=False), "takeoff"))
        return ""

    def land_here(self) -> None:
        sim = self.sim
        self.start(
            Fly(sim.route_reference([], sim.profile.climb_speed_mps, sim.body.pz, land=True), "land", lands=True)
        )

    def goto(self, lat: float, lon: float, alt: float, mode: Any, land: bool = False) -> str:
        sim = self.sim
        if not sim.airborne:
            return "not airborne"
        if not (math.isfinite(lat) and math.isfinite(lon) and -90 <= lat <= 90 and -180 <= lon <= 180):
            return "bad position"
        xy = sim.fmap.to_local(lon, lat)
        b = sim.body
        problem: str = sim.fence.route_problem([(b.px, b.py), xy])
        if problem:
            return problem
        self.start(Fly(sim.route_reference([xy], self.speed, max(alt, 1.0), land=land), mode, lands=land))
        return ""

    def rtl(self) -> str:
        sim = self.sim
        if not sim.airborne:
            return "not airborne"
        hlon, hlat = sim.fmap.to_wgs84(*self.home)
        return self.goto(hlat, hlon, max(sim.body.pz, sim.profile.transit_alt_m), "rtl", land=True)

    def activity_done(self, res: Result) -> None:
        ok, why = res
        if not ok:
            self.statustext(mav.MAV_SEVERITY_WARNING, why)
        if self.running and self.item_running is not None:
            if not ok:
                self.running = False
                self.item_running = None
                self.payload_off()
                return
            if not self.sim.link_down():
                self.m.mission_item_reached_send(self.item_running)
            self.current = self.item_running + 1
            self.item_running = None
            self.next_item()

    def next_item(self) -> None:
        """Run mission items from `current` until one starts an activity (or the mission ends)."""
        sim = self.sim
        while self.running and self.current < len(self.mission):
            it = self.mission[self.current]
            c, why = it.command, ""
            if c == mav.MAV_CMD_DO_CHANGE_SPEED:
                self.set_speed(it.params[1])
            elif c == MAV_CMD_DO_SPRAYER:
                self.set_spraying(it.params[0] >= 0.5)
            elif c == mav.MAV_CMD_DO_SET_SERVO and int(it.params[0]) == SPRAY_SERVO:
                self.set_spraying(it.params[1] > 1500)
            elif c == mav.MAV_CMD_DO_SET_CAM_TRIGG_DIST:
                if not self.set_trigger(it.params[0], it.params[2]):
                    why = f"bad trigger distance {it.params[0]}"
            elif c == mav.MAV_CMD_NAV_TAKEOFF:
                if not sim.airborne:
                    why = self.takeoff(it.alt if it.alt > 0 else sim.profile.transit_alt_m)
                    if not why:
                        self.item_running = it.seq
                        return
                else:
                    self.m.mission_item_reached_send(it.seq)
            elif c == mav.MAV_CMD_NAV_WAYPOINT:
                why = self.goto(it.lat, it.lon, it.alt, "mission")
            elif c == mav.MAV_CMD_NAV_LAND:
                if it.lat == 0.0 and it.lon == 0.0:
                    if not sim.airborne:
                        why = "not airborne"
                    else:
                        self.land_here()
                else:
                    why = self.goto(it.lat, it.lon, sim.body.pz, "land", land=True)
            elif c == mav.MAV_CMD_NAV_RETURN_TO_LAUNCH:
                why = self.rtl()
            elif c == mav.MAV_CMD_NAV_LOITER_TIME:
                b = sim.body
                n = max(1, int(it.params[0] * TICKS_PER_S))
                self.start(
                    Fly(Reference([(b.px, b.py, b.pz)], [], sim.profile.max_accel_mps2 * 0.5), "mission", hold_ticks=n)
                )
            else:
                self.statustext(mav.MAV_SEVERITY_WARNING, f"mission item {it.seq}: command {c} skipped")
            if why:
                self.statustext(mav.MAV_SEVERITY_WARNING, f"mission item {it.seq}: {why}; mission paused")
                self.running = False
                self.payload_off()
                return
            if c in NAV_CMDS and c != mav.MAV_CMD_NAV_TAKEOFF:
                self.item_running = it.seq
                return
            self.current += 1
        if self.running:
            self.running = False
            self.statustext(mav.MAV_SEVERITY_INFO, "mission complete")
            self.streams()

    # ---- mission upload / download ----

    def on_count(self, msg: Any) -> None:
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if getattr(msg, "mission_type", 0) != mav.MAV_MISSION_TYPE_MISSION:
            self.m.mission_ack_send(*src, mav.MAV_MISSION_UNSUPPORTED, msg.mission_type)
            return
        if msg.count == 0:
            self.mission, self.current, self.running = [], 0, False
            self.m.mission_ack_send(*src, mav.MAV_MISSION_ACCEPTED)
            return
        if msg.count > 1000:
            self.m.mission_ack_send(*src, mav.MAV_MISSION_NO_SPACE)
            return
        self.upload = Upload(msg.count, src, [], time.monotonic())
        self.m.mission_request_int_send(*src, 0)

    def on_item(self, msg: Any) -> None:
        up = self.upload
        if up is None:
            return
        if msg.seq != len(up.items):  # a duplicate or a gap: ask again for the one we need
            self.m.mission_request_int_send(*up.src, len(up.items))
            return
        if msg.frame not in FRAMES and msg.command in NAV_CMDS and msg.command != mav.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self.upload = None
            self.m.mission_ack_send(*up.src, mav.MAV_MISSION_UNSUPPORTED_FRAME)
            return
        scale = 1e7 if msg.get_type() == "MISSION_ITEM_INT" else 1.0
        up.items.append(
            Item(
                msg.seq,
                msg.frame,
                msg.command,
                (msg.param1, msg.param2, msg.param3, msg.param4),
                msg.x / scale,
                msg.y / scale,
                msg.z,
                msg.autocontinue,
            )
        )
        up.last_request, up.retries = time.monotonic(), 0
        if len(up.items) < up.count:
            self.m.mission_request_int_send(*up.src, len(up.items))
            return
        self.upload = None
        problem = self.check_mission(up.items)
        if problem:
            self.statustext(mav.MAV_SEVERITY_WARNING, f"mission rejected: {problem}")
            self.m.mission_ack_send(*up.src, mav.MAV_MISSION_DENIED)
            return
        self.mission, self.current, self.running, self.item_running = up.items, 0, False, None
        self.m.mission_ack_send(*up.src, mav.MAV_MISSION_ACCEPTED)

    def check_mission(self, items: list[Item]) -> str:
        pts = [
            self.sim.fmap.to_local(it.lon, it.lat)
            for it in items
            if it.command in (mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_CMD_NAV_LAND) and (it.lat or it.lon)
        ]
        if not pts:
            return ""
        problem: str = self.sim.fence.route_problem(pts)
        return problem

    def upload_timer(self, now: float) -> None:
        up = self.upload
        if up is None or now - up.last_request < UPLOAD_RETRY_S:
            return
        if up.retries >= UPLOAD_RETRIES:
            self.log("warning", f"mission upload abandoned after {up.retries} retries")
            self.m.mission_ack_send(*up.src, mav.MAV_MISSION_OPERATION_CANCELLED)
            self.upload = None
            return
        up.retries += 1
        up.last_request = now
        self.m.mission_request_int_send(*up.src, len(up.items))

    def send_item(self, msg: Any) -> None:
        if not 0 <= msg.seq < len(self.mission):
            self.m.mission_ack_send(msg.get_srcSystem(), msg.get_srcComponent(), mav.MAV_MISSION_INVALID_SEQUENCE)
            return
        it = self.mission[msg.seq]
        self.m.mission_item_int_send(
            msg.get_srcSystem(),
            msg.get_srcComponent(),
            it.seq,
            it.frame,
            it.command,
            int(it.seq == self.current),
            it.autocontinue,
            *it.params,
            round(it.lat * 1e7),
            round(it.lon * 1e7),
            it.alt,
        )
