"""The vehicle's pure core for the mesh: discrete events, simulated time, deterministic.

Time advances only while a command executes. For each command the core returns, in order: one
Telemetry (the state now), the CommandAck (accepted, or rejected with a reason and nothing else);
when accepted, the command simulated to completion at once: Telemetry at the configured rate of
simulated time plus GeofenceViolation / VehicleEvent when they happen, one last Telemetry and the
CommandDone. Every message's `t` is simulated time. Same seed and commands, same messages.

`step` returns a new state: it flies each command on a copy of the simulator (`Sim.copy`), so a
command that raises halfway leaves the runner holding the simulator as it was before it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import msgspec
from harpia.schemas.drone import DroneProfile
from harpia.schemas.errors import InputError
from harpia.schemas.geo import FarmMap
from harpia.schemas.topics import VEHICLE_COMMAND, VEHICLE_REPLY, VEHICLE_TELEMETRY
from harpia.schemas.vehicle import CommandAck, CommandDone, Fault, FaultScenario
from harpia.services.mesh.runner import Out, StepFn
from harpia.services.vehicle.commands import plan
from harpia.services.vehicle.dynamics import Reference
from harpia.services.vehicle.failsafe import DEFAULT_LINK_TIMEOUT_S
from harpia.services.vehicle.faults import schedule
from harpia.services.vehicle.simulator import (
    LINK_ABORT,
    TICKS_PER_S,
    Activity,
    Fly,
    Ground,
    LinkReport,
    Sim,
    make_sim,
)
from harpia.services.vehicle.wind import WindConfig

TELEMETRY = VEHICLE_TELEMETRY
REPLY = VEHICLE_REPLY
COMMAND = VEHICLE_COMMAND


@dataclass(frozen=True)
class VehicleState:
    sim: Sim  # owned by this state: `step` mutates a copy, never this one
    period_ticks: int  # telemetry every this many ticks of simulated time
    commands: int = 0


def _telemetry(sim: Sim, out: Out) -> None:
    if not sim.telemetry_blocked():
        out.append((TELEMETRY, sim.telemetry()))
    elif sim.link_down():
        sim.link_dropped += 1


def _idle(sim: Sim) -> Activity:
    """What the vehicle does between commands while the link is down: hover or sit."""
    b = sim.body
    if sim.airborne:
        return Fly(Reference([(b.px, b.py, b.pz)], [], sim.profile.max_accel_mps2 * 0.5), "hold", hold_ticks=10**9)
    return Ground(10**9)


def execute(sim: Sim, period_ticks: int, cmd: Any) -> Out:
    """Run one command to completion on `sim` (mutated); the messages it produces, in order.

    While the link is lost, time goes on (the vehicle hovers or sits once the command is over)
    until it comes back: the mission manager cannot send anything meanwhile, and the CommandDone
    is what it waits for. A loss that outlasted the link timeout ends the command with ok=False."""
    out: Out = []
    if sim.link_down():  # never between commands of one publisher, but a command into a dead link is lost
        sim.link_commands_lost += 1
        return out
    _telemetry(sim, out)
    reason, activity = plan(sim, cmd)
    out.append((REPLY, CommandAck(t=sim.t, cmd_id=cmd.cmd_id, accepted=not reason, reason=reason)))
    if reason:
        return out
    ok, why = True, ""
    report: LinkReport | None = None
    if activity is not None:
        sim.start(activity)
        idle: Activity | None = None
        while True:
            if sim.activity is None:
                if not sim.link_down():
                    break
                sim.activity = idle = _idle(sim)
            res = sim.tick()
            out.extend(sim.take())
            if res is not None:
                ok, why = res
            back = sim.take_link_report()
            if back is not None:
                report = back if back.failsafe else report
                _telemetry(sim, out)  # the state now, for whoever lost track of the vehicle
            elif sim.ticks % period_ticks == 0 and sim.activity is not None:
                _telemetry(sim, out)
            if sim.activity is idle and idle is not None and not sim.link_down():
                sim.activity = None
                break
    if report is not None and (ok or why.startswith(LINK_ABORT)):
        ok, why = False, f"{LINK_ABORT} for {report.lost_s:g} s: failsafe {report.failsafe}"
    out.extend(sim.take())
    _telemetry(sim, out)
    out.append((REPLY, CommandDone(t=sim.t, cmd_id=cmd.cmd_id, ok=ok, reason=why)))
    return out


def step(state: VehicleState, topic_name: str, msg: Any, now: float) -> tuple[VehicleState, Out]:
    """The runner's step: only vehicle/command moves the simulator; `now` is not used (the
    vehicle owns simulated time)."""
    if topic_name != COMMAND:
        return state, []
    sim = state.sim.copy()
    out = execute(sim, state.period_ticks, msg)
    return replace(state, sim=sim, commands=state.commands + 1), out


def make_core(
    fmap: FarmMap,
    profile: DroneProfile,
    health: float,
    seed: int,
    start_base: str | None = None,
    telemetry_hz: float = 1.0,
    wind: WindConfig | None = None,
    faults: FaultScenario | list[Fault] | None = None,
    link_timeout_s: float = DEFAULT_LINK_TIMEOUT_S,
) -> tuple[StepFn[VehicleState], VehicleState]:
    base = start_base or next(iter(fmap.bases))
    if base not in fmap.bases:
        raise InputError(f"--start {base!r}: no such base in map {fmap.name!r} ({', '.join(fmap.bases)})")
    if not 0.0 < health <= 1.0:
        raise InputError(f"health {health}: must be in (0, 1]")
    if not 0.0 < telemetry_hz <= TICKS_PER_S:
        raise InputError(f"--telemetry-hz {telemetry_hz}: must be in (0, {TICKS_PER_S}]")
    if not 0.1 <= link_timeout_s <= 3600.0:
        raise InputError(f"--link-timeout {link_timeout_s}: must be in [0.1, 3600] s of simulated time")
    fl = faults.faults if isinstance(faults, FaultScenario) else list(faults or [])
    sim = make_sim(fmap, profile, health, seed, base, wind or WindConfig(), schedule(FaultScenario(faults=fl)))
    sim.link_timeout_ticks = round(link_timeout_s * TICKS_PER_S)
    period = max(1, round(TICKS_PER_S / telemetry_hz))
    return step, VehicleState(sim=sim, period_ticks=period)


def encode_all(out: Out) -> list[bytes]:
    """Messages as bytes, to compare runs byte for byte."""
    enc = msgspec.json.Encoder()
    return [topic.encode() + b" " + enc.encode(m) for topic, m in out]
