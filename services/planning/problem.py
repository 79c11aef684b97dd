"""From a mission (or a PlanningProblem) to the numbers every engine plans with.

`problem_from_mission` builds the initial PlanningProblem (the goal manager calls it too);
`instance` turns any PlanningProblem into an `Instance`: the goals still to achieve, the
route lengths and the drone's physics, checked once, so that the UP model (model.py), the fast
engine (fast.py) and the feasibility pre-check (feasibility.py) all read the same values.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from harpia.schemas import motion
from harpia.schemas.drone import DroneProfile
from harpia.schemas.errors import InputError
from harpia.schemas.geo import FarmMap
from harpia.schemas.goals import Goal, MissionSpec
from harpia.schemas.planning import Chunk, Distance, DroneState, PatternCost, PlanningProblem, RegionCost
from harpia.schemas.sensors import spray_geometry, survey_geometry

HERE = "here"
TaskKind = Literal["take_image", "pulverize_region"]


@dataclass(frozen=True)
class Task:
    """One goal to plan: image a region, or spray it with an agent; or one sortie's share of
    such a goal (sorties.py), at the location `region` names (the chunk)."""

    kind: TaskKind
    region: str
    agent: str = ""
    goal_region: str = ""  # a chunk's goal region ("": region itself)
    seq: int = 0  # a chunk's place among its goal's chunks (1, 2, ...); 0: not a chunk

    @property
    def goal(self) -> Task:
        """The goal this task belongs to (itself unless a chunk)."""
        return Task(self.kind, self.goal_region, self.agent) if self.goal_region else self


@dataclass(frozen=True)
class Instance:
    """A PlanningProblem reduced to what the engines need (all lengths in m, times in s)."""

    problem: PlanningProblem
    start: str
    end: str
    bases: tuple[str, ...]
    regions: tuple[str, ...]
    agents: tuple[str, ...]
    tasks: tuple[Task, ...]
    dist: dict[tuple[str, str], float]
    survey_m: dict[str, float]
    spray_m: dict[str, float]
    spray_l: dict[str, float]  # litres a spray task at this location needs
    speed: float
    discharge: float  # %/s, effective
    recharge: float  # %/s
    climb_s: float  # transit altitude / climb speed: the take-off and the landing each
    refill_s: float
    clean_s: float
    tank_capacity: float  # litres
    region_margin: float
    base_margin: float
    reserve: float
    battery0: float
    landed0: bool
    agent0: str
    tank0: float  # litres
    clean0: bool
    chunks: tuple[Chunk, ...] = ()  # the sortie locations among the tasks (sorties.py)
    unsplittable: tuple[tuple[Task, str], ...] = ()  # goals no split into sorties can do, and why

    def d(self, a: str, b: str) -> float | None:
        """Route length a -> b, None when the paths service gave none (unreachable)."""
        if a == b:
            return 0.0
        return self.dist.get((a, b))

    def base_distance(self, loc: str) -> float | None:
        """Route length from `loc` to its nearest base."""
        ds = [x for b in self.bases if (x := self.d(loc, b)) is not None]
        return min(ds) if ds else None

    def task_s(self, t: Task) -> float:
        length = self.survey_m[t.region] if t.kind == "take_image" else self.spray_m[t.region]
        return length / self.speed


ABORT_BAND_PCT = 5.0


def leg_m(route_m: float, prof: DroneProfile) -> float:
    """A route's length as the model's distance: the metres at cruise speed that flying it takes,
    the stops between the pieces the mission flies it in included (schemas/motion.py)."""
    accel = prof.max_accel_mps2 * motion.REFERENCE_ACCEL_FRACTION
    stops = (motion.pieces(route_m) - 1) * motion.stop_s(prof.cruise_speed_mps, accel)
    return route_m + stops * prof.cruise_speed_mps


def _alt_change_m(prof: DroneProfile, task_alt_m: float) -> float:
    """The climb to a task's altitude and back, as metres flown at cruise speed."""
    return 2.0 * abs(task_alt_m - prof.transit_alt_m) / prof.climb_speed_mps * prof.cruise_speed_mps


def goal_task(g: Goal, profile: DroneProfile) -> Task:
    if g.action == "take_image":
        return Task("take_image", g.region)
    return Task("pulverize_region", g.region, g.agent or profile.tank.agents[0])


def remaining_tasks(p: PlanningProblem) -> tuple[Task, ...]:
    """mission.goals minus achieved, in mission order, without duplicates."""
    done = {goal_task(g, p.profile) for g in p.achieved}
    out: list[Task] = []
    for g in p.mission.goals:
        t = goal_task(g, p.profile)
        if t not in done and t not in out:
            out.append(t)
    return tuple(out)


def instance(p: PlanningProblem) -> Instance:
    """Check a PlanningProblem and reduce it; InputError names the field at fault."""
    cov = {c.region: c for c in p.coverage}
    dist: dict[tuple[str, str], float] = {}
    names: set[str] = set()
    for row in p.distances:
        m = leg_m(row.m, p.profile)
        for key in ((row.a, row.b), (row.b, row.a)):
            # Keep the shorter of two rows for one pair: both are valid routes.
            dist[key] = min(m, dist.get(key, m))
        names.update((row.a, row.b))
    bases = tuple(sorted(p.bases)) if p.bases else tuple(sorted(n for n in names if n not in cov and n != HERE))
    start = p.state.at or HERE
    on_pattern = any(pr.drone_here for pr in p.progress)
    if start == HERE and not on_pattern and not any(HERE in k for k in dist):
        raise InputError(f"problem {p.problem_id}: state.at is empty but distances hold no row for {HERE!r}")
    if start != HERE and start not in bases and start not in names:
        raise InputError(f"problem {p.problem_id}: state.at: {start!r} is in no distance row")
    if p.mission.end not in bases:
        raise InputError(f"problem {p.problem_id}: mission.end: {p.mission.end!r} is not a base")
    tasks = remaining_tasks(p)
    agents = tuple(dict.fromkeys([*p.profile.tank.agents, *(t.agent for t in tasks if t.agent)]))
    for t in tasks:
        if t.region not in cov:
            raise InputError(f"problem {p.problem_id}: coverage: no RegionCost for {t.region!r}")
        if t.agent and t.agent not in p.profile.tank.agents:
            raise InputError(f"problem {p.problem_id}: goal {t.region}: unknown agent {t.agent!r}")
    st = p.state
    if st.tank_agent and st.tank_agent not in agents:
        raise InputError(f"problem {p.problem_id}: state.tank_agent: unknown agent {st.tank_agent!r}")
    prof = p.profile
    # At a region or "here" the drone is in the air whatever `airborne` says.
    landed = start in bases and not st.airborne
    inst = Instance(
        problem=p,
        start=start,
        end=p.mission.end,
        bases=bases,
        regions=tuple(sorted(cov)),
        agents=agents,
        tasks=tasks,
        dist=dist,
        # The drone climbs from the transit altitude to the survey (or spray) altitude and comes
        # back: that time, as distance at cruise speed, belongs to the task (measured: without
        # it a survey took 21 % longer than planned and fault detection saw a 1.23x drain).
        survey_m={r: c.survey_m + _alt_change_m(prof, survey_geometry(prof).alt_m) for r, c in cov.items()},
        spray_m={r: c.spray_m + _alt_change_m(prof, prof.tank.spray_alt_m) for r, c in cov.items()},
        # Without the goal's own pattern: the whole tour sprayed, an upper bound on the litres.
        spray_l={r: c.spray_m * spray_geometry(prof).litres_per_m for r, c in cov.items()},
        speed=prof.cruise_speed_mps,
        discharge=p.discharge_pct_s,
        recharge=prof.battery.recharge_pct_s,
        climb_s=prof.transit_alt_m / prof.climb_speed_mps,
        refill_s=prof.tank.refill_s,
        clean_s=prof.camera.clean_s,
        tank_capacity=prof.tank.capacity_l,
        # Fault detection sends the drone home at abort_pct (20 %) between actions: a plan that
        # leaves it lower anywhere in the air would be cut short, so the margin after every
        # airborne action is at least the abort level plus a band for the rate's uncertainty.
        region_margin=max(prof.region_margin_pct, prof.abort_pct + ABORT_BAND_PCT),
        # Arriving at a base with exactly the landing reserve leaves fault detection a coin toss
        # (P = 0.5 that the reserve holds): plan arrivals a band above it.
        base_margin=max(prof.base_margin_pct, prof.reserve_pct + ABORT_BAND_PCT),
        reserve=prof.reserve_pct,
        battery0=st.battery_pct,
        landed0=landed,
        agent0=st.tank_agent if st.tank_l > 0 else "",
        tank0=st.tank_l if st.tank_agent else 0.0,
        clean0=st.camera_clean,
    )
    return split_sorties(inst)


def split_sorties(inst: Instance) -> Instance:
    from harpia.services.planning.sorties import expand  # sorties reads Instance: a cycle otherwise

    return expand(inst)


def problem_from_mission(
    fmap: FarmMap,
    profile: DroneProfile,
    mission: MissionSpec,
    health: float,
    distances: list[Distance],
    coverage: list[RegionCost],
    uav: str = "uav1",
    patterns: list[PatternCost] | None = None,
) -> PlanningProblem:
    """The initial problem: landed at mission.start, battery 100 %, tank empty, camera clean."""
    if not 0.0 < health <= 1.0:
        raise InputError(f"health {health}: must be in (0, 1]")
    lon, lat = fmap.to_wgs84(*fmap.location(mission.start))
    return PlanningProblem(
        uav=uav,
        problem_id=f"{mission.name}-0",
        map_name=fmap.name,
        mission=mission,
        profile=profile,
        health=health,
        discharge_pct_s=profile.battery.discharge_pct_s / health,
        state=DroneState(at=mission.start, lon=lon, lat=lat, battery_pct=100.0),
        distances=distances,
        coverage=coverage,
        patterns=list(patterns or []),
        bases=sorted(fmap.bases),
    )
