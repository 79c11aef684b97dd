"""Fault detection core: Table 2, decisions, monotonicity, deferred queries, no replan storm."""

from __future__ import annotations

import numpy as np
import pytest
from harpia.schemas.errors import InputError
from harpia.schemas.fault import FaultDecision, FaultQuery
from harpia.schemas.planning import PlanAction
from harpia.schemas.telemetry import Telemetry, VehicleEvent
from harpia.services.fault.core import FaultState, make_core
from harpia.services.fault.network import NetParams, PlanNetwork, ratio_prior
from harpia.services.fault.table2 import table2

RATE = 0.042


def legs(n: int, pct: float, start: float = 100.0, rate: float = RATE, base_every: int = 0) -> list[PlanAction]:
    """n flying actions of `pct` each (at `rate`), the last one to the end base."""
    out, b = [], start
    for i in range(n):
        name = "go_to_base" if i == n - 1 or (base_every and (i + 1) % base_every == 0) else "take_image"
        c = pct
        out.append(
            PlanAction(
                name=name,
                args=[f"r{i}"],
                start_s=0.0,
                duration_s=c / rate,
                battery_before_pct=b,
                battery_after_pct=b - c,
            )
        )
        b -= c
    return out


class Drone:
    """Feeds the core telemetry for a battery draining at `factor` x the planned rate."""

    def __init__(self, factor: float, plan_rate: float = RATE) -> None:
        self.step, self.st = make_core()
        self.factor, self.plan_rate = factor, plan_rate
        self.t, self.soc, self.seq, self.qid = 0.0, 100.0, 0, 0
        self.tel(airborne=False)

    def tel(self, airborne: bool = True) -> None:
        m = Telemetry(
            lon=0.0,
            lat=0.0,
            alt_m=30.0,
            battery_pct=max(self.soc, 0.0),
            t=self.t,
            seq=self.seq,
            mode="mission" if airborne else "landed",
        )
        self.st, out = self.step(self.st, "vehicle/telemetry", m, self.t)
        assert out == []
        self.seq += 1

    def fly(self, a: PlanAction) -> None:
        for _ in range(int(a.duration_s // 2)):
            self.t += 2.0
            self.soc -= RATE * self.factor * 2.0
            self.tel()
        if a.name == "go_to_base":  # the mission lands at the base
            self.tel(airborne=False)

    def ask(
        self, plan_id: str, plan: list[PlanAction], i: int, rate: float = RATE, nearest: float = 3.0
    ) -> FaultDecision:
        q = FaultQuery(
            query_id=self.qid,
            plan_id=plan_id,
            next_index=i,
            remaining=plan[i:],
            battery_pct=max(self.soc, 0.0),
            telemetry_seq=self.seq - 1,
            planned_discharge_pct_s=rate,
            nearest_base_battery_pct=nearest,
            t=self.t,
        )
        self.qid += 1
        self.st, out = self.step(self.st, "fault/query", q, self.t)
        assert len(out) == 1 and out[0][0] == "fault/decision"
        d = out[0][1]
        assert isinstance(d, FaultDecision)
        return d


@pytest.mark.parametrize(
    ("pct", "p"),
    [
        (0.0, 0.0),
        (4.9, 0.0),
        (5.0, 0.2),
        (14.99, 0.2),
        (15.0, 0.5),
        (29.9, 0.5),
        (30.0, 0.75),
        (59.9, 0.75),
        (60.0, 0.85),
        (80.0, 0.95),
        (100.0, 0.95),
    ],
)
def test_table2_at_its_boundaries(pct: float, p: float) -> None:
    assert table2(pct) == p


def test_table2_has_no_holes_and_rejects_outside() -> None:
    assert all(table2(x) >= 0.2 for x in np.arange(5.0, 100.0001, 0.01))
    with pytest.raises(InputError, match="battery_pct"):
        table2(100.5)
    with pytest.raises(InputError):
        table2(float("nan"))


def test_plan_that_fits_keeps_continue() -> None:
    plan = legs(8, 8.0)  # lands at 36 %
    d = Drone(1.0)
    for i, a in enumerate(plan):
        dec = d.ask("p1", plan, i)
        assert dec.decision == "continue", dec
        assert dec.p_plan > 0.9
        d.fly(a)


def test_double_drain_triggers_replan_within_two_legs() -> None:
    plan = legs(8, 9.0)  # lands at 28 % as planned; at twice the rate it runs out
    d = Drone(2.0)
    kinds = []
    for i, a in enumerate(plan[:3]):
        dec = d.ask("p1", plan, i)
        kinds.append(dec.decision)
        if dec.decision != "continue":
            break
        d.fly(a)
    assert "replan" in kinds[:3], kinds
    assert kinds.index("replan") <= 2
    assert dec.discharge_pct_s_est == pytest.approx(2 * RATE, rel=0.15)
    assert dec.health_est == pytest.approx(0.5, rel=0.15)


def test_no_replan_storm_after_replan_with_the_estimate() -> None:
    plan = legs(8, 9.0)
    d = Drone(2.0)
    i = 0
    while (dec := d.ask("p1", plan, i)).decision == "continue":
        d.fly(plan[i])
        i += 1
    assert dec.decision == "replan"
    # The planner replans with the estimate: the new plan's expectations follow the real rate,
    # with a recharge where it is needed.
    est = dec.discharge_pct_s_est
    per = 9.0 * est / RATE
    b = d.soc
    new: list[PlanAction] = []
    for k in range(4):
        if b - per < 25:
            new.append(
                PlanAction(
                    name="go_to_base",
                    args=[f"q{k}"],
                    start_s=0,
                    duration_s=per / est,
                    battery_before_pct=b,
                    battery_after_pct=b - per,
                )
            )
            new.append(
                PlanAction(
                    name="recharge_battery",
                    args=["base"],
                    start_s=0,
                    duration_s=40,
                    battery_before_pct=b - per,
                    battery_after_pct=100.0,
                )
            )
            b = 100.0
        new.append(
            PlanAction(
                name="take_image",
                args=[f"n{k}"],
                start_s=0,
                duration_s=per / est,
                battery_before_pct=b,
                battery_after_pct=b - per,
            )
        )
        b -= per
    new.append(
        PlanAction(
            name="go_to_base",
            args=["end"],
            start_s=0,
            duration_s=per / est,
            battery_before_pct=b,
            battery_after_pct=b - per,
        )
    )
    for j, a in enumerate(new):
        dec = d.ask("p2", new, j, rate=est)
        assert dec.decision == "continue", (j, dec)
        if a.name == "recharge_battery":
            d.soc = 100.0
            d.tel(airborne=False)
        else:
            d.fly(a)
    assert d.soc >= 5.0


def test_abort_and_reserve_give_return() -> None:
    d = Drone(1.0)
    d.soc = 19.5
    d.tel()
    # at the abort level with a region still ahead: return
    assert d.ask("p1", legs(2, 5.0, start=19.5), 0).decision == "return"
    # ... but when the next leg is the plan's own flight to a base and it lands with the reserve,
    # flying it is the return
    home = d.ask("p0", legs(1, 5.0, start=19.5), 0)
    assert home.decision == "continue" and "returns to base" in home.reason
    assert d.ask("p9", legs(1, 16.0, start=19.5), 0).decision == "return"  # would land at 3.5 %
    d2 = Drone(1.0)
    plan = legs(3, 30.0)
    for a in plan[:2]:
        d2.fly(a)  # 40 % left; the last leg would end at 10 %: fine
    d2.soc = 33.0  # a fault: the battery fell; the 30 % leg home cannot keep 5 %, nor can the nearest base
    d2.tel()
    dec = d2.ask("p1", plan, 2, nearest=30.0)
    assert dec.decision == "return" and "cannot end at a base" in dec.reason


def test_on_the_ground_a_recharge_continues_even_when_low() -> None:
    d = Drone(1.0)
    d.soc = 8.0
    d.tel(airborne=False)
    plan = [
        PlanAction(
            name="recharge_battery",
            args=["b"],
            start_s=0,
            duration_s=50,
            battery_before_pct=8.0,
            battery_after_pct=100.0,
        ),
        *legs(2, 20.0),
    ]
    assert d.ask("p1", plan, 0).decision == "continue"


def test_probabilities_are_monotone_in_battery() -> None:
    plan = legs(10, 7.0, base_every=4)
    net = PlanNetwork("p", 0, plan, RATE, NetParams())
    prior = ratio_prior(1.0, 0.05)
    prev = (-1.0, -1.0)
    for b in np.arange(0.0, 100.01, 0.5):
        a = net.query(0, float(b), prior, 5.0, True)
        assert a.p_plan >= prev[0] - 1e-12 and a.p_next >= prev[1] - 1e-12, b
        prev = (a.p_plan, a.p_next)
    assert prev[0] > 0.99 and net.query(0, 20.0, prior, 5.0, True).p_plan < 0.01


def test_recharge_in_the_plan_resets_the_battery() -> None:
    plan = legs(3, 30.0)
    plan = [
        *plan[:2],
        PlanAction(
            name="recharge_battery",
            args=["b"],
            start_s=0,
            duration_s=50,
            battery_before_pct=40.0,
            battery_after_pct=100.0,
        ),
        *legs(3, 25.0, start=100.0),
    ]
    net = PlanNetwork("p", 0, plan, RATE, NetParams())
    with_recharge = net.query(0, 100.0, ratio_prior(1.0, 0.03), 5.0, True).p_plan
    assert with_recharge > 0.99


def test_query_waits_for_its_telemetry_and_does_not_depend_on_interleaving() -> None:
    plan = legs(8, 9.0)

    def tel(i: int) -> Telemetry:
        return Telemetry(lon=0, lat=0, alt_m=30, battery_pct=100.0 - 0.084 * 2 * i, t=2.0 * i, seq=i, mode="mission")

    q = FaultQuery(
        query_id=7,
        plan_id="p",
        next_index=1,
        remaining=plan[1:],
        battery_pct=100 - 0.084 * 2 * 60,
        telemetry_seq=60,
        t=120.0,
    )
    step, st = make_core()
    a: FaultState = st
    for i in range(60):
        a, out = step(a, "vehicle/telemetry", tel(i), 2.0 * i)
    a, out = step(a, "fault/query", q, 120.0)
    assert out == [] and len(a.pending) == 1  # seq 60 not seen yet: held
    a, _ = step(a, "vehicle/telemetry", VehicleEvent(kind="info", text="x", seq=59), 120.0)
    a, out = step(a, "vehicle/telemetry", tel(60), 120.0)
    assert [n for n, _ in out] == ["fault/decision"]
    first = out[0][1]
    # Same messages, the query arriving after later telemetry: same decision.
    b: FaultState = st
    for i in range(90):
        b, _ = step(b, "vehicle/telemetry", tel(i), 2.0 * i)
    b, out2 = step(b, "fault/query", q, 120.0)
    assert len(out2) == 1
    second = out2[0][1]
    assert isinstance(first, FaultDecision) and isinstance(second, FaultDecision)
    assert (first.decision, first.p_plan, first.discharge_pct_s_est) == (
        second.decision,
        second.p_plan,
        second.discharge_pct_s_est,
    )
    assert first.decision == "replan"


def test_network_matches_pgmpy() -> None:
    plan = [
        *legs(3, 12.0, base_every=2)[:2],
        PlanAction(
            name="recharge_battery",
            args=["b"],
            start_s=0,
            duration_s=50,
            battery_before_pct=76.0,
            battery_after_pct=100.0,
        ),
        *legs(3, 25.0),
    ]
    net = PlanNetwork("p", 0, plan, RATE, NetParams())
    for off, batt, mu in ((0, 60.0, 1.6), (1, 35.0, 1.2), (3, 80.0, 1.0)):
        prior = ratio_prior(mu, 0.1)
        a = net.query(off, batt, prior, 5.0, True)
        model = net.to_pgmpy(off)
        pp, pr, pn = net.query_pgmpy(model, batt, prior)
        assert (pp, pr, pn) == pytest.approx((a.p_plan, a.p_reach, a.p_next), abs=1e-9)
    assert 0.0 < net.query(0, 60.0, ratio_prior(1.6, 0.1), 5.0, True).p_plan < 1.0


def _replanned_drone() -> Drone:
    plan = legs(8, 9.0)
    d = Drone(2.0)
    i = 0
    while (dec := d.ask("p1", plan, i)).decision == "continue":
        d.fly(plan[i])
        i += 1
    assert dec.decision == "replan"
    return d


def test_a_planner_that_ignores_the_estimate_gets_one_replan_not_a_storm() -> None:
    # The new plan still assumes the nominal rate: to the base first (safe), then too much.
    d = _replanned_drone()
    b = d.soc
    p2 = [
        PlanAction(
            name="go_to_base",
            args=["home"],
            start_s=0,
            duration_s=9.0 / RATE,
            battery_before_pct=b,
            battery_after_pct=b - 9.0,
        ),
        PlanAction(
            name="recharge_battery",
            args=["base"],
            start_s=0,
            duration_s=40,
            battery_before_pct=b - 9.0,
            battery_after_pct=100.0,
        ),
        *legs(7, 9.0),
    ]
    again = d.ask("p2", p2, 0)
    assert again.decision == "continue" and "just made with this estimate" in again.reason
    assert again.p_plan < 0.5
    # One whose very next leg cannot reach a base with the reserve: return, not another replan.
    d = _replanned_drone()
    d3 = d.ask("p3", legs(7, 9.0, start=d.soc), 0)
    assert d3.decision == "return" and "no safer" in d3.reason
