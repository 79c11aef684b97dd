"""The one registry of Zenoh key expressions: key -> message type, QoS, recorded or not.

Keys are per drone: `harpia/<uav>/<family>/<name>`. Every topic carrying several kinds of
message carries a tagged union (msgspec dispatches on the `type` field).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import msgspec
from harpia.schemas.fault import FaultDecision, FaultQuery
from harpia.schemas.goals import GoalRequest, GoalTopic
from harpia.schemas.mission import LogMessage, MissionTopic, StatusTopic
from harpia.schemas.paths import PathsReply, PathsRequest
from harpia.schemas.planning import PlanningProblem, PlanReply
from harpia.schemas.telemetry import VehicleStatus
from harpia.schemas.vehicle import VehicleCommand, VehicleReply

# Topic names (the key suffix after harpia/<uav>/): code names a topic by these constants.
VEHICLE_TELEMETRY = "vehicle/telemetry"
VEHICLE_COMMAND = "vehicle/command"
VEHICLE_REPLY = "vehicle/reply"
GOALS_REQUEST = "goals/request"
GOALS_ACCEPTED = "goals/accepted"
PLANNING_PROBLEM = "planning/problem"
PLANNING_PLAN = "planning/plan"
FAULT_QUERY = "fault/query"
FAULT_DECISION = "fault/decision"
PATHS_REQUEST = "paths/request"
PATHS_REPLY = "paths/reply"
MISSION_DISPATCH = "mission/dispatch"
MISSION_STATUS = "mission/status"
LOG = "log"


@dataclass(frozen=True)
class Topic:
    name: str  # key suffix after harpia/<uav>/
    type: Any  # a Struct type or a tagged union of them
    reliable: bool = True
    # BLOCK for everything the mission's determinism depends on; DROP only for best-effort views.
    congestion: Literal["block", "drop"] = "block"
    recorded: bool = True
    doc: str = ""

    def key(self, uav: str) -> str:
        return f"harpia/{uav}/{self.name}"


TOPICS: tuple[Topic, ...] = (
    Topic(VEHICLE_TELEMETRY, VehicleStatus, doc="vehicle -> all: telemetry, geofence violations, events"),
    Topic(VEHICLE_COMMAND, VehicleCommand, doc="mission -> vehicle"),
    Topic(VEHICLE_REPLY, VehicleReply, doc="vehicle -> mission: acknowledgements and completions"),
    Topic(GOALS_REQUEST, GoalRequest, doc="operator -> goals: start a mission, add or remove a goal"),
    Topic(GOALS_ACCEPTED, GoalTopic, doc="goals -> mission, operator: validated changes and answers"),
    Topic(PLANNING_PROBLEM, PlanningProblem, doc="goals, mission -> planning"),
    Topic(PLANNING_PLAN, PlanReply, doc="planning -> mission, goals"),
    Topic(FAULT_QUERY, FaultQuery, doc="mission -> fault"),
    Topic(FAULT_DECISION, FaultDecision, doc="fault -> mission"),
    Topic(PATHS_REQUEST, PathsRequest, doc="mission, goals -> paths"),
    Topic(PATHS_REPLY, PathsReply, doc="paths -> mission, goals"),
    Topic(MISSION_DISPATCH, MissionTopic, doc="mission -> all: dispatched actions and their feedback"),
    Topic(MISSION_STATUS, StatusTopic, doc="mission -> all: status at each action boundary, final summary"),
    Topic(LOG, LogMessage, doc="every service: log lines"),
)

BY_NAME: dict[str, Topic] = {t.name: t for t in TOPICS}


def topic(name: str) -> Topic:
    return BY_NAME[name]


def split_key(key: str) -> tuple[str, Topic] | None:
    """`harpia/<uav>/<name>` -> (uav, topic), or None for a key outside the registry."""
    parts = key.split("/", 2)
    if len(parts) != 3 or parts[0] != "harpia":
        return None
    t = BY_NAME.get(parts[2])
    return (parts[1], t) if t is not None else None


_decoders: dict[str, msgspec.json.Decoder[Any]] = {}
_encoder = msgspec.json.Encoder()


def decoder(t: Topic) -> msgspec.json.Decoder[Any]:
    d = _decoders.get(t.name)
    if d is None:
        d = _decoders[t.name] = msgspec.json.Decoder(t.type)
    return d


def encode(msg: msgspec.Struct) -> bytes:
    return _encoder.encode(msg)


def decode(t: Topic, payload: bytes | memoryview) -> Any:
    """Decode and validate; raises msgspec.ValidationError / DecodeError naming the path."""
    try:
        return decoder(t).decode(payload)
    except RecursionError:
        # msgspec recurses into unknown nested fields: a hostile payload must not stop a service.
        raise msgspec.DecodeError(f"{t.name}: JSON nested too deeply") from None
