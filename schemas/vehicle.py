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
