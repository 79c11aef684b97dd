"""Fault detection: the mission manager's question before each action, and the decision."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec
from harpia.schemas.base import Message, Name, NonNeg, Pct
from harpia.schemas.planning import PlanAction

Prob = Annotated[float, msgspec.Meta(ge=0.0, le=1.0)]


class FaultQuery(Message, frozen=True, kw_only=True, tag="fault_query"):
    query_id: Annotated[int, msgspec.Meta(ge=0)]
    plan_id: Name
    next_index: Annotated[int, msgspec.Meta(ge=0)]
    remaining: list[PlanAction]  # the plan's actions from next_index on, with expected battery
    battery_pct: Pct  # observed now
    telemetry_seq: Annotated[int, msgspec.Meta(ge=0)] = 0  # last telemetry the mission saw
    planned_discharge_pct_s: Annotated[float, msgspec.Meta(gt=0.0)] = 0.042
    reserve_pct: Pct = 5.0
    abort_pct: Pct = 20.0
    base_margin_pct: Pct = 5.0
    nearest_base_battery_pct: NonNeg = 0.0  # battery a flight from here to the nearest base needs


class FaultDecision(Message, frozen=True, kw_only=True, tag="fault_decision"):
    query_id: Annotated[int, msgspec.Meta(ge=0)]
    plan_id: Name
    next_index: Annotated[int, msgspec.Meta(ge=0)]
    decision: Literal["continue", "replan", "return"]
    reason: str
    p_next: Prob
    p_plan: Prob
    battery_pct: Pct
    health_est: Annotated[float, msgspec.Meta(ge=0.0, le=1.5)] = 1.0
    discharge_pct_s_est: NonNeg = 0.0
    wall_decision_time_s: NonNeg = 0.0
