"""Vehicle commands -> activities of the simulator, with every check that can reject a command.

`plan(sim, cmd)` returns (reason, activity): a non-empty reason rejects the command (nothing
changes: the vehicle keeps its last safe behaviour); otherwise the activity to run, or None when
the command completes at once. The MAVLink bridge reuses `route_points` and the same checks.
"""

from __future__ import annotations

import math

from harpia.schemas.base import GeoPoint
from harpia.schemas.geo import FarmMap
from harpia.schemas.vehicle import (
    Arm,
    CleanCamera,
    FlyRoute,
    Hold,
    Land,
    Recharge,
    RefillTank,
    ReturnToBase,
    Takeoff,
    VehicleCommand,
)
from harpia.services.vehicle.dynamics import Reference
from harpia.services.vehicle.payload import Payload, reference_flags
from harpia.services.vehicle.simulator import (
    BASE_RADIUS_M,
    FAILSAFE_PCT,
    TICKS_PER_S,
    Activity,
    Fly,
    Ground,
    Result,
    Sim,
)

SLACK_S = 120.0  # timeout of a flight: 3 x its nominal duration + this


def route_points(fmap: FarmMap, waypoints: list[GeoPoint]) -> list[tuple[float, float]]:
    return [fmap.to_local(w.lon, w.lat) for w in waypoints]


def _timeout_ticks(ref: Reference) -> int:
    nominal = sum(n / v for n, v in zip(ref.lens, ref.speeds, strict=True) if v > 0)
    return int((3.0 * float(nominal) + SLACK_S) * TICKS_PER_S)


def _ticks(seconds: float) -> int:
    n: int = math.ceil(seconds * TICKS_PER_S - 1e-9)
    return max(0, n)


def plan(sim: Sim, cmd: VehicleCommand) -> tuple[str, Activity | None]:
    p = sim.profile
    if isinstance(cmd, Arm):
        if sim.motor_failed:
            return "motor failure: cannot arm", None
        if sim.battery_pct <= FAILSAFE_PCT:
            return f"battery {sim.battery_pct:.1f} % too low to arm", None
        sim.armed = True
        return "", None
    if isinstance(cmd, Takeoff):
        if sim.motor_failed:
            return "motor failure: cannot take off", None
        if not sim.armed:
            return "not armed", None
        if sim.airborne:
            return "already airborne", None
        if sim.battery_pct <= FAILSAFE_PCT:
            return f"battery {sim.battery_pct:.1f} % too low to take off", None
        sim.airborne = True
        ref = sim.route_reference([], p.climb_speed_mps, cmd.alt_m, land=False)
        return "", Fly(ref, "takeoff", timeout_ticks=_timeout_ticks(ref))
    if isinstance(cmd, Land):
        if not sim.airborne:
            return "not airborne", None
        b = sim.body
        ref = sim.route_reference([], p.climb_speed_mps, b.pz, land=True)
        return "", Fly(ref, "land", lands=True, timeout_ticks=_timeout_ticks(ref))
    if isinstance(cmd, Hold):
        n = _ticks(cmd.duration_s)
        if n == 0:
            return "", None
        if sim.airborne:
            b = sim.body
            return "", Fly(Reference([(b.px, b.py, b.pz)], [], p.max_accel_mps2 * 0.5), "hold", hold_ticks=n)
        return "", Ground(n)
    if isinstance(cmd, FlyRoute | ReturnToBase):
        return _plan_route(sim, cmd)
    return _plan_ground(sim, cmd)


def _plan_route(sim: Sim, cmd: FlyRoute | ReturnToBase) -> tuple[str, Activity | None]:
    p, b = sim.profile, sim.body
    if not sim.airborne:
        return "not airborne", None
    if cmd.speed_mps > p.max_speed_mps:
        return f"speed {cmd.speed_mps:g} m/s above the profile's maximum {p.max_speed_mps:g} m/s", None
    xy = route_points(sim.fmap, cmd.waypoints)
    if isinstance(cmd, ReturnToBase):
        if cmd.base not in sim.fmap.bases:
            return f"unknown base {cmd.base!r}", None
        bx, by = sim.fmap.bases[cmd.base]
        if not xy or math.hypot(xy[-1][0] - bx, xy[-1][1] - by) > 1e-3:
            xy.append((bx, by))
    elif not xy:
        return "route has no waypoints", None
    problem = sim.fence.route_problem([(b.px, b.py), *xy])
    if problem:
        return f"route rejected: {problem} (segment 0 starts at the vehicle)", None
    if isinstance(cmd, ReturnToBase):
        alt = max(b.pz, 1.0)
        ref = sim.route_reference(xy, cmd.speed_mps, alt, land=True)
        base = cmd.base

        def arrived(s: Sim) -> Result:
            where = s.at_base()
            return (True, "") if where == base else (False, f"landed {_dist_to(s, base):.1f} m from base {base}")

        return "", Fly(ref, "rtl", lands=True, timeout_ticks=_timeout_ticks(ref), on_done=arrived)
    ref = sim.route_reference(xy, cmd.speed_mps, cmd.alt_m, land=False)
    task = cmd.task
    if task == "transit":
        return "", Fly(ref, "mission", timeout_ticks=_timeout_ticks(ref))
    flags = reference_flags(sim.climbs_to(cmd.alt_m), xy, (b.px, b.py), cmd.working)
    payload = Payload(task, flags, trigger_m=cmd.trigger_m, spray_l_per_m=cmd.spray_l_per_m)
    if task == "survey":

        def surveyed(s: Sim) -> Result:
            return (True, "") if clean_at_start else (False, "camera dirty: survey images unusable")

        clean_at_start = sim.camera_clean
        return "", Fly(ref, "mission", timeout_ticks=_timeout_ticks(ref), on_done=surveyed, payload=payload)
    agent, litres = sim.tank_agent, sim.tank_l

    def sprayed(s: Sim) -> Result:
        if litres <= 0.0 or not agent:
            return (False, "tank empty: nothing sprayed")
        s.camera_clean = False  # spray drift on the lens
        if s.tank_l <= 0.0:
            return (False, f"tank ran dry: {litres:.2f} l of agent {agent} sprayed, the route is not done")
        return (True, f"sprayed {litres - s.tank_l:.2f} l of agent {agent}")

    return "", Fly(ref, "mission", timeout_ticks=_timeout_ticks(ref), on_done=sprayed, payload=payload)


def _dist_to(sim: Sim, base: str) -> float:
    x, y = sim.fmap.bases[base]
    return math.hypot(sim.body.px - x, sim.body.py - y)


def _plan_ground(sim: Sim, cmd: VehicleCommand) -> tuple[str, Activity | None]:
    p = sim.profile
    what = type(cmd).__name__
    if sim.airborne:
        return f"{what} needs the vehicle landed at a base (it is airborne)", None
    if not sim.at_base():
        return f"{what} needs the vehicle at a base (nearest is {_nearest_base(sim)})", None
    if isinstance(cmd, Recharge):
        target = min(cmd.target_pct, p.battery.capacity_pct)
        rate = p.battery.recharge_pct_s / TICKS_PER_S

        def charge(s: Sim) -> None:
            s.battery_pct = min(target, s.battery_pct + rate)
            if s.battery_pct > s.profile.abort_pct:
                s.low_battery = False

        if sim.battery_pct >= target:
            return "", None
        return "", Ground(10**9, each=charge, until=lambda s: s.battery_pct >= target)
    if isinstance(cmd, RefillTank):
        if cmd.agent not in p.tank.agents:
            return f"unknown agent {cmd.agent!r} (the tank takes {', '.join(p.tank.agents)})", None
        agent = cmd.agent

        def filled(s: Sim) -> Result:
            s.tank_l, s.tank_agent = s.profile.tank.capacity_l, agent
            return (True, "")

        return "", Ground(_ticks(p.tank.refill_s), on_done=filled)
    if isinstance(cmd, CleanCamera):

        def cleaned(s: Sim) -> Result:
            s.camera_clean = True
            return (True, "")

        return "", Ground(_ticks(p.camera.clean_s), on_done=cleaned)
    return f"unknown command {what}", None


def _nearest_base(sim: Sim) -> str:
    name = min(sim.fmap.bases, key=lambda n: _dist_to(sim, n))
    return f"{name}, {_dist_to(sim, name):.0f} m away (needs <= {BASE_RADIUS_M:g} m)"


def rejection(sim: Sim, cmd: VehicleCommand) -> str:
    """Why `cmd` would be rejected now ('' if accepted), changing nothing: the checks of `plan`,
    whose only changes to the vehicle (armed, airborne, tank) are undone. The bridge uses it on its
    mirror of the real vehicle, so that both front ends reject exactly the same commands."""
    saved = (sim.armed, sim.airborne, sim.tank_l, sim.tank_agent, sim.camera_clean)
    try:
        reason, _ = plan(sim, cmd)
    finally:
        sim.armed, sim.airborne, sim.tank_l, sim.tank_agent, sim.camera_clean = saved
    return reason
