"""The payload on a coverage route: a camera fired by distance, or a sprayer.

A FlyRoute says per segment whether the payload works (`working`; empty = on every segment).
The camera fires at the start of each working stretch and then every `trigger_m` metres flown
along working segments (as MAVLink's DO_SET_CAM_TRIGG_DIST does), each photo a `Photo` event
where the vehicle is; a dirty camera takes none (its images would be unusable). The sprayer is
on while the vehicle flies a working segment and the tank holds agent, spending `spray_l_per_m`
litres per metre flown; an empty tank turns it off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

from harpia.schemas.telemetry import Photo
from harpia.schemas.topics import VEHICLE_TELEMETRY

if TYPE_CHECKING:
    from harpia.services.vehicle.simulator import Sim


def reference_flags(
    start_climbs: bool, xy: list[tuple[float, float]], first: tuple[float, float], working: list[bool]
) -> list[bool]:
    """Per segment of the reference route_reference builds (Sim.route_reference), whether the
    payload works on it: the climb and the leg from the vehicle to the first waypoint do not;
    waypoint segments take the FlyRoute's flags (points route_reference drops as duplicates drop
    their segment's flag too)."""
    out: list[bool] = [False] if start_climbs else []
    last = first
    seg = -1  # index of the FlyRoute segment ending at the current waypoint
    for x, y in xy:
        if math.hypot(x - last[0], y - last[1]) > 1e-6:
            out.append(seg >= 0 and (not working or (seg < len(working) and working[seg])))
            last = (x, y)
        seg += 1
    return out


@dataclass
class Payload:
    kind: Literal["survey", "spray"]
    flags: list[bool]  # per reference segment
    trigger_m: float = 0.0
    spray_l_per_m: float = 0.0
    since_m: float = field(default=math.inf)  # flown on working segments since the last photo

    def working(self, seg: int) -> bool:
        return 0 <= seg < len(self.flags) and self.flags[seg]

    def tick(self, sim: Sim, seg: int, moved_m: float, line_deg: float | None = None) -> None:
        """One tick on reference segment `seg` after `moved_m` metres; `line_deg`: the heading of
        the line flown (photos are framed along it, not along the velocity out of a turn)."""
        on = self.working(seg)
        if self.kind == "spray":
            was = sim.sprayer_on
            if was:
                sim.tank_l = max(0.0, sim.tank_l - self.spray_l_per_m * moved_m)
            now = on and sim.tank_l > 0.0
            if now != was:
                self.switch(sim, now)
            if sim.tank_l <= 0.0 and sim.tank_agent:
                sim.tank_agent = ""
                sim.event("info", "tank empty: sprayer off")
            return
        if not on:
            self.since_m = math.inf  # the next working stretch starts with a photo
            return
        self.since_m += moved_m
        if self.trigger_m > 0.0 and self.since_m >= self.trigger_m and sim.camera_clean:
            self.since_m = 0.0
            b = sim.body
            lon, lat = sim.to_wgs84(b.px, b.py)
            heading = line_deg if line_deg is not None else math.degrees(math.atan2(b.vx, b.vy)) % 360.0
            sim.emit(
                VEHICLE_TELEMETRY,
                Photo(
                    index=sim.photos,
                    lon=lon,
                    lat=lat,
                    alt_m=round(max(0.0, b.pz), 3),
                    heading_deg=round(heading, 3) % 360.0,
                ),
            )
            sim.photos += 1

    def switch(self, sim: Sim, on: bool) -> None:
        """Turn the sprayer on or off with a telemetry sample on the sprayed side of the switch
        (after turning on, before turning off), so that the swath ends exactly where it did."""
        if on:
            sim.sprayer_on = True
        if not sim.telemetry_blocked():
            sim.emit(VEHICLE_TELEMETRY, sim.telemetry())
        sim.sprayer_on = on

    def stop(self, sim: Sim) -> None:
        if sim.sprayer_on:
            self.switch(sim, False)
