"""What a fleet run records: per drone, for the whole fleet, and the loss checks of a recording.

These are filled in by the orchestration (orchestration.py) and the loss checker
(analysis.check_recording), and turned into figures by analysis.summarize.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from harpia.schemas.topics import (
    FAULT_DECISION,
    FAULT_QUERY,
    GOALS_ACCEPTED,
    GOALS_REQUEST,
    MISSION_DISPATCH,
    MISSION_STATUS,
    PATHS_REPLY,
    PATHS_REQUEST,
    PLANNING_PLAN,
    PLANNING_PROBLEM,
    VEHICLE_COMMAND,
    VEHICLE_REPLY,
)

# Control topics: everything the mission's correctness depends on (telemetry and log are checked
# for gaps too but reported apart: telemetry is a stream, log lines are not control).
CONTROL = (
    VEHICLE_COMMAND,
    VEHICLE_REPLY,
    GOALS_REQUEST,
    GOALS_ACCEPTED,
    PLANNING_PROBLEM,
    PLANNING_PLAN,
    FAULT_QUERY,
    FAULT_DECISION,
    PATHS_REQUEST,
    PATHS_REPLY,
    MISSION_DISPATCH,
    MISSION_STATUS,
)


@dataclass
class LossReport:
    messages: int = 0
    control_messages: int = 0
    seq_gaps: dict[str, int] = field(default_factory=dict)  # "topic@src" -> missing seq numbers
    seq_dups: dict[str, int] = field(default_factory=dict)
    unpaired: dict[str, int] = field(default_factory=dict)  # "kind" -> requests with no answer
    complete: bool = True

    @property
    def control_lost(self) -> int:
        gaps = sum(v for k, v in self.seq_gaps.items() if k.partition("@")[0] in CONTROL)
        return gaps + sum(self.unpaired.values())


@dataclass
class DroneResult:
    uav: str
    mission: str
    status: str = "not started"
    goals: str = ""
    wall_s: float = 0.0  # MissionStart published -> MissionSummary received
    mission_time_s: float = 0.0
    cpu_start_s: float = 0.0  # every process of the drone, from spawn to all services live
    cpu_s: float = 0.0  # ... to the end of the mission
    hwm_mb: float = 0.0  # sum of the processes' peak RSS
    per_service_hwm_mb: dict[str, float] = field(default_factory=dict)
    per_service_cpu_s: dict[str, float] = field(default_factory=dict)
    restarts: int = 0
    loss: LossReport | None = None
    mcap: str = ""


@dataclass
class FleetResult:
    asked: int
    started: int = 0
    results: list[DroneResult] = field(default_factory=list)
    start_wall_s: float = 0.0  # spawning all drones' processes until all are live
    missions_wall_s: float = 0.0  # first MissionStart to last summary (or the deadline)
    latency_s: dict[str, list[float]] = field(default_factory=dict)
    router_cpu_s: float = 0.0
    router_hwm_mb: float = 0.0
    observer_hwm_mb: float = 0.0
    runner_hwm_mb: float = 0.0
    leftover: list[int] = field(default_factory=list)
    limit: str = ""  # why fewer drones than asked were started
    lease_ms: int = 0
    mem_available_before_mb: float = 0.0
    mem_available_min_mb: float = 0.0
