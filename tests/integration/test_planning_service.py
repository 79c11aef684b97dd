"""The planning service as a real process behind a real router, over Zenoh on loopback."""

from __future__ import annotations

import time
from collections.abc import Iterator

import msgspec
import pytest
from harpia.bench.synthetic import generated_problem
from harpia.schemas.planning import Plan, PlanFailure
from harpia.schemas.topics import decode, topic
from harpia.services.mesh.zenoh_bus import ZenohBus
from harpia.testing import WAIT_S, router, service_process

pytestmark = pytest.mark.integration


@pytest.fixture
def mesh() -> Iterator[str]:
    # A real router and the service as real processes on a free loopback port, both stopped after.
    with (
        router() as ep,
        service_process(["-m", "harpia.services.planning.service", "--endpoint", ep, "--max-seconds", "60"]),
    ):
        yield ep


def test_problem_in_plan_out_and_same_replan_flagged(mesh: str) -> None:
    p = generated_problem(3, 3)
    far = msgspec.structs.replace(p, problem_id="far", discharge_pct_s=5.0)
    with ZenohBus(endpoint=mesh) as bus:
        bus.subscribe(topic("planning/plan"))
        assert not bus.wait_for({"uav1/planning"}, timeout=WAIT_S), "planning service did not come up"
        for q in (p, msgspec.structs.replace(p, problem_id="again", reason="fault"), far):
            bus.publish(topic("planning/problem"), q)
        got: list[Plan | PlanFailure] = []
        deadline = time.monotonic() + WAIT_S  # ends at the answers
        while len(got) < 3 and time.monotonic() < deadline:
            env = bus.recv(0.2)
            if env is not None:
                got.append(decode(topic("planning/plan"), env.payload))
    assert len(got) == 3
    first, again, fail = got
    assert isinstance(first, Plan) and first.validated and first.problem_id == p.problem_id
    assert not first.same_as_previous
    assert isinstance(again, Plan) and again.same_as_previous and again.actions == first.actions
    assert isinstance(fail, PlanFailure) and fail.problem_id == "far" and fail.kind == "infeasible"
