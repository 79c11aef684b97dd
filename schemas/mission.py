"""The mission manager's dispatches, feedback, status and final summary; log messages."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec
from harpia.schemas.base import Message, Name, NonNeg
from harpia.schemas.goals import Goal
from harpia.schemas.planning import PlanAction

MissionState = Literal[
    "waiting", "planning", "flying", "replanning", "returning", "completed", "partial", "aborted", "infeasible"
]


class ActionDispatch(Message, frozen=True, kw_only=True, tag="dispatch"):
    plan_id: Name
    index: Annotated[int, msgspec.Meta(ge=0)]
    action: PlanAction


class ActionFeedback(Message, frozen=True, kw_only=True, tag="feedback"):
    plan_id: Name
    index: Annotated[int, msgspec.Meta(ge=0)]
    status: Literal["succeeded", "failed", "skipped"]
    reason: str = ""
    battery_pct: float = 0.0


class MissionStatus(Message, frozen=True, kw_only=True, tag="mission_status"):
    state: MissionState
    plan_id: str = ""
    action_index: int = 0
    action: str = ""
    goals_total: int = 0
    goals_achieved: int = 0
    replans: int = 0
    battery_pct: float = 0.0
    text: str = ""


class PlannerCount(msgspec.Struct, frozen=True, kw_only=True):
    planner: str
    count: int


class DroppedGoal(msgspec.Struct, frozen=True, kw_only=True):
    goal: Goal
    reason: str


class GoalReport(msgspec.Struct, frozen=True, kw_only=True):
    """A coverage goal's outcome, from what the vehicle reported (photos, sprayed swath)."""

    goal: Goal
    achieved: bool
    covered_pct: float
    photos: int = 0
    litres: float = 0.0
    sorties: int = 0


class MissionSummary(Message, frozen=True, kw_only=True, tag="mission_summary"):
    """completed: every goal achieved, landed at the end; partial: landed safely at the end
    without the goals in dropped_goals (each with its reason); aborted: a failure; infeasible:
    no plan at all."""

    status: Literal["completed", "partial", "aborted", "infeasible"]
    reason: str = ""
    goals_total: int
    goals_achieved: int
    replans: int
    wall_plan_time_mean_s: NonNeg = 0.0  # wall clock: excluded from replay comparison
    wall_plan_time_max_s: NonNeg = 0.0
    wall_path_time_s: NonNeg = 0.0  # path planning's wall time over the mission's routes
    path_planners: list[PlannerCount] = []
    battery_min_pct: float
    battery_final_pct: float
    landed_at: str
    nfz_violations: int
    distance_m: NonNeg
    mission_time_s: NonNeg
    dropped_goals: list[DroppedGoal] = []
    goals: list[GoalReport] = []


MissionTopic = ActionDispatch | ActionFeedback
StatusTopic = MissionStatus | MissionSummary


class LogMessage(Message, frozen=True, kw_only=True, tag="log"):
    level: Literal["debug", "info", "warning", "error"]
    service: str
    text: str
