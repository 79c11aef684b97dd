"""A small fixed problem the planning shell solves once before it goes live.

The first plan of a process pays for the first use of unified-planning's expression manager,
the shared domain (model.py) and the validator; solving this problem at start-up moves that
cost out of the first mission's plan. Every cache it fills is a pure memo: plans are the same
whether the process warmed up or not.
"""

from __future__ import annotations

from harpia.schemas.drone import DroneProfile
from harpia.schemas.goals import Goal, MissionSpec
from harpia.schemas.planning import Distance, DroneState, PlanningProblem, RegionCost

# Two bases and two regions on a line (metres): a survey and a spray, so both task actions, the
# tank and a base stop are grounded.
_POINTS = {"base_1": 0.0, "base_2": 900.0, "region_1": 300.0, "region_2": 600.0}


def warmup_problem(profile: DroneProfile | None = None) -> PlanningProblem:
    prof = profile or DroneProfile()
    names = list(_POINTS)
    return PlanningProblem(
        problem_id="warm-up",
        map_name="warm-up",
        mission=MissionSpec(
            name="warm-up",
            start="base_1",
            end="base_2",
            goals=[
                Goal(action="take_image", region="region_1"),
                Goal(action="pulverize", region="region_2", agent=prof.tank.agents[0]),
            ],
        ),
        profile=prof,
        health=1.0,
        discharge_pct_s=prof.battery.discharge_pct_s,
        state=DroneState(at="base_1", lon=0.0, lat=0.0, battery_pct=100.0),
        distances=[
            Distance(a=a, b=b, m=abs(_POINTS[a] - _POINTS[b])) for i, a in enumerate(names) for b in names[i + 1 :]
        ],
        coverage=[RegionCost(region=r, survey_m=400.0, spray_m=250.0) for r in ("region_1", "region_2")],
        bases=["base_1", "base_2"],
    )
