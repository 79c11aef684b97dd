"""Fault detection against the real vehicle simulator, in process (both pure cores, no mesh).

A shipped map, its first base, its regions as imaging goals; routes from the paths service's
exact planner (visibility graph) and its survey patterns; fault_sim.py's greedy planner on those route
lengths; the vehicle core (stochastic wind, effort, health) flies each action as the mission
manager would command it (arm, take off, fly the route, survey, return to base and land,
recharge), and its telemetry feeds the fault core, which is asked before every action.
Used by the benchmark and by a unit test; it is a harness, not the mission service.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, cast

import msgspec
import numpy as np
from harpia.bench import fault_sim as sim
from harpia.schemas.base import GeoPoint
from harpia.schemas.drone import DEFAULT_PROFILE
from harpia.schemas.fault import FaultDecision, FaultQuery
from harpia.schemas.geo import FarmMap, resolve_map
from harpia.schemas.planning import PlanAction
from harpia.schemas.routing.collision import collision_model
from harpia.schemas.routing.route import NoRoute
from harpia.schemas.telemetry import Telemetry, VehicleStatus
from harpia.schemas.topics import FAULT_DECISION, FAULT_QUERY, VEHICLE_COMMAND, VEHICLE_REPLY, VEHICLE_TELEMETRY
from harpia.schemas.vehicle import Arm, CommandAck, FlyRoute, Recharge, ReturnToBase, Takeoff, VehicleReply
from harpia.services.fault.core import FaultParams, make_core
from harpia.services.fault.estimator import EstimatorParams
from harpia.services.paths import planners
from harpia.services.paths.coverage import coverage
from harpia.services.vehicle import core as vehicle
from harpia.services.vehicle.wind import WindConfig

XY = tuple[float, float]


class MapPlaces:
    """sim.Places on a real map: visibility-graph route lengths and survey patterns."""

    def __init__(self, fmap: FarmMap, base: str, regions: list[str]) -> None:
        self.fmap, self.base, self.regions = fmap, base, regions
        self.cm = collision_model(fmap)
        self._routes: dict[tuple[int, int], list[XY]] = {}
        self._survey: dict[int, list[XY]] = {}

    def xy(self, i: int) -> XY:
        x, y = self.fmap.location(self.base if i < 0 else self.regions[i])
        return (float(x), float(y))

    def route(self, a: int, b: int) -> list[XY]:
        key = (a, b)
        if key not in self._routes:
            r = planners.run("visgraph", self.cm, self.xy(a), self.xy(b), np.random.default_rng(0))
            if isinstance(r, NoRoute):
                raise ValueError(f"no route {a} -> {b}: {r.reason}")
            self._routes[key] = list(r.points)
        return self._routes[key]

    def survey(self, g: int) -> list[XY]:
        """Location -> the region's lawnmower pattern -> back to the location."""
        if g not in self._survey:
            cov = coverage(self.fmap, self.regions[g], "survey", DEFAULT_PROFILE, self.cm)
            if isinstance(cov, NoRoute):
                raise ValueError(f"no survey of {self.regions[g]}: {cov.reason}")
            pts = list(cov.points)
            here = self.xy(g)
            into = self._between(here, pts[0])
            back = self._between(pts[-1], here)
            self._survey[g] = [*into, *pts[1:], *back[1:]]
        return self._survey[g]

    def _between(self, a: XY, b: XY) -> list[XY]:
        r = planners.run("visgraph", self.cm, a, b, np.random.default_rng(0))
        return list(r.points) if not isinstance(r, NoRoute) else [a, b]

    def dist(self, a: int, b: int) -> float:
        return _length(self.route(a, b)) if a != b else 0.0

    def work_m(self, g: int) -> float:
        return _length(self.survey(g))


def _length(pts: list[XY]) -> float:
    return float(sum(np.hypot(x1 - x0, y1 - y0) for (x0, y0), (x1, y1) in itertools.pairwise(pts)))


@dataclass
class Run:
    status: str  # completed | returned | infeasible | failsafe | rejected
    final_pct: float
    min_pct: float
    goals_done: int
    replans: int
    decisions: list[FaultDecision] = field(default_factory=list)
    reason: str = ""
    base_arrivals: list[float] = field(default_factory=list)  # battery at each landing at the base
    abort_hit: bool = False  # asked while airborne at <= abort_pct: the hard rule would have returned

    @property
    def safe(self) -> bool:
        """Landed with the reserve every time, and no failsafe landing in the field."""
        return self.status not in ("failsafe", "rejected") and all(b >= 5.0 for b in self.base_arrivals)


Decide = Callable[[FaultQuery], FaultDecision]


def blind(q: FaultQuery) -> FaultDecision:
    """No fault detection at all: every action goes (the counterfactual of a replan)."""
    return FaultDecision(
        query_id=q.query_id,
        plan_id=q.plan_id,
        next_index=q.next_index,
        decision="continue",
        reason="",
        p_next=1.0,
        p_plan=1.0,
        battery_pct=q.battery_pct,
    )


class Loop:
    def __init__(self, places: MapPlaces, health: float, seed: int, wind: WindConfig) -> None:
        self.places = places
        self.fmap = places.fmap
        self.vstep, self.vst = vehicle.make_core(self.fmap, DEFAULT_PROFILE, health, seed, places.base, wind=wind)
        self.fstep, self.fst = make_core(
            FaultParams(estimator=EstimatorParams(nominal_rate=DEFAULT_PROFILE.battery.discharge_pct_s))
        )
        self.seq, self.cmd_id = 0, 0
        self.tel: Telemetry | None = None
        self.min_pct = 100.0
        self.failsafe = False

    def command(self, cmd: Any) -> tuple[bool, str]:
        cmd = msgspec.structs.replace(cmd, cmd_id=self.cmd_id)
        self.cmd_id += 1
        self.vst, out = self.vstep(self.vst, VEHICLE_COMMAND, cmd, 0.0)
        ok, why = False, "no reply"
        for topic, m in out:
            # The vehicle core's outputs are typed as bare Structs; the topic fixes what they are.
            if topic == VEHICLE_TELEMETRY:
                tm = msgspec.structs.replace(cast(VehicleStatus, m), seq=self.seq)
                self.seq += 1
                self.fst, _ = self.fstep(self.fst, topic, tm, tm.t)
                if isinstance(tm, Telemetry):
                    self.tel = tm
                    self.min_pct = min(self.min_pct, tm.battery_pct)
                elif getattr(tm, "kind", "") == "failsafe":
                    self.failsafe = True
            elif topic == VEHICLE_REPLY:
                reply = cast(VehicleReply, m)
                if isinstance(reply, CommandAck):
                    if not reply.accepted:
                        return False, reply.reason
                else:
                    ok, why = reply.ok, reply.reason
        return ok, why

    def geo(self, pts: list[XY]) -> list[GeoPoint]:
        return [GeoPoint(lon=lon, lat=lat) for lon, lat in (self.fmap.to_wgs84(x, y) for x, y in pts)]

    def ensure_airborne(self) -> tuple[bool, str]:
        assert self.tel is not None
        if self.tel.mode != "landed":
            return True, ""
        ok, why = self.command(Arm(cmd_id=0))
        return self.command(Takeoff(cmd_id=0)) if ok or not why else (ok, why)

    def act(self, a: PlanAction, pos: int) -> tuple[bool, str, int]:
        speed = DEFAULT_PROFILE.cruise_speed_mps
        if a.name == "recharge_battery":
            ok, why = self.command(Recharge(cmd_id=0, target_pct=100.0))
            return ok, why, pos
        ok, why = self.ensure_airborne()
        if not ok:
            return ok, why, pos
        if a.name == "go_to":
            dest = int(a.args[1][1:])
            ok, why = self.command(
                FlyRoute(cmd_id=0, waypoints=self.geo(self.places.route(pos, dest)[1:]), speed_mps=speed)
            )
            return ok, why, dest
        if a.name == "take_image":
            ok, why = self.command(
                FlyRoute(cmd_id=0, waypoints=self.geo(self.places.survey(pos)[1:]), speed_mps=speed, task="survey")
            )
            return ok, why, pos
        return (*self.home(pos), -1)

    def home(self, pos: int) -> tuple[bool, str]:
        pts = self.places.route(pos, -1)[1:] if pos >= 0 else []
        return self.command(
            ReturnToBase(
                cmd_id=0, base=self.places.base, waypoints=self.geo(pts), speed_mps=DEFAULT_PROFILE.cruise_speed_mps
            )
        )

    def query(self, q: FaultQuery) -> FaultDecision:
        self.fst, out = self.fstep(self.fst, FAULT_QUERY, q, q.t)
        ds = [m for n, m in out if n == FAULT_DECISION]
        assert len(ds) == 1 and isinstance(ds[0], FaultDecision), out
        return ds[0]


def choose(fmap: FarmMap, n_goals: int, max_survey_m: float = 1500.0) -> MapPlaces:
    """The base nearest to its `n_goals` nearest regions whose survey one battery can fly."""
    best: tuple[float, str, list[str]] | None = None
    for base in sorted(fmap.bases):
        probe = MapPlaces(fmap, base, sorted(fmap.regions))
        ok = [(probe.dist(-1, i), r) for i, r in enumerate(probe.regions) if probe.work_m(i) <= max_survey_m]
        ok.sort()
        picked = ok[:n_goals]
        cost = sum(d for d, _ in picked)
        if len(picked) == n_goals and (best is None or cost < best[0]):
            best = (cost, base, sorted(r for _, r in picked))
    if best is None:
        raise ValueError(f"map {fmap.name}: fewer than {n_goals} regions with a survey under {max_survey_m} m")
    return MapPlaces(fmap, best[1], best[2])


def fly(
    map_name: str, health: float, seed: int, wind: WindConfig, n_goals: int = 4, decide: Decide | None = None
) -> Run:
    """One mission over `n_goals` regions near one base (see `choose`), from and back to it;
    `decide` answers the queries (default: the fault core, fed with the vehicle's telemetry)."""
    places = choose(resolve_map(map_name), n_goals)
    lp = Loop(places, health, seed, wind)
    ask = decide or lp.query
    arrivals: list[float] = []
    abort_hit = False
    lp.command(Arm(cmd_id=0))  # a first telemetry (landed at the base)
    nominal = DEFAULT_PROFILE.battery.discharge_pct_s
    rate, pos, done, replans, plan_no, qid = nominal, -1, 0, 0, 0, 0
    goals = list(range(len(places.regions)))
    decisions: list[FaultDecision] = []

    def end(status: str, reason: str = "") -> Run:
        final = lp.tel.battery_pct if lp.tel else 0.0
        if lp.failsafe:
            status = "failsafe"
        return Run(status, final, lp.min_pct, done, replans, decisions, reason, arrivals, abort_hit)

    acts = sim.plan(places, -1, 100.0, goals, rate)
    if acts is None:
        return end("infeasible", "no plan at the nominal rate")
    i = 0
    while i < len(acts):
        assert lp.tel is not None
        near = 0.0 if pos < 0 else (places.dist(pos, -1) / sim.SPEED + sim.CLIMB_S) * rate
        q = FaultQuery(
            query_id=qid,
            plan_id=f"p{plan_no}",
            next_index=i,
            remaining=acts[i:],
            battery_pct=lp.tel.battery_pct,
            telemetry_seq=lp.seq - 1,
            planned_discharge_pct_s=rate,
            nearest_base_battery_pct=near,
            t=lp.tel.t,
        )
        qid += 1
        abort_hit = abort_hit or (lp.tel.mode != "landed" and lp.tel.battery_pct <= q.abort_pct)
        d = ask(q)
        decisions.append(d)
        if d.decision == "replan":
            replans += 1
            rate = d.discharge_pct_s_est or rate
            new = sim.plan(places, pos, lp.tel.battery_pct, goals[done:], rate, start_s=lp.tel.t)
            if new is not None and replans <= 10:
                acts, i, plan_no = new, 0, plan_no + 1
                continue
        if d.decision != "continue":
            if pos >= 0 or lp.tel.mode != "landed":
                lp.home(pos)
                arrivals.append(lp.tel.battery_pct)
            return end("returned", d.reason)
        ok, why, pos = lp.act(acts[i], pos)
        if not ok:
            return end("rejected", f"{acts[i].name}: {why}")
        if acts[i].name == "go_to_base":
            arrivals.append(lp.tel.battery_pct)
        done += acts[i].name == "take_image"
        i += 1
    return end("completed")
