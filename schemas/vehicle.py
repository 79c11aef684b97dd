"""Commands to the vehicle and what it answers (acknowledgement, then completion)."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec
from harpia.schemas.base import GeoPoint, Message, Name, NonNeg

CmdId = Annotated[int, msgspec.Meta(ge=0)]
Speed = Annotated[float, msgspec.Meta(gt=0.0, le=100.0)]


class _Command(Message, frozen=True, kw_only=True):
    cmd_id: CmdId


class Arm(_Command, frozen=True, kw_only=True, tag="arm"):
    pass


class Takeoff(_Command, frozen=True, kw_only=True, tag="takeoff"):
    alt_m: Annotated[float, msgspec.Meta(gt=0.0, le=500.0)] = 30.0


class Land(_Command, frozen=True, kw_only=True, tag="land"):
    pass


class Hold(_Command, frozen=True, kw_only=True, tag="hold"):
    duration_s: NonNeg = 0.0


class FlyRoute(_Command, frozen=True, kw_only=True, tag="fly_route"):
    """Follow waypoints in order at a speed; `task` says what the payload does meanwhile."""

    waypoints: list[GeoPoint]
    speed_mps: Speed
    alt_m: Annotated[float, msgspec.Meta(gt=0.0, le=500.0)] = 30.0
    task: Literal["transit", "survey", "spray"] = "transit"
    # Survey: fire the camera every trigger_m metres along the working segments (MAVLink
    # DO_SET_CAM_TRIGG_DIST); spray: litres per metre while the sprayer is on.
    trigger_m: NonNeg = 0.0
    spray_l_per_m: NonNeg = 0.0
    # Per segment (waypoint i to i+1): camera/sprayer working; empty = working on every one.
    working: list[bool] = []


class Recharge(_Command, frozen=True, kw_only=True, tag="recharge"):
    """On the ground at a base: charge to `target_pct`."""

    target_pct: Annotated[float, msgspec.Meta(gt=0.0, le=100.0)] = 100.0


class RefillTank(_Command, frozen=True, kw_only=True, tag="refill_tank"):
    agent: Name


class CleanCamera(_Command, frozen=True, kw_only=True, tag="clean_camera"):
    pass


class ReturnToBase(_Command, frozen=True, kw_only=True, tag="return_to_base"):
    """Fly to a base along the given route and land there."""

    base: Name
    waypoints: list[GeoPoint]
    speed_mps: Speed


VehicleCommand = Arm | Takeoff | Land | Hold | FlyRoute | Recharge | RefillTank | CleanCamera | ReturnToBase


class CommandAck(Message, frozen=True, kw_only=True, tag="ack"):
    cmd_id: CmdId
    accepted: bool
    reason: str = ""


class CommandDone(Message, frozen=True, kw_only=True, tag="done"):
    cmd_id: CmdId
    ok: bool
    reason: str = ""


VehicleReply = CommandAck | CommandDone


# --- Fault scenarios: data, loaded from TOML/JSON and recorded with the mission ---

_Dur = Annotated[float, msgspec.Meta(ge=0.0, le=1e7)]


class _Fault(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True, tag_field="kind"):
    t: _Dur  # simulated time (s) at which the fault fires


class HealthDrop(_Fault, frozen=True, kw_only=True, tag="health_drop"):
    """Battery health falls to `health` (the drain rate becomes discharge / health)."""

    health: Annotated[float, msgspec.Meta(gt=0.0, le=1.0)]


class CapacityLoss(_Fault, frozen=True, kw_only=True, tag="capacity_loss"):
    """The state of charge drops at once by `pct` percentage points (a failing cell)."""

    pct: Annotated[float, msgspec.Meta(gt=0.0, le=100.0)]


class WindChange(_Fault, frozen=True, kw_only=True, tag="wind"):
    """The wind becomes this (mean speed, direction it comes from, gust standard deviation)."""

    mean_mps: Annotated[float, msgspec.Meta(ge=0.0, le=60.0)] = 0.0
    dir_deg: Annotated[float, msgspec.Meta(ge=-360.0, le=360.0)] = 0.0
    gust_mps: Annotated[float, msgspec.Meta(ge=0.0, le=30.0)] = 0.0


class GpsNoise(_Fault, frozen=True, kw_only=True, tag="gps_noise"):
    """Reported positions get Gaussian noise of `sigma_m` for `duration_s` (0: until the end)."""

    sigma_m: Annotated[float, msgspec.Meta(gt=0.0, le=1000.0)]
    duration_s: _Dur = 0.0


class TelemetryDropout(_Fault, frozen=True, kw_only=True, tag="telemetry_dropout"):
    """No telemetry samples for `duration_s` (commands and replies still pass)."""

    duration_s: Annotated[float, msgspec.Meta(gt=0.0, le=1e7)]


class MotorOut(_Fault, frozen=True, kw_only=True, tag="motor_out"):
    """A motor fails: the vehicle lands where it is and cannot take off again."""


class LinkLoss(_Fault, frozen=True, kw_only=True, tag="link_loss"):
    """The radio link to the mesh is cut for `duration_s`: nothing the vehicle sends gets out and
    no command gets in. After the vehicle's link timeout it returns to the nearest base."""

    duration_s: Annotated[float, msgspec.Meta(gt=0.0, le=1e7)]


Fault = HealthDrop | CapacityLoss | WindChange | GpsNoise | TelemetryDropout | MotorOut | LinkLoss


class FaultScenario(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    name: str = ""
    faults: list[Fault] = []
