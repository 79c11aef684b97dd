"""The bridge's MAVLink side: follows one autopilot (any MAVLink 2 vehicle: `harpia sim`, PX4,
ArduPilot) and drives it through the standard microservices (command, mission upload).

`VehicleLink.pump()` reads what arrived and updates a mirror `Sim` (position, velocity, battery,
armed, airborne, payload), so that the mesh side can reuse the simulator's checks and telemetry
fields. Nothing here blocks longer than the timeout it is given; a silent link is reported, not
fatal.

The payload as autopilots report it: each photo is a CAMERA_FEEDBACK (ArduPilot: where, how
high, yaw) or, from a vehicle that never sends one, a CAMERA_TRIGGER (PX4: only a time and a
sequence number; the photo is placed where the vehicle last reported itself). The pump is the
PWM of SPRAY_SERVO in SERVO_OUTPUT_RAW (> 1500: on). The tank is the vehicle's NAMED_VALUE_FLOAT
TANK_L when it sends one (`harpia sim`); else the bridge spends the route's litres per metre
between position reports while the pump runs, as the mesh simulator does.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from typing import Any

from harpia.schemas.telemetry import Photo
from harpia.services.vehicle import battery
from harpia.services.vehicle.mavlink_common import SPRAY_SERVO, TANK_VALUE, Log, Reader
from harpia.services.vehicle.simulator import Sim
from pymavlink.dialects.v20 import common as mav

LINK_TIMEOUT_S = 3.0  # wall seconds without a message: link lost
ACK_TIMEOUT_S = 1.0
RETRIES = 3
ARDUPILOT_GUIDED = 4  # ArduCopter custom modes
ARDUPILOT_AUTO = 3


class VehicleLink:
    def __init__(
        self,
        conn: Any,
        mirror: Sim,
        log: Log,
        target_system: int = 0,
        on_status: Callable[[str], None] | None = None,
        link_timeout_s: float = LINK_TIMEOUT_S,
    ) -> None:
        self.conn, self.m = conn, conn.mav
        self.mirror, self.log = mirror, log
        self.reader = Reader(conn, log)
        self.target = target_system  # 0: the first vehicle that sends a heartbeat
        self.link_timeout_s = link_timeout_s
        self.autopilot = mav.MAV_AUTOPILOT_GENERIC
        self.on_status = on_status
        self.t = 0.0  # the vehicle's clock (time_boot_ms), seconds
        self.last_rx = 0.0  # wall clock of the last message from the vehicle
        self.landed_state = mav.MAV_LANDED_STATE_UNDEFINED
        self.reached: list[int] = []
        self.acks: dict[int, int] = {}
        self.mission_msgs: deque[Any] = deque()
        self.positions = 0  # GLOBAL_POSITION_INT received
        self.sys_mv = 0
        self.remaining = -1
        self.last_beat = 0.0
        self.on_photo: Callable[[Photo], None] | None = None
        # Called on a pump switch with the new state, the mirror's sprayer_on still the old one
        # (the bridge samples the sprayed side); without it the mirror is just updated.
        self.on_sprayer: Callable[[bool], None] | None = None
        self.tank_reported = False  # the vehicle sends TANK_VALUE: it is the tank's truth
        self.feedback_seen = False  # the vehicle sends CAMERA_FEEDBACK: CAMERA_TRIGGER is a duplicate
        self.spray_l_per_m = 0.0  # the route's dose, for the tank estimate without TANK_VALUE

    # ---- reading ----

    def up(self) -> bool:
        return self.last_rx > 0 and time.monotonic() - self.last_rx < self.link_timeout_s

    def pump(self, timeout: float = 0.0) -> int:
        """Read what arrived (waiting up to `timeout` for the first message); returns how many."""
        now = time.monotonic()
        if now - self.last_beat >= 1.0:  # a ground station announces itself at 1 Hz
            self.last_beat = now
            self.m.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, mav.MAV_STATE_ACTIVE)
        deadline = now + timeout
        n = 0
        while True:
            msgs = self.reader.read()
            for msg in msgs:
                n += self.take(msg)
            left = deadline - time.monotonic()
            if msgs or left <= 0:
                return n
            self.reader.wait(min(left, 0.002))

    def take(self, msg: Any) -> int:
        t = msg.get_type()
        src = msg.get_srcSystem()
        if t == "HEARTBEAT":
            if msg.type == mav.MAV_TYPE_GCS:
                return 0
            if self.target == 0:
                self.target = src
                self.autopilot = msg.autopilot
                self.log("info", f"following vehicle {src} (autopilot {msg.autopilot}, type {msg.type})")
        if src != self.target or self.target == 0:
            return 0
        self.last_rx = time.monotonic()
        s = self.mirror
        if t == "HEARTBEAT":
            s.armed = bool(msg.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
        elif t == "GLOBAL_POSITION_INT":
            self.t = max(self.t, msg.time_boot_ms / 1000.0)
            s.ticks = round(self.t * 10)
            b = s.body
            x, y = s.fmap.to_local(msg.lon / 1e7, msg.lat / 1e7)
            if self.positions:
                moved = math.hypot(x - b.px, y - b.py)
                s.odometer_m += moved
                if s.sprayer_on and not self.tank_reported:
                    self.set_tank(s.tank_l - self.spray_l_per_m * moved)
            b.px, b.py, b.pz = x, y, msg.relative_alt / 1000.0
            b.vx, b.vy, b.vz = msg.vy / 100.0, msg.vx / 100.0, -msg.vz / 100.0  # NED -> ENU
            self.positions += 1
        elif t == "SYS_STATUS":
            self.sys_mv, self.remaining = msg.voltage_battery, msg.battery_remaining
            s.battery_pct = self.battery_pct()
        elif t == "BATTERY_STATUS":
            cells = [v for v in msg.voltages if v != 65535]
            if cells and not self.sys_mv:
                self.sys_mv = sum(cells) if len(cells) > 1 else cells[0]
            if msg.battery_remaining >= 0:
                self.remaining = msg.battery_remaining
            s.battery_pct = self.battery_pct()
        elif t == "EXTENDED_SYS_STATE":
            self.landed_state = msg.landed_state
            if msg.landed_state != mav.MAV_LANDED_STATE_UNDEFINED:
                s.airborne = msg.landed_state != mav.MAV_LANDED_STATE_ON_GROUND
        elif t == "MISSION_ITEM_REACHED":
            self.reached.append(msg.seq)
        elif t == "COMMAND_ACK":
            self.acks[msg.command] = msg.result
        elif t in ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"):
            self.mission_msgs.append(msg)
        elif t == "STATUSTEXT" and self.on_status is not None:
            self.on_status(msg.text)
        elif t == "NAMED_VALUE_FLOAT" and msg.name == TANK_VALUE:
            self.tank_reported = True
            self.set_tank(msg.value)
        elif t == "SERVO_OUTPUT_RAW" and msg.port == 0:
            pwm = getattr(msg, f"servo{SPRAY_SERVO}_raw", 0)  # a MAVLink 2 extension field
            on = pwm > 1500
            if on != s.sprayer_on:
                if self.on_sprayer is not None:
                    self.on_sprayer(on)
                s.sprayer_on = on
        elif t == "CAMERA_FEEDBACK":
            self.feedback_seen = True
            lon, lat, hdg = msg.lng / 1e7, msg.lat / 1e7, round(msg.yaw % 360.0, 3)  # float32 fields
            self.photo(Photo(index=msg.img_idx, lon=lon, lat=lat, alt_m=round(msg.alt_rel, 3), heading_deg=hdg))
        elif t == "CAMERA_TRIGGER" and not self.feedback_seen:
            b = s.body
            lon, lat = s.fmap.to_wgs84(b.px, b.py)
            heading = round(math.degrees(math.atan2(b.vx, b.vy)) % 360.0, 3)
            self.photo(Photo(index=msg.seq, lon=lon, lat=lat, alt_m=round(max(0.0, b.pz), 3), heading_deg=heading))
        return 1

    def set_tank(self, litres: float) -> None:
        s = self.mirror
        s.tank_l = max(0.0, litres) if math.isfinite(litres) else s.tank_l
        if s.tank_l <= 0.0:
            s.tank_agent = ""  # empty: no agent left in it (as the mesh simulator's payload says)

    def photo(self, p: Photo) -> None:
        self.mirror.photos = max(self.mirror.photos, p.index + 1)
        if self.on_photo is not None:
            self.on_photo(p)

    def battery_pct(self) -> float:
        """The autopilot's integer percentage, refined by the pack voltage through the inverse of
        the Li-ion curve when the two agree (the simulator); else the autopilot's own estimate."""
        cells = self.mirror.profile.battery.cells
        by_v = battery.soc_from_voltage(self.sys_mv / 1000.0, cells) if self.sys_mv > 0 else -1.0
        if self.remaining < 0:
            return max(0.0, by_v)
        if by_v >= 0 and abs(by_v - self.remaining) <= 1.0:
            return by_v
        return float(self.remaining)

    # ---- commands ----

    def command(self, cmd: int, *params: float, wait: float = ACK_TIMEOUT_S) -> int:
        """COMMAND_LONG with retries (confirmation counts up); the MAV_RESULT, or -1 on no answer."""
        p = [*params, *[0.0] * (7 - len(params))]
        self.acks.pop(cmd, None)
        for confirmation in range(RETRIES):
            self.m.command_long_send(self.target, 1, cmd, confirmation, *p)
            deadline = time.monotonic() + wait
            while time.monotonic() < deadline:
                self.pump(0.01)
                if cmd in self.acks:
                    return self.acks.pop(cmd)
        return -1

    def guided(self) -> None:
        """ArduPilot takes off and goes to only in GUIDED; PX4 and the Harpia sim need nothing."""
        if self.autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA:
            self.command(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, ARDUPILOT_GUIDED)

    def upload(self, items: list[tuple[int, int, tuple[float, float, float, float], float, float, float]]) -> str:
        """Mission upload (MISSION_COUNT, then MISSION_ITEM_INT per request); '' or the failure.
        An item: (command, frame, params, lat, lon, alt)."""
        self.mission_msgs.clear()
        for _ in range(RETRIES):
            self.m.mission_count_send(self.target, 1, len(items))
            deadline = time.monotonic() + 1.5
            while time.monotonic() < deadline:
                self.pump(0.005)
                while self.mission_msgs:
                    msg = self.mission_msgs.popleft()
                    if msg.get_type() == "MISSION_ACK":
                        if msg.type == mav.MAV_MISSION_ACCEPTED:
                            return ""
                        return f"mission upload refused by the autopilot (MAV_MISSION_RESULT {msg.type})"
                    if not 0 <= msg.seq < len(items):
                        continue
                    c, frame, prm, lat, lon, alt = items[msg.seq]
                    self.m.mission_item_int_send(
                        self.target,
                        1,
                        msg.seq,
                        frame,
                        c,
                        int(msg.seq == 0),
                        1,
                        *prm,
                        round(lat * 1e7),
                        round(lon * 1e7),
                        alt,
                    )
                    deadline = time.monotonic() + 1.5
        return "mission upload timed out"
