"""Infeasibility found before any search, explained in one line naming the goal.

A goal is feasible at all only if, from the best base with a full battery, the drone can fly
to its region, do it and still reach the nearest base with the reserve (the model's margins).
"""

from __future__ import annotations

import math

from harpia.services.planning.problem import Instance, Task


def _goal_label(t: Task) -> str:
    return t.kind if t.kind == "take_image" else f"pulverize_region ({t.agent})"


def need_pct(inst: Instance, t: Task) -> tuple[float, float]:
    """(battery % needed for goal t from the best base, % needed just to go there and back)."""
    rate, v = inst.discharge, inst.speed
    home = inst.base_distance(t.region)
    if home is None:
        return math.inf, math.inf
    back = rate * (home / v + inst.climb_s)
    best = best_reach = math.inf
    for b in inst.bases:
        d = inst.d(b, t.region)
        if d is None:
            continue
        leg = rate * (inst.climb_s + d / v)
        reach = leg + max(inst.region_margin, back + inst.reserve)
        best_reach = min(best_reach, reach)
        best = min(best, leg + max(inst.region_margin, rate * inst.task_s(t) + back + inst.reserve))
    return best, best_reach


def infeasible_reason(inst: Instance) -> str:
    """'' when no goal is ruled out; else one line naming the first goal that cannot be done."""
    cap = 100.0
    for t in inst.tasks:
        need, reach = need_pct(inst, t)
        if reach > cap:
            return f"{t.region} is beyond range even from the nearest base"
        if need > cap:
            return f"{t.region}: {_goal_label(t)} needs {need:.0f} % battery from the nearest base at this health"
    rate = inst.discharge
    takeoff = inst.climb_s if inst.landed0 else 0.0
    legs = [
        rate * (d / inst.speed + takeoff + inst.climb_s) for b in inst.bases if (d := inst.d(inst.start, b)) is not None
    ]
    if not legs or (inst.battery0 - min(legs) < inst.base_margin and inst.start not in inst.bases):
        return f"the drone cannot reach a base from {inst.start} with {inst.battery0:.0f} % battery"
    lonely_end = not any(inst.d(b, inst.end) is not None for b in inst.bases if b != inst.end)
    if lonely_end and inst.start != inst.end and inst.d(inst.start, inst.end) is None:
        return f"mission end {inst.end} cannot be reached"
    return ""
