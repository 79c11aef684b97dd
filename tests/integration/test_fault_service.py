"""The fault service as a real process behind a real router, over Zenoh on loopback."""

from __future__ import annotations

import time
from collections.abc import Iterator

import pytest
from harpia.schemas.fault import FaultDecision, FaultQuery
from harpia.schemas.planning import PlanAction
from harpia.schemas.telemetry import Telemetry
from harpia.schemas.topics import decode, topic
from harpia.services.mesh.zenoh_bus import ZenohBus
from harpia.testing import WAIT_S, router, service_process

pytestmark = pytest.mark.integration


@pytest.fixture
def mesh() -> Iterator[str]:
    # A real router and the service as real processes on a free loopback port, both stopped after.
    with (
        router() as ep,
        service_process(["-m", "harpia.services.fault.service", "--endpoint", ep, "--max-seconds", "60"]),
    ):
        yield ep


def plan(n: int, pct: float) -> list[PlanAction]:
    out, b = [], 100.0
    for i in range(n):
        out.append(
            PlanAction(
                name="go_to_base" if i == n - 1 else "take_image",
                args=[f"r{i}"],
                start_s=0.0,
                duration_s=pct / 0.042,
                battery_before_pct=b,
                battery_after_pct=b - pct,
            )
        )
        b -= pct
    return out


def test_decisions_over_zenoh(mesh: str) -> None:
    acts = plan(8, 9.0)
    with ZenohBus(endpoint=mesh) as bus:
        bus.subscribe(topic("fault/decision"))
        assert not bus.wait_for({"uav1/fault"}, timeout=WAIT_S), "fault service did not come up"
        # The query first: it must wait for telemetry seq 100, which comes after it.
        bus.publish(
            topic("fault/query"),
            FaultQuery(
                query_id=1, plan_id="p", next_index=1, remaining=acts[1:], battery_pct=83.2, telemetry_seq=100, t=200.0
            ),
        )
        # No event can show that nothing came; a slow machine can only make this pass more.
        time.sleep(0.3)
        early = bus.recv(0.0)
        for i in range(101):  # the battery drains at twice the planned rate
            bus.publish(
                topic("vehicle/telemetry"),
                Telemetry(lon=0, lat=0, alt_m=30, battery_pct=100 - 0.084 * 2 * i, mode="mission", t=2.0 * i, seq=i),
            )
        bus.publish(
            topic("fault/query"),
            FaultQuery(
                query_id=2,
                plan_id="other",
                next_index=0,
                remaining=plan(2, 5.0),
                battery_pct=83.2,
                telemetry_seq=100,
                t=200.0,
            ),
        )
        got: dict[int, FaultDecision] = {}
        deadline = time.monotonic() + WAIT_S  # ends at the two decisions
        while len(got) < 2 and time.monotonic() < deadline:
            env = bus.recv(0.2)
            if env is not None:
                d = decode(topic("fault/decision"), env.payload)
                got[d.query_id] = d
    assert early is None
    assert set(got) == {1, 2}
    assert got[1].decision == "replan" and got[1].health_est == pytest.approx(0.5, rel=0.15)
    assert got[1].wall_decision_time_s > 0.0
    assert got[2].decision == "continue" and got[2].p_plan > 0.9
