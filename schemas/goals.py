"""The operator's mission and goals, and changes to them while the mission flies."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec
from harpia.schemas.base import EngineName, Health, Message, Name, NonNeg

GoalAction = Literal["take_image", "pulverize"]


# Unset values are the drone profile's (0, or -1 for an overlap, where 0 % is a real value):
# sentinels rather than None, because Foxglove's schema rules allow no null in a channel.
OverlapPct = Annotated[float, msgspec.Meta(ge=-1.0, le=95.0)]
DEFAULT = -1.0


class Overlap(msgspec.Struct, frozen=True, kw_only=True, omit_defaults=True, forbid_unknown_fields=True):
    """A survey's overlap between photos, in percent: front (along a line), side (between lines)."""

    front: OverlapPct = DEFAULT
    side: OverlapPct = DEFAULT


class Goal(msgspec.Struct, frozen=True, kw_only=True, omit_defaults=True):
    action: GoalAction
    region: Name
    agent: str = ""  # spray agent for pulverize; "" = the drone's default agent
    # Survey: ground sample distance (cm/px, 0 = the profile's) and overlaps.
    gsd_cm: Annotated[float, msgspec.Meta(ge=0.0, le=100.0)] = 0.0
    overlap: Overlap = Overlap()
    # Spray: litres per hectare (0 = the profile's).
    rate_l_ha: Annotated[float, msgspec.Meta(ge=0.0, le=1000.0)] = 0.0
    headland: Annotated[int, msgspec.Meta(ge=0, le=3)] = 0  # perimeter passes before the sweep


class GoalEvent(msgspec.Struct, frozen=True, kw_only=True):
    """A goal added or removed at simulated time `at_s` (the original's add_N / remove_N)."""

    at_s: NonNeg
    op: Literal["add", "remove"]
    goal: Goal


class MissionSpec(msgspec.Struct, frozen=True, kw_only=True):
    """The mission file (DESIGN.md §4), plus optional timed goal events."""

    name: Name
    start: Name
    end: Name
    goals: Annotated[list[Goal], msgspec.Meta(min_length=1, max_length=64)]
    events: list[GoalEvent] = []


class GoalAdd(Message, frozen=True, kw_only=True, tag="goal_add"):
    goal: Goal


class GoalRemove(Message, frozen=True, kw_only=True, tag="goal_remove"):
    goal: Goal


class GoalAck(Message, frozen=True, kw_only=True, tag="goal_ack"):
    """The goal manager's answer to an operator's change."""

    accepted: bool
    reason: str = ""
    goals: list[Goal] = []


GoalUpdate = GoalAdd | GoalRemove
GoalTopic = GoalAdd | GoalRemove | GoalAck


class MissionStart(Message, frozen=True, kw_only=True, tag="mission_start"):
    """Operator -> goals: fly this mission (already validated against the map by the sender;
    the goal manager validates again). `assumed_health` is what planning assumes at first; the
    battery's real health is for fault detection to find out in flight."""

    mission: MissionSpec
    assumed_health: Health = 1.0
    engine: EngineName = "auto"


GoalRequest = GoalAdd | GoalRemove | MissionStart
