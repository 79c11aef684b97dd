"""The mission manager's core (the paper's Algorithms 2–3): dispatch, watch, replan, return.

A pure state machine: `step(state, topic, message, now) -> (state, outputs)`. It has at most one
question outstanding at any time (a plan, a fault decision, a route, a vehicle command), so the
order of what it sees is fixed by causality and the same inputs give the same outputs.

Per action: ask fault detection; on `continue` expand the action into steps (take-off, a route
or coverage pattern from path planning, land, recharge, refill, clean), run them one command at
a time and confirm each from the vehicle's CommandDone; on `replan` send planning a problem from
the current state with fault detection's discharge estimate; on `return` fly to the nearest base.

The parts: state.py (the state and shared helpers), plans.py (start, plans in), dispatch.py
(running the plan), replan.py (replanning, returns to base, the end). `step` hands each message
to them on a working copy of the state and returns that copy: the state it was given stays as
it was, also when a handler raises.
"""

from __future__ import annotations

from typing import Any

from harpia.schemas.drone import DroneProfile
from harpia.schemas.fault import FaultDecision
from harpia.schemas.geo import FarmMap
from harpia.schemas.goals import GoalAdd, GoalRemove
from harpia.schemas.paths import CoverageReply, DistanceReply, PlannerName, RouteReply
from harpia.schemas.planning import Plan, PlanFailure, PlanningProblem
from harpia.schemas.telemetry import GeofenceViolation, Photo, Telemetry, VehicleEvent
from harpia.schemas.vehicle import CommandAck, CommandDone
from harpia.services.mesh.runner import StepFn
from harpia.services.mission import covering
from harpia.services.mission.dispatch import next_action, on_decision, on_path, on_vehicle
from harpia.services.mission.plans import on_plan, on_problem, ping, ping_refused
from harpia.services.mission.replan import on_patterns
from harpia.services.mission.state import REPING, MissionState, Out, goal_text, log_msg, working_copy

__all__ = ["MissionState", "Out", "make_core", "step"]


def make_core(
    fmap: FarmMap, profile: DroneProfile, path_planner: PlannerName = "auto"
) -> tuple[StepFn[MissionState], MissionState]:
    return step, MissionState(fmap=fmap, profile=profile, path_planner=path_planner)


def step(state: MissionState, topic: str, msg: Any, now: float) -> tuple[MissionState, Out]:
    s = working_copy(state)
    out: Out = []
    if isinstance(msg, Telemetry):
        covering.on_telemetry(s, s.tel, msg)
        s.tel = msg
        s.battery_min = min(s.battery_min, msg.battery_pct)
    elif isinstance(msg, Photo):
        covering.on_photo(s, msg)
    elif isinstance(msg, GeofenceViolation):
        s.violations += 1
        out.append(log_msg("error", f"geofence violation: {msg.zone} at {msg.lon:.6f},{msg.lat:.6f}"))
    elif isinstance(msg, VehicleEvent):
        out.append(log_msg("warning" if msg.kind in ("fault", "failsafe", "low_battery") else "info", msg.text))
    if s.phase == "done":
        return s, out
    if isinstance(msg, CommandDone) and msg.cmd_id == s.ping:
        s.ping = -1
        if s.phase == "ready":
            next_action(s, now, out)
        return s, out
    if isinstance(msg, CommandAck) and msg.cmd_id == s.ping and not msg.accepted:
        ping_refused(s, msg.reason, out)
        return s, out
    if isinstance(msg, Telemetry) and s.ping == REPING:
        ping(s, out)  # the vehicle speaks again after refusing the ping: ask once more
    if isinstance(msg, PlanningProblem):
        on_problem(s, msg, out)
    elif isinstance(msg, Plan | PlanFailure):
        on_plan(s, msg, now, out)
    elif isinstance(msg, FaultDecision):
        on_decision(s, msg, now, out)
    elif isinstance(msg, RouteReply | CoverageReply):
        on_path(s, msg, out)
    elif isinstance(msg, DistanceReply):
        on_patterns(s, msg, out)
    elif isinstance(msg, CommandAck | CommandDone):
        on_vehicle(s, msg, now, out)
    elif isinstance(msg, GoalAdd | GoalRemove):
        s.updates.append(msg)
        out.append(log_msg("info", f"goal change queued for the next action boundary: {goal_text(msg)}"))
    return s, out
