"""Infeasibility found before any search, explained in one line naming the goal.

A goal is feasible at all only if, from the best base with a full battery, the drone can fly
to its region, do it and still reach the nearest base with the reserve (the model's margins).
"""

from __future__ import annotations

import math

from harpia.services.planning.problem import Instance, Task


def _goal_label(t: Task) -> str:
    what = t.kind if t.kind == "take_image" else f"pulverize_region ({t.agent})"
    return f"{what}, sortie {t.seq}" if t.seq else what


def reachable_bases(inst: Instance) -> list[str]:
    """Bases the drone can get to from its state: a first leg on the battery it has, then legs
    between bases on full batteries (each landing with the base margin)."""
    rate, v, climb = inst.discharge, inst.speed, inst.climb_s
    takeoff = climb if inst.landed0 else 0.0
    seen: list[str] = []
    for b in inst.bases:
        d = inst.d(inst.start, b)
        if d is not None and (b == inst.start or inst.battery0 - rate * (takeoff + d / v + climb) >= inst.base_margin):
            seen.append(b)
    todo = list(seen)
    while todo:
        a = todo.pop()
        for b in inst.bases:
            d = inst.d(a, b)
            if b not in seen and d is not None and 100.0 - rate * (2 * climb + d / v) >= inst.base_margin:
                seen.append(b)
                todo.append(b)
    return sorted(seen)


def need_pct(inst: Instance, t: Task, bases: list[str] | None = None) -> tuple[float, float]:
    """(battery % goal t needs from the best of `bases` (default: all) on a full battery,
    % needed just to fly there and be able to return)."""
    rate, v = inst.discharge, inst.speed
    home = inst.base_distance(t.region)
    if home is None:
        return math.inf, math.inf
    back = rate * (home / v + inst.climb_s)
    best = best_reach = math.inf
    for b in inst.bases if bases is None else bases:
        d = inst.d(b, t.region)
        if d is None:
            continue
        leg = rate * (inst.climb_s + d / v)
        reach = leg + max(inst.region_margin, back + max(inst.reserve, inst.base_margin))
        best_reach = min(best_reach, reach)
        # The model's conditions on a task: region_margin left after it, and the reserve at the
        # nearest base after flying there.
        best = min(
            best, leg + rate * inst.task_s(t) + max(inst.region_margin, back + max(inst.reserve, inst.base_margin))
        )
    return best, best_reach


def _from_start(inst: Instance, t: Task) -> bool:
    """Whether goal t can be done on the battery the drone has now, before any base."""
    home = inst.base_distance(t.region)
    d = inst.d(inst.start, t.region)
    if home is None or d is None:
        return False
    rate, v = inst.discharge, inst.speed
    leg = rate * ((inst.climb_s if inst.landed0 else 0.0) + d / v)
    back = rate * (home / v + inst.climb_s)
    return bool(
        leg + rate * inst.task_s(t) + max(inst.region_margin, back + max(inst.reserve, inst.base_margin))
        <= inst.battery0
    )


def _task_reason(inst: Instance, t: Task, bases: list[str]) -> str:
    """Why goal (or sortie) t cannot be done on its own from any reachable base ('' if it can)."""
    if _from_start(inst, t):
        return ""
    need, reach = need_pct(inst, t, bases)
    if reach > 100.0:
        return f"{t.goal.region} is beyond range even from the nearest base"
    if need > 100.0:
        return f"{t.goal.region}: {_goal_label(t)} needs {need:.0f} % battery from the nearest base at this health"
    return ""


def infeasible_reason(inst: Instance) -> str:
    """'' when no goal is ruled out; else one line naming the first goal that cannot be done."""
    bases = reachable_bases(inst)
    if not bases:
        return f"the drone cannot reach a base from {inst.start} with {inst.battery0:.0f} % battery"
    if inst.end not in bases:
        return f"mission end {inst.end} cannot be reached from {inst.start} within the battery"
    for _, why in inst.unsplittable:
        return why
    for t in inst.tasks:
        why = _task_reason(inst, t, bases)
        if why:
            return why
    return ""


def infeasible_tasks(inst: Instance) -> list[tuple[Task, str]]:
    """Every goal that cannot be done on its own from any reachable base (in mission order), each
    with its own reason, so that a mission can go on without them when the battery turns out
    weaker than planned and say why of each."""
    bases = reachable_bases(inst)
    out: list[tuple[Task, str]] = list(inst.unsplittable)
    for t in inst.tasks:
        why = _task_reason(inst, t, bases)
        if why and all(t.goal != g for g, _ in out):
            out.append((t.goal, why))
    return out
