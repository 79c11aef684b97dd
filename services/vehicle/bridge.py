"""The MAVLink bridge: the vehicle service's mesh protocol, flown by a real (or SITL) autopilot.

`python -m harpia.services.vehicle.bridge [common options] --mavlink URL [--mavlink-key HEX]
[--telemetry-hz H] [--target-system N]`. Same topics, same messages, same order as the simulated
vehicle service: per command one Telemetry, the CommandAck (rejections by the simulator's own
checks, on a mirror of the vehicle), then Telemetry at the rate of the vehicle's clock, events,
a last Telemetry and the CommandDone. Routes become mission uploads + MAV_CMD_MISSION_START;
take-off, landing and arming are COMMAND_LONGs. `t` is the vehicle's clock (time_boot_ms).

The payload as a ground station flies it: a survey route switches the camera with
MAV_CMD_DO_SET_CAM_TRIGG_DIST (trigger_m, firing once at once; 0 after) around each working
stretch, a spray route the pump with DO_SET_SERVO on SPRAY_SERVO; each CAMERA_FEEDBACK becomes a
Photo, each pump switch a Telemetry sample on the sprayed side (bridge_autopilot.py reads them).
The tank is the vehicle's report when it makes one (`harpia sim`), else the bridge's estimate;
which agent is in it, and whether the lens is clean, are the bridge's bookkeeping as on the
simulator. A refill or a lens cleaning is reported to a vehicle that reports its tank with
MAV_CMD_GROUND_CREW (mavlink_common.py), so that the simulated drone's tank is full too.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from typing import Any, cast

import msgspec
from harpia.schemas import topics as reg
from harpia.schemas.errors import HarpiaError
from harpia.schemas.geo import FarmMap
from harpia.schemas.mission import LogMessage
from harpia.schemas.telemetry import FlightMode, GeofenceViolation, Photo, VehicleEvent
from harpia.schemas.topics import LOG
from harpia.schemas.vehicle import (
    Arm,
    CleanCamera,
    CommandAck,
    CommandDone,
    FlyRoute,
    Hold,
    Land,
    Recharge,
    RefillTank,
    ReturnToBase,
    Takeoff,
)
from harpia.services.mesh.bus import Bus, DecodeFailure, decode_envelope
from harpia.services.mesh.shell import ServiceContext, common_parser
from harpia.services.mesh.zenoh_bus import ZenohBus
from harpia.services.vehicle.bridge_autopilot import VehicleLink
from harpia.services.vehicle.commands import plan
from harpia.services.vehicle.core import COMMAND, REPLY, TELEMETRY
from harpia.services.vehicle.mavlink_common import (
    MAV_CMD_GROUND_CREW,
    PUMP_OFF_PWM,
    PUMP_ON_PWM,
    SPRAY_SERVO,
    LogLevel,
    open_link,
    parse_key,
)
from harpia.services.vehicle.simulator import EventKind, Ground, Result, Sim, make_sim
from harpia.services.vehicle.wind import WindConfig
from pymavlink.dialects.v20 import common as mav

LINK_GIVE_UP_S = 30.0  # wall seconds after the link is declared lost before the command in flight fails
MIN_WAIT_WALL_S = 5.0  # a timeout on the vehicle's clock also needs this much wall time (fast SITL)
REL = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
Item = tuple[int, int, tuple[float, float, float, float], float, float, float]


class Bridge:
    def __init__(
        self, bus: Bus, link: VehicleLink, mirror: Sim, telemetry_hz: float, give_up_s: float = LINK_GIVE_UP_S
    ) -> None:
        self.bus, self.link, self.mirror = bus, link, mirror
        self.give_up_s = give_up_s
        self.period = 1.0 / telemetry_hz
        self.next_tel = 0.0
        self.seq: dict[str, int] = {}
        self.mode: FlightMode = "landed"
        self.link_was_up = False
        link.on_status = self.status
        link.on_photo = self.photo
        link.on_sprayer = self.sprayer

    # ---- publishing ----

    def publish(self, topic: str, msg: msgspec.Struct) -> None:
        n = self.seq.get(topic, 0)
        self.seq[topic] = n + 1
        stamped = msgspec.structs.replace(msg, t=self.link.t, seq=n, uav=self.bus.uav)
        self.bus.publish(reg.topic(topic), stamped)

    def log(self, level: LogLevel, text: str) -> None:
        self.publish(LOG, LogMessage(level=level, service="vehicle", text=text))
        print(f"[vehicle-bridge] {level}: {text}", file=sys.stderr, flush=True)

    def telemetry(self) -> None:
        tel = self.mirror.telemetry()
        volts = self.link.sys_mv / 1000.0 if self.link.sys_mv > 0 else tel.voltage_v
        mode: FlightMode = self.mode if self.mirror.airborne else "landed"
        self.publish(
            TELEMETRY, msgspec.structs.replace(tel, mode=mode, voltage_v=volts, wind_east_mps=0.0, wind_north_mps=0.0)
        )

    def status(self, text: str) -> None:
        """STATUSTEXT from the vehicle -> events (the Harpia sim prefixes the event's kind)."""
        kind = text.split(":", 1)[0]
        if text.startswith("geofence violation: "):
            s = self.mirror
            lon, lat = s.fmap.to_wgs84(s.body.px, s.body.py)
            self.publish(TELEMETRY, GeofenceViolation(lon=lon, lat=lat, zone=text.split(": ", 1)[1]))
        elif kind in ("fault", "failsafe", "low_battery", "landed"):
            # the membership test is what makes it an EventKind; mypy does not narrow str by `in`
            self.publish(TELEMETRY, VehicleEvent(kind=cast(EventKind, kind), text=text.split(": ", 1)[-1]))
        else:
            self.publish(TELEMETRY, VehicleEvent(kind="info", text=text))

    def photo(self, p: Photo) -> None:
        self.publish(TELEMETRY, p)

    def sprayer(self, on: bool) -> None:
        """The pump switched: a sample on the sprayed side (after on, before off), where the vehicle
        reported itself with the switch, so that the swath ends where it did (as the simulator)."""
        s = self.mirror
        if on:
            s.sprayer_on = True
        if self.link.positions:
            self.telemetry()
        s.sprayer_on = on

    def pump(self, timeout: float) -> None:
        self.link.pump(timeout)
        up = self.link.up()
        if up != self.link_was_up:
            self.link_was_up = up
            self.publish(
                TELEMETRY,
                VehicleEvent(kind="link_restored" if up else "link_lost", text="MAVLink " + ("up" if up else "silent")),
            )
        if up and self.link.positions and self.link.t >= self.next_tel:
            self.telemetry()
            self.next_tel = self.link.t + self.period

    # ---- commands ----

    def wait(self, done: Callable[[], bool], vehicle_s: float, what: str) -> Result:
        """Pump until `done()`; fails after `vehicle_s` of the vehicle's clock or a dead link."""
        import time

        t_end = self.link.t + vehicle_s
        wall_min = time.monotonic() + MIN_WAIT_WALL_S
        silent_since = None
        while not done():
            self.pump(0.01)
            if self.link.t > t_end and time.monotonic() > wall_min:
                return (False, f"timeout: {what} not done after {vehicle_s:.0f} s")
            if not self.link.up():
                silent_since = silent_since or time.monotonic()
                silent = time.monotonic() - self.link.last_rx
                if time.monotonic() - silent_since > self.give_up_s:
                    return (
                        False,
                        f"link lost for {silent:.1f} s during {what}: the vehicle's own failsafe is in charge",
                    )
            else:
                silent_since = None
        return (True, "")

    def execute(self, cmd: Any) -> None:
        s = self.mirror
        self.pump(0.0)
        if self.link.positions:
            self.telemetry()
        # The simulator's checks on the mirror; armed/airborne stay what the autopilot reports.
        armed, airborne = s.armed, s.airborne
        reason, activity = ("no link to the vehicle", None) if not self.link.up() else plan(s, cmd)
        s.armed, s.airborne = armed, airborne
        self.publish(REPLY, CommandAck(cmd_id=cmd.cmd_id, accepted=not reason, reason=reason))
        if reason:
            return
        ok, why = self.fly(cmd, activity)
        # Fly and the ground activities take an on_done check; an Activity in general has none.
        on_done: Callable[[Sim], Result] | None = getattr(activity, "on_done", None)
        if ok and on_done is not None:
            ok, why = on_done(s)
        self.pump(0.0)
        if self.link.up():  # a dead link's mirror is stale: no sample rather than a wrong one
            self.telemetry()
        self.publish(REPLY, CommandDone(cmd_id=cmd.cmd_id, ok=ok, reason=why))

    def fly(self, cmd: Any, activity: Any) -> Result:
        link, s, p = self.link, self.mirror, self.mirror.profile
        if isinstance(cmd, Arm):
            r = link.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            if r == mav.MAV_RESULT_ACCEPTED:
                s.armed = True  # the next heartbeat confirms it
                return (True, "")
            if r != -1:
                return (False, f"the autopilot refused to arm (MAV_RESULT {r})")
            return self.wait(lambda: s.armed, 10.0, "arming")
        if isinstance(cmd, Takeoff):
            self.mode = "takeoff"
            link.guided()
            if link.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, cmd.alt_m) != mav.MAV_RESULT_ACCEPTED:
                return (False, "the autopilot refused to take off")
            res = self.wait(
                lambda: s.airborne and s.body.pz >= cmd.alt_m - 0.5 and abs(s.body.vz) < 0.5,
                3 * cmd.alt_m / p.climb_speed_mps + 60,
                "take-off",
            )
            self.mode = "hold"
            return res
        if isinstance(cmd, Land):
            self.mode = "land"
            if link.command(mav.MAV_CMD_NAV_LAND) != mav.MAV_RESULT_ACCEPTED:
                return (False, "the autopilot refused to land")
            return self.wait(lambda: not s.airborne, 3 * s.body.pz / p.climb_speed_mps + 60, "landing")
        if isinstance(cmd, FlyRoute | ReturnToBase):
            return self.route(cmd)
        if isinstance(cmd, Hold):
            self.mode = "hold" if s.airborne else "landed"
            t_end = link.t + cmd.duration_s
            return self.wait(lambda: link.t >= t_end, cmd.duration_s + 30, "hold")
        if isinstance(cmd, Recharge):
            target = min(cmd.target_pct, p.battery.capacity_pct)
            need = max(0.0, target - s.battery_pct) / p.battery.recharge_pct_s
            return self.wait(lambda: s.battery_pct >= target - 0.5, 3 * need + 60, "recharge")
        if isinstance(activity, Ground):  # refill, clean: the crew's work at the base, on the vehicle's clock
            t_end = link.t + activity.left / 10.0
            res = self.wait(lambda: link.t >= t_end, activity.left / 10.0 + 30, type(cmd).__name__)
            return self.crew(cmd) if res[0] else res
        return (True, "")

    def crew(self, cmd: Any) -> Result:
        """Tell a vehicle that measures its tank what the crew did (the litres are then its own
        report, and must not read empty after a refill); to others, nothing (the crew fills the
        real tank, and the bridge's bookkeeping follows)."""
        if not self.link.tank_reported or not isinstance(cmd, RefillTank | CleanCamera):
            return (True, "")
        litres = self.mirror.profile.tank.capacity_l if isinstance(cmd, RefillTank) else -1.0
        clean = 1.0 if isinstance(cmd, CleanCamera) else 0.0
        r = self.link.command(MAV_CMD_GROUND_CREW, litres, clean)
        if r != mav.MAV_RESULT_ACCEPTED:
            return (False, f"the vehicle did not take the ground crew's report (MAV_RESULT {r})")
        return (True, "")

    def payload_items(self, cmd: FlyRoute, on: bool) -> list[Item]:
        if cmd.task == "survey":
            # param3 = 1: a photo at once, where the working stretch starts (payload.py does the same)
            prm = (cmd.trigger_m, 0.0, 1.0, 0.0) if on else (0.0, 0.0, 0.0, 0.0)
            return [(mav.MAV_CMD_DO_SET_CAM_TRIGG_DIST, REL, prm, 0.0, 0.0, 0.0)]
        pwm = float(PUMP_ON_PWM if on else PUMP_OFF_PWM)
        return [(mav.MAV_CMD_DO_SET_SERVO, REL, (float(SPRAY_SERVO), pwm, 0.0, 0.0), 0.0, 0.0, 0.0)]

    def payload_off(self) -> None:
        """After a route that did not end: no camera or pump left running into the next command."""
        if self.link.up():
            self.link.command(mav.MAV_CMD_DO_SET_CAM_TRIGG_DIST, 0.0)
            self.link.command(mav.MAV_CMD_DO_SET_SERVO, float(SPRAY_SERVO), float(PUMP_OFF_PWM))

    def route(self, cmd: FlyRoute | ReturnToBase) -> Result:
        link, s = self.link, self.mirror
        items: list[Item] = [(mav.MAV_CMD_DO_CHANGE_SPEED, REL, (1.0, cmd.speed_mps, -1.0, 0.0), 0.0, 0.0, 0.0)]
        payload = isinstance(cmd, FlyRoute) and (cmd.task == "spray" or (cmd.task == "survey" and cmd.trigger_m > 0.0))
        alt = cmd.alt_m if isinstance(cmd, FlyRoute) else max(s.body.pz, 1.0)
        working = cmd.working if isinstance(cmd, FlyRoute) else []
        n, on, last_nav = len(cmd.waypoints), False, 0
        for i, w in enumerate(cmd.waypoints):
            items.append((mav.MAV_CMD_NAV_WAYPOINT, REL, (0.0, 0.0, 0.0, float("nan")), w.lat, w.lon, alt))
            last_nav = len(items) - 1
            # Segment i runs from waypoint i to i + 1 (the leg to waypoint 0 never works): the
            # switch goes right after the waypoint that starts or ends a working stretch.
            want = payload and i < n - 1 and (not working or (i < len(working) and working[i]))
            if want != on and isinstance(cmd, FlyRoute):
                items += self.payload_items(cmd, want)
                on = want
        if isinstance(cmd, ReturnToBase):
            blon, blat = s.fmap.to_wgs84(*s.fmap.bases[cmd.base])
            items.append((mav.MAV_CMD_NAV_LAND, REL, (0.0, 0.0, 0.0, float("nan")), blat, blon, 0.0))
            last_nav = len(items) - 1
        link.spray_l_per_m = cmd.spray_l_per_m if isinstance(cmd, FlyRoute) and cmd.task == "spray" else 0.0
        err = link.upload(items)
        if err:
            return (False, err)
        link.reached.clear()
        self.mode = "mission" if isinstance(cmd, FlyRoute) else "rtl"
        if link.autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA:
            link.command(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 3)
        if link.command(mav.MAV_CMD_MISSION_START, 0, 0) != mav.MAV_RESULT_ACCEPTED:
            return (False, "the autopilot refused to start the mission")
        b = s.body
        pts = [s.fmap.to_local(w.lon, w.lat) for w in cmd.waypoints]
        length = sum(
            ((x1 - x0) ** 2 + (y1 - y0) ** 2) ** 0.5
            for (x0, y0), (x1, y1) in zip([(b.px, b.py), *pts], pts, strict=False)
        )
        budget = 3 * length / cmd.speed_mps + 120
        if isinstance(cmd, ReturnToBase):
            res = self.wait(
                lambda: last_nav in link.reached or (not s.airborne and bool(link.reached)), budget, "return to base"
            )
            if res[0]:
                res = self.wait(lambda: not s.airborne, 120, "landing at the base")
        else:
            res = self.wait(lambda: last_nav in link.reached, budget, "route")
            if res[0] and payload:  # the pump's switch-off report follows the last waypoint's
                res = self.wait(lambda: not s.sprayer_on, 30, "sprayer off")
            elif payload:
                self.payload_off()
        self.mode = "hold"
        return res

    def run(self, max_seconds: float) -> None:
        import time

        from harpia.services.mesh.signals import StopOnSignal

        stop = StopOnSignal()
        deadline = time.monotonic() + max_seconds
        # Live (the liveliness token the launcher waits for) only once the vehicle is heard and
        # has a position: a mission started earlier had its first command refused ("no link to
        # the vehicle") and waited forever. A vehicle that never answers keeps the bridge not
        # live, and the launcher names it.
        self.log("info", "waiting for the vehicle's link and a position")
        while not stop.is_set() and time.monotonic() < deadline and not (self.link.up() and self.link.positions):
            self.pump(0.05)
        self.bus.subscribe(reg.topic(COMMAND))
        self.bus.declare_token(f"{self.bus.uav}/vehicle")  # the same name as the simulated vehicle's
        while not stop.is_set() and time.monotonic() < deadline:
            env = self.bus.recv(0.0)
            if env is None:
                self.pump(0.01)
                continue
            try:
                _, cmd = decode_envelope(env)
            except DecodeFailure as e:
                self.log("warning", f"malformed message dropped: {e}")
                continue
            try:
                self.execute(cmd)
            except (OSError, ValueError) as e:  # the link broke mid-command: report, go on
                self.log("error", f"{type(cmd).__name__}: {e}")
                self.publish(REPLY, CommandDone(cmd_id=cmd.cmd_id, ok=False, reason=f"bridge error: {e}"))


def _mirror(ctx: ServiceContext, start: str | None) -> Sim:
    fmap: FarmMap = ctx.fmap
    base = start or next(iter(fmap.bases))
    return make_sim(fmap, ctx.profile, ctx.health, ctx.seed, base, WindConfig(), [])


def main(argv: Sequence[str] | None = None) -> int:
    ap = common_parser("harpia-vehicle-bridge")
    ap.add_argument("--mavlink", required=True, help="the autopilot's link, e.g. udpin:0.0.0.0:14550")
    ap.add_argument("--mavlink-key", default=None, help="64 hex characters: signing key shared with the vehicle")
    ap.add_argument("--telemetry-hz", type=float, default=1.0, help="telemetry rate on the vehicle's clock")
    ap.add_argument("--target-system", type=int, default=0, help="vehicle system id (0: the first heard)")
    ap.add_argument("--link-timeout", type=float, default=3.0, help="wall seconds of silence: link lost")
    ap.add_argument(
        "--link-give-up",
        type=float,
        default=LINK_GIVE_UP_S,
        help="wall seconds after the link is lost before the command in flight fails",
    )
    ap.add_argument("--start", default=None, help="(unused by the bridge; accepted for launcher symmetry)")
    args = ap.parse_args(list(argv) if argv is not None else None)
    try:
        ctx = ServiceContext(args)
        if not 0.05 <= args.link_timeout <= 600.0:
            raise HarpiaError(f"--link-timeout {args.link_timeout}: must be in [0.05, 600] s")
        if not 0.0 <= args.link_give_up <= 3600.0:
            raise HarpiaError(f"--link-give-up {args.link_give_up}: must be in [0, 3600] s")
        if not 0.0 < args.telemetry_hz <= 50.0:
            raise HarpiaError(f"--telemetry-hz {args.telemetry_hz}: must be in (0, 50]")
        mirror = _mirror(ctx, args.start)
        key = parse_key(args.mavlink_key)  # bad input fails before anything is opened
        bridge: Bridge | None = None

        def log(level: LogLevel, text: str) -> None:
            if bridge is not None:
                bridge.log(level, text)
            else:
                print(f"[vehicle-bridge] {level}: {text}", file=sys.stderr, flush=True)

        conn = open_link(args.mavlink, 255, mav.MAV_COMP_ID_MISSIONPLANNER, key, log)
        try:
            with ZenohBus(uav=ctx.uav, endpoint=args.endpoint) as bus:
                link = VehicleLink(conn, mirror, log, args.target_system, link_timeout_s=args.link_timeout)
                bridge = Bridge(bus, link, mirror, args.telemetry_hz, give_up_s=args.link_give_up)
                bridge.run(args.max_seconds)
        finally:
            conn.close()
    except HarpiaError as e:
        print(f"harpia-vehicle-bridge: error: {e}", file=sys.stderr)
        rc: int = e.exit_code
        return rc
    return 0


if __name__ == "__main__":
    from harpia.services.mesh.shell import exit_fast

    exit_fast(main())
