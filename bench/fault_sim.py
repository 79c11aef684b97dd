"""A small battery-and-plan simulation to exercise fault detection (tests and the benchmark).

Not the vehicle service: a one-base world of regions on a plane, a greedy planner with the
original's margins (15 % after a region, 5 % at a base), and a battery whose real drain is the
planned one scaled by 1/health and by wind (a steady part plus gusts that change every 10 s,
seeded). Actions emit telemetry every `tel_dt` seconds to the decision rule under test.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

import numpy as np
from harpia.schemas.fault import FaultDecision, FaultQuery
from harpia.schemas.planning import PlanAction
from harpia.schemas.telemetry import Telemetry
from harpia.schemas.topics import FAULT_DECISION, FAULT_QUERY, VEHICLE_TELEMETRY
from harpia.services.fault.core import FaultParams, FaultState, make_core
from harpia.services.fault.table2 import table2

Decision = Literal["continue", "replan", "return"]  # FaultDecision.decision
_Act = Literal["go_to", "go_to_base", "take_image", "recharge_battery"]  # the PlanActions the greedy plan uses

NOMINAL = 0.042  # %/s at health 1.0
SPEED = 3.5  # m/s
SURVEY_M = 1000.0
CLIMB_S = 15.0  # 30 m at 2 m/s: a take-off or a landing


class Places(Protocol):
    """What the planner needs of a world: route lengths (-1 = the base) and survey lengths."""

    def dist(self, a: int, b: int) -> float: ...

    def work_m(self, g: int) -> float: ...


@dataclass(frozen=True)
class World:
    regions: tuple[tuple[float, float], ...]  # positions (m) of the goals' regions; the base is at 0,0

    def dist(self, a: int, b: int) -> float:
        """Metres between two places: -1 is the base, i >= 0 a region."""
        pa = (0.0, 0.0) if a < 0 else self.regions[a]
        pb = (0.0, 0.0) if b < 0 else self.regions[b]
        return math.hypot(pa[0] - pb[0], pa[1] - pb[1])

    def work_m(self, g: int) -> float:
        return SURVEY_M


def make_world(rng: np.random.Generator, n_goals: int, size_m: float = 1500.0) -> World:
    pts = rng.uniform(-size_m, size_m, size=(n_goals, 2))
    return World(regions=tuple((float(x), float(y)) for x, y in pts))


@dataclass
class Truth:
    health: float
    wind: float  # steady extra effort as a fraction (0.1 = +10 %)
    gusts: np.ndarray[Any, np.dtype[np.float64]]  # extra effort per 10 s slot
    overrun: float = 0.0  # surveys take this much longer than planned (turns)

    def rate(self, t: float) -> float:
        g = self.gusts[int(t // 10.0) % len(self.gusts)]
        return float(NOMINAL / self.health * max(1.0 + self.wind + float(g), 0.2))


def make_truth(rng: np.random.Generator, health: float, wind: float) -> Truth:
    return Truth(
        health=health, wind=wind, gusts=rng.normal(0.0, 0.1 + wind, size=4096), overrun=float(rng.uniform(0.0, 0.2))
    )


def plan(
    world: Places,
    pos: int,
    battery: float,
    goals: list[int],
    rate: float,
    start_s: float = 0.0,
    region_margin: float = 25.0,
    base_margin: float = 5.0,
) -> list[PlanAction] | None:
    """Greedy plan in goal order: recharge at the base whenever the next goal would break a margin.

    Like the planning model: an action's cost is rate x its flight time, a take-off from the base
    and a landing each add CLIMB_S. The region margin is 25 % (not the original's 15 %) so that
    plans do not run into the 20 % abort rule by design."""
    acts: list[PlanAction] = []
    b, here, t = battery, pos, start_s

    def add(name: _Act, args: list[str], secs: float, after: float | None = None) -> None:
        nonlocal b, t
        dur = secs if name != "recharge_battery" else (100.0 - b) / 2.142
        nb = after if after is not None else b - secs * rate
        acts.append(
            PlanAction(name=name, args=args, start_s=t, duration_s=dur, battery_before_pct=b, battery_after_pct=nb)
        )
        b, t = nb, t + dur

    def go_s(a: int, g: int) -> float:
        return world.dist(a, g) / SPEED + (CLIMB_S if a < 0 else 0.0)

    def home_s(g: int) -> float:
        return world.dist(g, -1) / SPEED + CLIMB_S

    def fits(b: float, a: int, g: int) -> bool:
        left = b - (go_s(a, g) + world.work_m(g) / SPEED) * rate
        return left >= region_margin and left - home_s(g) * rate >= base_margin

    for g in goals:
        if not fits(b, here, g):
            if here >= 0:
                if b - home_s(here) * rate < base_margin:
                    return None
                add("go_to_base", [f"r{here}", "base"], home_s(here))
            add("recharge_battery", ["base"], 0.0, after=100.0)
            here = -1
            if not fits(100.0, here, g):
                return None
        add("go_to", ["base" if here < 0 else f"r{here}", f"r{g}"], go_s(here, g))
        add("take_image", [f"r{g}"], world.work_m(g) / SPEED)
        here = g
    if here >= 0:
        if b - home_s(here) * rate < base_margin:
            return None
        add("go_to_base", [f"r{here}", "base"], home_s(here))
    return acts


def destination(a: PlanAction, pos: int) -> int:
    if a.name in ("go_to", "go_to_base"):
        return -1 if a.args[1] == "base" else int(a.args[1][1:])
    return pos


Rule = Callable[[FaultQuery, list[Telemetry]], FaultDecision]


def bn_rule(
    params: FaultParams | None = None,
) -> tuple[Callable[[FaultQuery], FaultDecision], Callable[[Telemetry], None]]:
    """The fault core behind the two callbacks the simulation uses."""
    step, st0 = make_core(params)
    box: list[FaultState] = [st0]

    def on_tel(m: Telemetry) -> None:
        box[0], _ = step(box[0], VEHICLE_TELEMETRY, m, m.t)

    def on_query(q: FaultQuery) -> FaultDecision:
        box[0], out = step(box[0], FAULT_QUERY, q, q.t)
        ds = [m for n, m in out if n == FAULT_DECISION]
        assert len(ds) == 1, out
        d = ds[0]
        assert isinstance(d, FaultDecision)
        return d

    return on_query, on_tel


def table2_rule() -> tuple[Callable[[FaultQuery], FaultDecision], Callable[[Telemetry], None]]:
    """The original: Table 2 on the battery now (continue when >= 0.5), abort rule; never replans."""

    def on_query(q: FaultQuery) -> FaultDecision:
        kind: Decision = (
            "return" if q.battery_pct <= q.abort_pct and q.remaining[0].name != "recharge_battery" else "continue"
        )
        if kind == "continue" and q.remaining[0].name != "recharge_battery" and table2(q.battery_pct) < 0.5:
            kind = "return"
        return _dec(q, kind)

    return on_query, lambda m: None


def threshold_rule(dev_pct: float = 5.0) -> tuple[Callable[[FaultQuery], FaultDecision], Callable[[Telemetry], None]]:
    """A fixed threshold: replan when the battery is `dev_pct` below the plan's expectation."""

    def on_query(q: FaultQuery) -> FaultDecision:
        a = q.remaining[0]
        if q.battery_pct <= q.abort_pct and a.name != "recharge_battery":
            return _dec(q, "return")
        if a.name != "recharge_battery" and q.battery_pct < a.battery_before_pct - dev_pct:
            return _dec(q, "replan")
        return _dec(q, "continue")

    return on_query, lambda m: None


def _dec(q: FaultQuery, kind: Decision) -> FaultDecision:
    return FaultDecision(
        query_id=q.query_id,
        plan_id=q.plan_id,
        next_index=q.next_index,
        decision=kind,
        reason="",
        p_next=0.0,
        p_plan=0.0,
        battery_pct=q.battery_pct,
    )


@dataclass
class Outcome:
    status: str  # completed | returned | infeasible | depleted
    final_pct: float
    min_pct: float
    goals_done: int
    replans: int
    unnecessary_replans: int
    decisions: list[FaultDecision] = field(default_factory=list)


class Flight:
    """The drone's true battery and position, the telemetry it sends, and simulated time."""

    def __init__(
        self,
        world: World,
        truth: Truth,
        tel_dt: float,
        reading_sd: float,
        seed: int,
        on_tel: Callable[[Telemetry], None],
    ) -> None:
        self.world, self.truth, self.tel_dt = world, truth, tel_dt
        self.rng = np.random.default_rng(seed)
        self.reading_sd = reading_sd
        self.on_tel = on_tel
        self.t, self.soc, self.pos, self.seq = 0.0, 100.0, -1, 0
        self.min_soc = 100.0
        self.airborne = False

    def telemetry(self) -> None:
        reading = float(np.clip(self.soc + self.rng.normal(0.0, self.reading_sd), 0.0, 100.0))
        self.on_tel(
            Telemetry(
                lon=0.0,
                lat=0.0,
                alt_m=30.0 if self.airborne else 0.0,
                battery_pct=round(reading, 2),
                mode="mission" if self.airborne else "landed",
                t=self.t,
                seq=self.seq,
            )
        )
        self.seq += 1

    def fly(self, secs: float, dest: int) -> None:
        self.airborne = True
        left = secs
        while left > 1e-9:
            dt = min(self.tel_dt, left)
            self.soc -= self.truth.rate(self.t) * dt
            self.t += dt
            left -= dt
            self.min_soc = min(self.min_soc, self.soc)
            self.telemetry()
        self.pos = dest

    def land_recharge(self, target: float = 100.0) -> None:
        self.airborne = False
        self.telemetry()
        self.t += max(target - self.soc, 0.0) / 2.142
        self.soc = max(self.soc, target)
        self.telemetry()


def counterfactual_safe(
    truth: Truth, t0: float, soc: float, actions: list[PlanAction], reserve: float = 5.0, abort: float = 20.0
) -> bool:
    """Would this plan, flown as it is, have finished safely: every base reached with the reserve,
    and never airborne at <= `abort` before an action (the hard rule would end it with a return)?"""
    t = t0
    for k, a in enumerate(actions):
        if a.name == "recharge_battery":
            t += max(100.0 - soc, 0.0) / 2.142
            soc = 100.0
            continue
        left = a.duration_s * (1.0 + truth.overrun if a.name == "take_image" else 1.0)
        while left > 1e-9:
            dt = min(2.0, left)
            soc -= truth.rate(t) * dt
            t, left = t + dt, left - dt
        if soc < 0.0 or (a.name == "go_to_base" and soc < reserve):
            return False
        if a.name in ("go_to", "take_image") and k < len(actions) - 1 and soc <= abort:
            return False
    return soc >= reserve


def fly_mission(
    world: World,
    truth: Truth,
    rule: tuple[Callable[[FaultQuery], FaultDecision], Callable[[Telemetry], None]],
    seed: int = 0,
    tel_dt: float = 2.0,
    reading_sd: float = 0.1,
    replan_with_estimate: bool = True,
    max_replans: int = 30,
) -> Outcome:
    on_query, on_tel = rule
    fl = Flight(world, truth, tel_dt, reading_sd, seed, on_tel)
    fl.telemetry()
    goals = list(range(len(world.regions)))
    rate = NOMINAL
    acts = plan(world, -1, 100.0, goals, rate)
    if acts is None:
        return Outcome("infeasible", fl.soc, fl.min_soc, 0, 0, 0)
    plan_no, qid, replans, unnecessary, done = 0, 0, 0, 0, 0
    decisions: list[FaultDecision] = []
    i = 0
    while i < len(acts):
        a = acts[i]
        here_to_base = (world.dist(fl.pos, -1) / SPEED + CLIMB_S) * rate if fl.pos >= 0 else 0.0
        q = FaultQuery(
            query_id=qid,
            plan_id=f"p{plan_no}",
            next_index=i,
            remaining=acts[i:],
            battery_pct=float(np.clip(fl.soc, 0.0, 100.0)),
            telemetry_seq=fl.seq - 1,
            planned_discharge_pct_s=rate,
            nearest_base_battery_pct=here_to_base,
            t=fl.t,
        )
        qid += 1
        d = on_query(q)
        decisions.append(d)
        if d.decision == "replan" and replans < max_replans:
            replans += 1
            if counterfactual_safe(truth, fl.t, fl.soc, acts[i:]):
                unnecessary += 1
            if replan_with_estimate and d.discharge_pct_s_est > 0.0:
                rate = d.discharge_pct_s_est
            left = goals[done:]
            new = plan(world, fl.pos, fl.soc, left, rate, start_s=fl.t)
            if new is None:  # no plan from here: go home
                d = _dec(q, "return")
            else:
                acts, i, plan_no = new, 0, plan_no + 1
                continue
        if d.decision == "return" or d.decision == "replan":
            if fl.pos >= 0:
                fl.fly(world.dist(fl.pos, -1) / SPEED + CLIMB_S, -1)
            fl.airborne = False
            fl.telemetry()
            return Outcome(
                "returned" if fl.soc > 0 else "depleted", fl.soc, fl.min_soc, done, replans, unnecessary, decisions
            )
        if a.name == "recharge_battery":
            fl.land_recharge()
        else:
            secs = a.duration_s * (1.0 + truth.overrun if a.name == "take_image" else 1.0)
            fl.fly(secs, destination(a, fl.pos))
            if a.name == "go_to_base":
                fl.airborne = False
                fl.telemetry()
            if a.name == "take_image":
                done += 1
        i += 1
    fl.airborne = False
    fl.telemetry()
    status = "completed" if fl.min_soc > 0 else "depleted"
    return Outcome(status, fl.soc, fl.min_soc, done, replans, unnecessary, decisions)
