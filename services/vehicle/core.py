"""The vehicle's pure core for the mesh: discrete events, simulated time, deterministic.

Time advances only while a command executes. For each command the core returns, in order: one
Telemetry (the state now), the CommandAck (accepted, or rejected with a reason and nothing else);
when accepted, the command simulated to completion at once: Telemetry at the configured rate of
simulated time plus GeofenceViolation / VehicleEvent when they happen, one last Telemetry and the
CommandDone. Every message's `t` is simulated time. Same seed and commands, same messages.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import msgspec
from harpia.schemas.drone import DroneProfile
from harpia.schemas.errors import InputError
from harpia.schemas.geo import FarmMap
from harpia.schemas.vehicle import CommandAck, CommandDone, Fault, FaultScenario
from harpia.services.mesh.runner import StepFn
from harpia.services.vehicle.commands import plan
from harpia.services.vehicle.faults import schedule
from harpia.services.vehicle.sim import TICKS_PER_S, Out, Sim, make_sim
from harpia.services.vehicle.wind import WindConfig

TELEMETRY = "vehicle/telemetry"
REPLY = "vehicle/reply"
COMMAND = "vehicle/command"


@dataclass
class VehicleState:
    sim: Sim
    period_ticks: int  # telemetry every this many ticks of simulated time
    commands: int = 0


def _telemetry(sim: Sim, out: Out) -> None:
    if not sim.telemetry_blocked():
        out.append((TELEMETRY, sim.telemetry()))


def execute(state: VehicleState, cmd: Any) -> Out:
    """Run one command to completion; the messages it produces, in order."""
    sim = state.sim
    state.commands += 1
    out: Out = []
    _telemetry(sim, out)
    reason, activity = plan(sim, cmd)
    out.append((REPLY, CommandAck(t=sim.t, cmd_id=cmd.cmd_id, accepted=not reason, reason=reason)))
    if reason:
        return out
    ok, why = True, ""
    if activity is not None:
        sim.start(activity)
        while True:
            res = sim.tick()
            out.extend(sim.take())
            if res is not None:
                ok, why = res
                break
            if sim.ticks % state.period_ticks == 0:
                _telemetry(sim, out)
    out.extend(sim.take())
    _telemetry(sim, out)
    out.append((REPLY, CommandDone(t=sim.t, cmd_id=cmd.cmd_id, ok=ok, reason=why)))
    return out


def step(state: VehicleState, topic_name: str, msg: Any, now: float) -> tuple[VehicleState, Out]:
    """The runner's step: only vehicle/command moves the simulator; `now` is not used (the
    vehicle owns simulated time)."""
    if topic_name != COMMAND:
        return state, []
    return state, execute(state, msg)


def make_core(
    fmap: FarmMap,
    profile: DroneProfile,
    health: float,
    seed: int,
    start_base: str | None = None,
    telemetry_hz: float = 1.0,
    wind: WindConfig | None = None,
    faults: FaultScenario | list[Fault] | None = None,
) -> tuple[StepFn[VehicleState], VehicleState]:
    base = start_base or next(iter(fmap.bases))
    if base not in fmap.bases:
        raise InputError(f"--start {base!r}: no such base in map {fmap.name!r} ({', '.join(fmap.bases)})")
    if not 0.0 < health <= 1.0:
        raise InputError(f"health {health}: must be in (0, 1]")
    if not 0.0 < telemetry_hz <= TICKS_PER_S:
        raise InputError(f"--telemetry-hz {telemetry_hz}: must be in (0, {TICKS_PER_S}]")
    fl = faults.faults if isinstance(faults, FaultScenario) else list(faults or [])
    sim = make_sim(fmap, profile, health, seed, base, wind or WindConfig(), schedule(FaultScenario(faults=fl)))
    period = max(1, round(TICKS_PER_S / telemetry_hz))
    return step, VehicleState(sim=sim, period_ticks=period)


def encode_all(out: Out) -> list[bytes]:
    """Messages as bytes, to compare runs byte for byte."""
    enc = msgspec.json.Encoder()
    return [topic.encode() + b" " + enc.encode(m) for topic, m in out]
