"""Plans as plans of the UP model, re-timed exactly and checked by unified-planning's validator.

An engine hands over a sequence of (action, args), possibly with its own durations. The
sequence is re-timed with exact rational durations of the model (the same Fractions model.py
puts in the problem), each action starting SEPARATION_S after the previous one ends (the
validator applies an action's end effects after any start at the same instant), and the
engine's durations must agree with the exact ones within DURATION_TOLERANCE_S.
"""

from __future__ import annotations

import bisect
import itertools
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, Literal, cast

import harpia.services.planning.uplib  # noqa: F401  (first: UP without ConfigSpace, see uplib)
from harpia.schemas.planning import PlanAction
from harpia.services.planning.model import Model, q
from harpia.services.planning.problem import Instance
from unified_planning.engines.plan_validator import TimeTriggeredPlanValidator
from unified_planning.engines.results import ValidationResultStatus
from unified_planning.model import FNode, Parameter
from unified_planning.plans import ActionInstance, TimeTriggeredPlan

# The values of PlanAction.name (schemas/planning.py): the domain's actions.
ActionName = Literal[
    "go_to", "go_to_base", "take_image", "pulverize_region", "recharge_battery", "recharge_input", "clean_camera"
]

SEPARATION_S = Fraction(1, 100)
DURATION_TOLERANCE_S = 1e-3


@dataclass(frozen=True)
class Timed:
    name: str
    args: tuple[str, ...]
    start: Fraction
    duration: Fraction
    battery_before: Fraction
    battery_after: Fraction


def _dist(inst: Instance, a: str, b: str) -> Fraction:
    d = inst.d(a, b)
    if d is None:
        raise ValueError(f"no route {a} -> {b}")
    return Fraction(q(d))


def exact_schedule(
    inst: Instance,
    seq: Sequence[tuple[str, Sequence[str]]],
    starts: Sequence[Fraction] | None = None,
) -> list[Timed]:
    """Exact durations and battery along `seq` (starts: the engine's, or back to back)."""
    v, rate, climb = q(inst.speed), q(inst.discharge), q(inst.climb_s)
    bat = q(inst.battery0)
    landed = inst.landed0
    t = Fraction(0)
    out: list[Timed] = []
    for i, (name, args) in enumerate(seq):
        before = bat
        takeoff = climb if landed else Fraction(0)
        if name == "go_to":
            dur = _dist(inst, args[0], args[1]) / v + takeoff
            bat -= rate * dur
            landed = False
        elif name == "go_to_base":
            dur = _dist(inst, args[0], args[1]) / v + takeoff + climb
            bat -= rate * dur
            landed = True
        elif name == "take_image":
            dur = q(inst.survey_m[args[0]]) / v
            bat -= rate * dur
        elif name == "pulverize_region":
            dur = q(inst.spray_m[args[0]]) / v
            bat -= rate * dur
        elif name == "recharge_battery":
            dur = (100 - bat) / q(inst.recharge)
            bat = Fraction(100)
        elif name == "recharge_input":
            dur = q(inst.refill_s)
        elif name == "clean_camera":
            dur = q(inst.clean_s)
        else:
            raise ValueError(f"unknown action {name!r}")
        start = starts[i] if starts is not None else t
        out.append(Timed(name, tuple(args), start, dur, before, bat))
        t = start + dur + SEPARATION_S
    return out


def up_plan(model: Model, sched: Sequence[Timed]) -> TimeTriggeredPlan:
    timed = [
        (s.start, ActionInstance(model.actions[s.name], [model.objects[a] for a in s.args]), s.duration) for s in sched
    ]
    return TimeTriggeredPlan(timed, model.problem.environment)


# Grounded conditions and effects kept across validations (see _Validator); cleared when full.
GROUND_CACHE_SIZE = 4096
_GroundKey = tuple[FNode, tuple[Parameter, ...], tuple[FNode, ...]]
_ground_cache: dict[_GroundKey, FNode] = {}


class _Validator(TimeTriggeredPlanValidator):  # type: ignore[misc]  # UP ships no type hints
    """unified-planning's validator, with its grounding memoised.

    The stock validator substitutes an action's parameters into every condition and effect of
    every action instance of the plan, each time (a quarter of its time). Expressions of one
    environment are hash-consed and immutable, so a substitution is a pure function of the
    formula, the parameters and their values: the same grounded expression, looked up instead
    of rebuilt. Everything else (states, effects, condition checks) is the stock validator's."""

    def __init__(self, *args: Any, **kw: Any) -> None:
        super().__init__(*args, **kw)
        self._trace_id = -1
        self._trace_keys: list[Fraction] = []  # the trace's times, sorted (see _states_in_interval)

    def _states_in_interval(
        self, trace: dict[Fraction, Any], start: Fraction, end: Fraction | None, open_interval: bool
    ) -> Iterator[tuple[Fraction, Any]]:
        """The stock method's answer by bisection over the trace's sorted times.

        The stock one scans the whole trace for every condition of every action: quadratic in the
        plan's length, 27 s of a 405-action plan of sorties (Fraction comparisons, in Python). The
        trace only grows, in time order, so its times are kept sorted as they come."""
        keys = self._keys_of(trace)
        below = bisect.bisect_left(keys, start)  # keys[:below] < start
        upto = bisect.bisect_right(keys, start)  # keys[:upto] <= start
        before = keys[below - 1] if below else Fraction(-1)
        equal = keys[upto - 1] if upto else Fraction(-1)
        inside = keys[upto:] if end is None else keys[upto : bisect.bisect_left(keys, end)]
        if not open_interval:
            yield before, trace[before]
        if equal != before and equal != end:
            yield equal, trace[equal]
        for x in inside:
            yield x, trace[x]

    def _keys_of(self, trace: dict[Fraction, Any]) -> list[Fraction]:
        keys = self._trace_keys
        if self._trace_id != id(trace) or len(trace) < len(keys):
            self._trace_id, keys[:] = id(trace), sorted(trace)
        elif len(trace) > len(keys):
            for k in itertools.islice(trace, len(keys), None):
                bisect.insort(keys, k)
        return keys

    def _ground_expression(self, formula: FNode, ai: ActionInstance | None, *more: Any, **kw: Any) -> FNode:
        # A private hook of UP's: should a release call it with more arguments, do as UP does.
        if more or kw:
            return super()._ground_expression(formula, ai, *more, **kw)
        if ai is None:
            return formula
        key = (formula, tuple(ai.action.parameters), tuple(ai.actual_parameters))
        g = _ground_cache.get(key)
        if g is None:
            if len(_ground_cache) >= GROUND_CACHE_SIZE:
                _ground_cache.clear()
            g = _ground_cache[key] = super()._ground_expression(formula, ai)
        return g


def check(model: Model, plan: TimeTriggeredPlan) -> tuple[bool, str]:
    """unified-planning's verdict on a plan: (valid, reason when not)."""
    res = _Validator().validate(model.problem, plan)
    if res.status == ValidationResultStatus.VALID:
        return True, ""
    reason = str(res.reason) if res.reason is not None else "invalid"
    if res.inapplicable_action is not None:
        reason += f": {res.inapplicable_action}"
    return False, reason


def durations_agree(engine_s: Sequence[float], sched: Sequence[Timed]) -> bool:
    return len(engine_s) == len(sched) and all(
        abs(d - float(s.duration)) <= DURATION_TOLERANCE_S for d, s in zip(engine_s, sched, strict=True)
    )


def plan_actions(sched: Sequence[Timed]) -> list[PlanAction]:
    return [
        PlanAction(
            # exact_schedule rejects any other name, so this is one of PlanAction's
            name=cast(ActionName, s.name),
            args=list(s.args),
            start_s=round(float(s.start), 6),
            duration_s=round(float(s.duration), 6),
            battery_before_pct=round(float(s.battery_before), 4),
            battery_after_pct=round(float(s.battery_after), 4),
        )
        for s in sched
    ]


def makespan(sched: Sequence[Timed]) -> float:
    return float(max((s.start + s.duration for s in sched), default=Fraction(0)))
