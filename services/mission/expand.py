"""How one plan action becomes vehicle work: the steps the mission manager runs in order.

A step is either a question to path planning (a route to a location, a coverage pattern) or a
vehicle command; a step that needs a route waits for the reply and turns it into a FlyRoute.
Pure data, no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from harpia.schemas.planning import PlanAction

StepKind = Literal["takeoff", "route", "coverage", "land", "recharge", "refill", "clean"]


@dataclass(frozen=True)
class Step:
    kind: StepKind
    target: str = ""  # location name (route), region (coverage), agent (refill)
    task: Literal["transit", "survey", "spray"] = "transit"


def expand(action: PlanAction, airborne: bool) -> list[Step]:
    """The steps of an action, given whether the drone is in the air when it starts."""
    a = action.args
    lift = [] if airborne else [Step("takeoff")]
    match action.name:
        case "go_to":
            return [*lift, Step("route", a[1])]
        case "go_to_base":
            return [*lift, Step("route", a[1]), Step("land", a[1])]
        case "take_image":
            return [*lift, Step("coverage", a[0], "survey")]
        case "pulverize_region":
            return [*lift, Step("coverage", a[0], "spray")]
        case "recharge_battery":
            return [*([Step("land", a[0])] if airborne else []), Step("recharge", a[0])]
        case "recharge_input":
            return [*([Step("land", a[0])] if airborne else []), Step("refill", a[1])]
        case "clean_camera":
            return [*([Step("land", a[0])] if airborne else []), Step("clean", a[0])]
    raise ValueError(f"unknown action {action.name!r}")


def destination(action: PlanAction, here: str) -> str:
    """Where the drone is once the action is done."""
    if action.name in ("go_to", "go_to_base"):
        return action.args[1]
    return action.args[0] if action.args else here
