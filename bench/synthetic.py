"""Seeded generated farms: PlanningProblems with straight-line distances, for tests and the bench.

Real missions get obstacle-aware route lengths from the paths service; these problems only need
distances that satisfy the triangle inequality, so straight lines between random points do.
"""

from __future__ import annotations

import math

import numpy as np
from harpia.schemas.drone import DroneProfile
from harpia.schemas.goals import Goal, MissionSpec
from harpia.schemas.planning import Distance, DroneState, PlanningProblem, RegionCost


def generated_problem(
    seed: int,
    n_goals: int,
    n_bases: int = 3,
    n_regions: int = 8,
    size_m: float = 1500.0,
    health: float = 1.0,
    profile: DroneProfile | None = None,
    spray_share: float = 0.5,
) -> PlanningProblem:
    """A random farm (bases, regions with survey/spray lengths) and a mission of n_goals goals."""
    rng = np.random.default_rng(seed)
    prof = profile or DroneProfile()
    pts: dict[str, tuple[float, float]] = {}
    for i in range(n_bases):
        pts[f"base_{i + 1}"] = (float(rng.uniform(0, size_m)), float(rng.uniform(0, size_m)))
    regions = [f"region_{i + 1}" for i in range(n_regions)]
    for r in regions:
        pts[r] = (float(rng.uniform(0, size_m)), float(rng.uniform(0, size_m)))
    names = list(pts)
    dists = [
        Distance(a=a, b=b, m=round(math.dist(pts[a], pts[b]), 3)) for i, a in enumerate(names) for b in names[i + 1 :]
    ]
    cov = [
        RegionCost(
            region=r, survey_m=round(float(rng.uniform(300, 1500)), 1), spray_m=round(float(rng.uniform(150, 500)), 1)
        )
        for r in regions
    ]
    goals: list[Goal] = []
    pairs = [(a, r) for r in regions for a in ("take_image", "pulverize")]
    order = rng.permutation(len(pairs))
    for k in order:
        if len(goals) == n_goals:
            break
        action, r = pairs[int(k)]
        if action == "pulverize" and rng.uniform() > spray_share:
            continue
        agent = prof.tank.agents[int(rng.integers(len(prof.tank.agents)))] if action == "pulverize" else ""
        goals.append(Goal(action="pulverize" if action == "pulverize" else "take_image", region=r, agent=agent))
    for k in order:  # spray_share may leave goals short: fill with images
        if len(goals) == n_goals:
            break
        g = Goal(action="take_image", region=pairs[int(k)][1])
        if g not in goals:
            goals.append(g)
    bases = [n for n in names if n.startswith("base_")]
    start = bases[0]
    end = bases[int(rng.integers(len(bases)))]
    return PlanningProblem(
        problem_id=f"gen-{seed}-{n_goals}",
        map_name=f"generated-{seed}",
        mission=MissionSpec(name=f"gen-{seed}", start=start, end=end, goals=goals),
        profile=prof,
        health=health,
        discharge_pct_s=prof.battery.discharge_pct_s / health,
        state=DroneState(at=start, lon=0.0, lat=0.0, battery_pct=100.0),
        distances=dists,
        coverage=cov,
        bases=bases,
    )


def line_problem(
    xs: dict[str, float],
    goals: list[Goal],
    start: str = "base_1",
    end: str = "base_1",
    survey_m: float = 500.0,
    spray_m: float = 300.0,
    health: float = 1.0,
    state: DroneState | None = None,
    profile: DroneProfile | None = None,
    achieved: list[Goal] | None = None,
) -> PlanningProblem:
    """A hand-made farm on a line: names starting with "base" are bases, the rest regions;
    "here" (if given) is the drone's position. Distances are |x_a - x_b| (m)."""
    prof = profile or DroneProfile()
    names = list(xs)
    dists = [Distance(a=a, b=b, m=abs(xs[a] - xs[b])) for i, a in enumerate(names) for b in names[i + 1 :]]
    regions = [n for n in names if not n.startswith("base") and n != "here"]
    return PlanningProblem(
        problem_id="line",
        map_name="line",
        mission=MissionSpec(name="line", start=start, end=end, goals=goals),
        profile=prof,
        health=health,
        discharge_pct_s=prof.battery.discharge_pct_s / health,
        state=state or DroneState(at=start, lon=0.0, lat=0.0, battery_pct=100.0),
        achieved=achieved or [],
        distances=dists,
        coverage=[RegionCost(region=r, survey_m=survey_m, spray_m=spray_m) for r in regions],
        bases=[n for n in names if n.startswith("base")],
    )
